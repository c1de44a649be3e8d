"""The motion library: the half tilts from the start pose and full cw/ccw tilts at a set of
openings that represents every distinct transition map over the device's opening range (the
paper's completeness condition), with each opening's margin.

A full tilt at opening phi starts with one palm horizontal (cw: the left palm, beta = +h;
ccw: the right, beta = -h, h = (pi - phi)/2) and turns the cone until the other palm is
horizontal. Before it the device changes its opening with the horizontal palm kept
horizontal. Transition maps are piecewise constant in phi; the library samples them on a grid
and bisects every change down to `resolution`, then keeps the middle of each interval and
its half-width as the margin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from palm_planner.errors import PalmInputError
from palm_planner.mechanics import LEFT, RIGHT, half_span
from palm_planner.tracking import SAMPLE_STEP, Outcome, Pose, Tracker

CW, CCW = "cw", "ccw"


@dataclass(frozen=True)
class DeviceLimits:
    """What the device allows, in radians and metres."""

    phi_min: float
    phi_max: float
    palm_length: float
    start: Pose

    def __post_init__(self) -> None:
        if not (0.0 < self.phi_min <= self.phi_max < math.pi) or not all(
                math.isfinite(v) for v in (self.phi_min, self.phi_max)):
            raise PalmInputError("opening limits must satisfy 0 < phi_min <= phi_max < 180 degrees")
        if not (math.isfinite(self.palm_length) and self.palm_length > 0):
            raise PalmInputError("palm_length must be a positive number of metres")
        phi, beta = self.start
        if not (math.isfinite(phi) and math.isfinite(beta)) or not self.phi_min <= phi <= self.phi_max \
                or abs(beta) > half_span(phi) + 1e-12:
            raise PalmInputError("the start pose must be a valid pose inside the opening limits")


def tilt_start(direction: str, phi: float) -> Pose:
    return (phi, half_span(phi)) if direction == CW else (phi, -half_span(phi))


def tilt_end(direction: str, phi: float) -> Pose:
    return (phi, -half_span(phi)) if direction == CW else (phi, half_span(phi))


def landing_palm(direction: str) -> int:
    """The palm that is horizontal after a tilt in this direction."""
    return RIGHT if direction == CW else LEFT


@dataclass(frozen=True)
class Motion:
    """One tilt of the library: direction, opening (with the interval of openings that give
    the same transition map) and, for every state that can rest at its start, the outcome."""

    kind: str                 # "half" (from the start pose) or "full"
    direction: str
    phi: float
    phi_lo: float
    phi_hi: float
    transitions: dict[int, Outcome]

    @property
    def margin(self) -> float:
        """How far the opening may be off before the outcome can change."""
        return min(self.phi - self.phi_lo, self.phi_hi - self.phi)

    def path_from(self, pose: Pose) -> list[Pose]:
        """Waypoints from the device's current pose: for a full tilt, the change of opening
        with the horizontal palm kept horizontal, then the tilt."""
        end = tilt_end(self.direction, self.phi)
        if self.kind == "half":
            return [pose, end]
        start = tilt_start(self.direction, self.phi)
        return [pose, end] if pose == start else [pose, start, end]


class MotionLibrary:
    """Every motion the search may use, for one part, device and friction range."""

    def __init__(self, tracker: Tracker, limits: DeviceLimits, resolution: float = math.radians(0.05),
                 grid_step: float = math.radians(1.0)):
        self.tracker = tracker
        self.limits = limits
        self.resolution = resolution
        self.grid_step = grid_step
        self._legs: dict[tuple[int, int, float, float], Outcome] = {}
        self._tails: dict[tuple[int, int, float, float], Outcome] = {}
        start = limits.start
        self.initial_states = tracker.restable(start)
        self.half = [self._half_motion(d) for d in (CW, CCW)]
        self.full = {d: self._critical_motions(d) for d in (CW, CCW)}

    def half_map(self, direction: str, phi: float) -> dict[int, Outcome]:
        """Outcome of the half tilt from the start tilt at opening phi (the start opening, or
        one a miscalibrated device might have instead)."""
        a = (phi, self.limits.start[1])
        return {q: self.tracker.track(q, [a, tilt_end(direction, phi)]) for q in self.tracker.restable(a)}

    def _half_motion(self, direction: str) -> Motion:
        phi = self.limits.start[0]
        here = self.half_map(direction, phi)
        lo = self._extent(lambda p: self.half_map(direction, p), phi, here, self.limits.phi_min)
        hi = self._extent(lambda p: self.half_map(direction, p), phi, here, self.limits.phi_max)
        return Motion("half", direction, phi, lo, hi, here)

    def _extent(self, transition_map, phi: float, here: dict, limit: float) -> float:
        """How far from phi towards `limit` the map stays `here` (to the resolution)."""
        step = math.copysign(self.grid_step, limit - phi)
        inside = phi
        while inside != limit:
            probe = limit if abs(limit - inside) <= abs(step) else inside + step
            if abs(self.limits.start[1]) > half_span(probe):
                return inside
            if transition_map(probe) != here:
                outside = probe
                while abs(outside - inside) > self.resolution:
                    mid = 0.5 * (inside + outside)
                    inside, outside = (mid, outside) if transition_map(mid) == here else (inside, mid)
                return inside
            inside = probe
        return inside

    def tilt_map(self, direction: str, phi: float) -> dict[int, Outcome]:
        """Outcome of a full tilt at opening phi from every state that can rest at its start."""
        a, b = tilt_start(direction, phi), tilt_end(direction, phi)
        return {q: self.tracker.track(q, [a, b]) for q in self.tracker.restable(a)}

    def _critical_motions(self, direction: str) -> list[Motion]:
        lo, hi = self.limits.phi_min, self.limits.phi_max
        if hi - lo <= self.resolution:
            mid = 0.5 * (lo + hi)
            return [Motion("full", direction, mid, lo, hi, self.tilt_map(direction, mid))]
        n = max(1, math.ceil((hi - lo) / self.grid_step))
        grid = [lo + (hi - lo) * k / n for k in range(n + 1)]
        maps = [self.tilt_map(direction, p) for p in grid]
        cuts = [lo]
        for (p0, m0), (p1, m1) in zip(zip(grid, maps), zip(grid[1:], maps[1:])):
            cuts += self._changes(direction, p0, m0, p1, m1)
        cuts.append(hi)
        motions = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            mid = 0.5 * (a + b)
            motions.append(Motion("full", direction, mid, a, b, self.tilt_map(direction, mid)))
        return motions

    def _changes(self, direction: str, p0: float, m0: dict, p1: float, m1: dict) -> list[float]:
        """Openings in (p0, p1) where the transition map changes, each located to within the
        resolution (the middle of the last bracket)."""
        if m0 == m1:
            return []
        if p1 - p0 <= self.resolution:
            return [0.5 * (p0 + p1)]
        mid = 0.5 * (p0 + p1)
        mm = self.tilt_map(direction, mid)
        return self._changes(direction, p0, m0, mid, mm) + self._changes(direction, mid, mm, p1, m1)

    def opening_change(self, q: int, side: int, phi_from: float, phi_to: float) -> Outcome:
        """Outcome of changing the opening with palm `side` kept horizontal. The change is
        tracked leg by leg between the openings of the tracker's sample grid (where it samples
        anyway; the part rests at the end of each leg in the quasi-static model, so this is
        the same outcome as one long segment). Each leg is tracked once per state, and the
        outcome from every (state, grid opening) on to phi_to is kept: the search asks for
        changes to each library opening from many others, which share those tails."""
        lo, hi = sorted((phi_from, phi_to))
        inner = [k * SAMPLE_STEP for k in range(math.floor(lo / SAMPLE_STEP) + 1, math.ceil(hi / SAMPLE_STEP))]
        stops = [phi_from, *(inner if phi_to > phi_from else inner[::-1]), phi_to]
        tails = self._tails
        # forward: the states the part may be in at each stop, until every one's tail is known
        layers: list[set[int]] = [{q}]
        for k in range(len(stops) - 1):
            ahead: set[int] = set()
            for s in layers[k]:
                if (s, side, stops[k], phi_to) in tails:
                    continue
                leg = self._opening_leg(s, side, stops[k], stops[k + 1])
                if leg.failure:
                    tails[(q, side, phi_from, phi_to)] = leg
                    return leg
                ahead |= leg.states
            if not ahead:
                break
            layers.append(ahead)
        # backward: each state's outcome from its stop on
        for k in range(len(layers) - 1, -1, -1):
            for s in layers[k]:
                key = (s, side, stops[k], phi_to)
                if key in tails:
                    continue
                if k == len(stops) - 1:
                    tails[key] = Outcome(frozenset([s]))
                    continue
                ends: set[int] = set()
                failure = None
                for t in self._opening_leg(s, side, stops[k], stops[k + 1]).states:
                    out = tails[(t, side, stops[k + 1], phi_to)]
                    if out.failure:
                        failure = out
                        break
                    ends |= out.states
                tails[key] = failure or Outcome(frozenset(ends))
        return tails[(q, side, phi_from, phi_to)]

    def _opening_leg(self, q: int, side: int, phi_from: float, phi_to: float) -> Outcome:
        key = (q, side, phi_from, phi_to)
        out = self._legs.get(key)
        if out is None:
            h0, h1 = half_span(phi_from), half_span(phi_to)
            a = (phi_from, h0 if side == LEFT else -h0)
            b = (phi_to, h1 if side == LEFT else -h1)
            out = self._legs[key] = self.tracker.track(q, [a, b])
        return out
