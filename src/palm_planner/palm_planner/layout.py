"""Geometry of the pictures, in the world frame (CONTRACT section 1), computed from the
mechanics and nothing else: where the palms are at a pose, where the part lies in a state,
the panels of a plan's storyboard, the nodes and arcs of the transition graph and the
equivalence regions in the (phi, beta) plane.

Pure functions of plain values (numpy, no matplotlib), so tests check the drawn geometry
itself: that a part drawn in state (edge, palm) has that edge on that palm and touches the
other palm, as the mechanics says.

A state's pose is the mechanics' (`ConeMechanics.configure` / `push_into_cone`): the edge
flush on its palm and the part pushed along it into the V until it touches the other palm.
That one pose also covers a leaning state (CONTRACT section 1: a vertex on one palm, the
edge flush against the other), which is the same contact geometry with the weight on the
vertex. Angles are radians here; degrees appear only in the text the renderer writes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from palm_planner.friction import held_regions
from palm_planner.mechanics import LEFT, PALM_NAMES, ConeMechanics, half_span, palm_elevations
from palm_planner.motions import CCW, CW, DeviceLimits, MotionLibrary, tilt_end, tilt_start
from palm_planner.plan_io import Plan

FLAT_TOL = 1e-9   # radians: a palm this close to horizontal is horizontal


def rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def palm_directions(phi: float, beta: float) -> np.ndarray:
    """(2, 2) unit vectors from the hinge along the left and right palm, world frame: the
    left palm's ray is at 90 + phi/2 + beta degrees from +x, the right one's at 90 - phi/2 + beta."""
    angles = (0.5 * math.pi + 0.5 * phi + beta, 0.5 * math.pi - 0.5 * phi + beta)
    return np.array([[math.cos(a), math.sin(a)] for a in angles])


def palm_inward_normals(phi: float, beta: float) -> np.ndarray:
    """(2, 2) unit normals of the left and right palm pointing into the V, world frame."""
    d = palm_directions(phi, beta)
    return np.array([[d[0, 1], -d[0, 0]], [-d[1, 1], d[1, 0]]])


def palm_segments(phi: float, beta: float, length: float) -> np.ndarray:
    """(2, 2, 2): for the left and right palm, the hinge (origin) and the palm's free end."""
    d = palm_directions(phi, beta)
    return np.stack([np.zeros((2, 2)), length * d], axis=1)


@dataclass(frozen=True)
class StateLayout:
    """One state of the part drawn at one pose, world frame, metres."""

    state: int
    edge: int
    palm: int                  # 0 left, 1 right: the palm the edge lies flush on
    outline: np.ndarray        # (n, 2) the part's outline as given
    hull: np.ndarray           # (m, 2) its convex hull, contract numbering
    com: np.ndarray            # (2,)
    resting_edge: np.ndarray   # (2, 2) hull vertices edge and edge+1, on the palm
    support: int               # the hull vertex that touches the other palm
    orientation: float         # world orientation of the part frame
    leaning: bool              # the other palm is horizontal: the part leans on this one

    @property
    def name(self) -> str:
        return f"{self.edge}:{PALM_NAMES[self.palm]}"


def state_layout(mech: ConeMechanics, q: int, phi: float, beta: float) -> StateLayout:
    """State q at pose (phi, beta) where the mechanics puts it: orientation from
    `configure(phi).psi`, position from `push_into_cone`, turned from the cone frame into the
    world frame by beta."""
    part = mech.part
    psi = float(mech.configure(phi).psi[q])
    rel, com_cone, jl, jr = mech.push_into_cone(np.array([psi]), phi)
    turn = rotation(beta)
    com = turn @ com_cone[0]
    theta = psi + beta
    to_world = rotation(theta)

    def place(points: np.ndarray) -> np.ndarray:
        return (points * part.metres_per_unit - part.com_m) @ to_world.T + com

    hull = (com_cone[0] + rel[0]) @ turn.T
    edge, palm = q % mech.m, q // mech.m
    elevations = palm_elevations(phi, beta)
    return StateLayout(
        state=q, edge=edge, palm=palm, outline=place(part.vertices), hull=hull, com=com,
        resting_edge=hull[[edge, (edge + 1) % mech.m]],
        support=int(jr[0] if palm == LEFT else jl[0]), orientation=theta,
        leaning=abs(elevations[1 - palm]) <= FLAT_TOL < elevations[palm])


# --- plan storyboard ---------------------------------------------------------------------

@dataclass(frozen=True)
class Panel:
    """One picture of the storyboard: the device at `pose` with every state of `belief`."""

    step: int                        # 0: the initial belief at the start pose
    pose: tuple[float, float]        # (phi, beta), radians
    palms: np.ndarray                # palm_segments at the pose, palm_length long
    states: tuple[StateLayout, ...]
    direction: str | None            # None for the initial panel
    phi: float | None                # the step's tilt opening
    margin: float | None             # its opening margin
    goal: bool                       # the belief is the goal (or its symmetry class)


def plan_panels(plan: Plan, mech: ConeMechanics) -> list[Panel]:
    """The initial belief at the start pose, then each step's belief at the step's end pose."""
    goal = set(plan.goal_class or [plan.goal])

    def panel(step: int, pose_deg, belief, direction=None, phi=None, margin=None) -> Panel:
        phi_p, beta_p = (math.radians(v) for v in pose_deg)
        return Panel(step, (phi_p, beta_p), palm_segments(phi_p, beta_p, mech.palm_length),
                     tuple(state_layout(mech, q, phi_p, beta_p) for q in sorted(belief)),
                     direction, phi, margin, set(belief) <= goal)

    panels = [panel(0, plan.start_pose, plan.initial)]
    for k, st in enumerate(plan.steps or [], 1):
        panels.append(panel(k, st.waypoints[-1], st.belief, st.direction,
                            math.radians(st.phi_deg), math.radians(st.phi_margin_deg)))
    return panels


def panel_views(panels: list[Panel], pad: float) -> list[tuple[float, float, float, float]]:
    """(x0, x1, y0, y1) of each panel: all of one size, so every panel has one scale,
    each centred on its own hinge and outlines; `pad` times the largest side added all round."""
    boxes = []
    for p in panels:
        pts = np.vstack([np.zeros((1, 2))] + [s.outline for s in p.states] + [s.hull for s in p.states])
        boxes.append((pts.min(axis=0), pts.max(axis=0)))
    size = np.max([hi - lo for lo, hi in boxes], axis=0)
    size = size + 2.0 * pad * float(np.max(size))
    views = []
    for lo, hi in boxes:
        mid = 0.5 * (lo + hi)
        views.append((mid[0] - 0.5 * size[0], mid[0] + 0.5 * size[0], mid[1] - 0.5 * size[1], mid[1] + 0.5 * size[1]))
    return views


# --- transition graph --------------------------------------------------------------------

@dataclass(frozen=True)
class GraphNode:
    state: int
    name: str
    centre: np.ndarray                 # (2,) in graph coordinates
    drawing: StateLayout               # the state at rest with a palm horizontal, in graph coordinates
    palms: np.ndarray                  # (2, 2, 2) the palms of that drawing, in graph coordinates
    plan_steps: int | None             # steps of the homing plan to this state, None if none


@dataclass(frozen=True)
class GraphArc:
    source: int
    target: int
    direction: str                     # "cw" | "ccw"
    intervals: tuple[tuple[float, float], ...]   # opening intervals, degrees (graph attribute)
    path: np.ndarray                   # (k, 2) polyline from the source's footprint to the target's


NODE_RADIUS = 1.0                       # graph units
NODE_SPACING = 4.6 * NODE_RADIUS        # between neighbours on the ring: room for the labels of their arcs
ARC_BEND = {CW: 0.18, CCW: 0.36}        # bulge to the right of the travel, fraction of the chord
LOOP_SIZE = {CW: 0.45 * NODE_RADIUS, CCW: 0.68 * NODE_RADIUS}   # self-loops: one inside the other
ARC_CLEARANCE = 0.15 * NODE_RADIUS      # an arc keeps this far from every other node's footprint
NAME_BOX = (1.25 * NODE_RADIUS, 0.5 * NODE_RADIUS)   # half-width and height of the room for a node's name, under it


def in_footprint(points: np.ndarray, centre: np.ndarray, grow: float = 0.0) -> np.ndarray:
    """Which points fall on a node: its disc or the room for its name just under it."""
    rel = points - centre
    disc = np.linalg.norm(rel, axis=1) < NODE_RADIUS + grow
    name = ((np.abs(rel[:, 0]) < NAME_BOX[0] + grow) & (rel[:, 1] < -NODE_RADIUS + grow)
            & (rel[:, 1] > -NODE_RADIUS - NAME_BOX[1] - grow))
    return disc | name


def _scaled(layout: StateLayout, palms: np.ndarray, centre: np.ndarray, radius: float):
    """The drawing of a state fitted into a circle of `radius` around `centre`."""
    pts = np.vstack([layout.outline, layout.hull, palms.reshape(-1, 2)])
    mid = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    scale = radius / float(np.max(np.linalg.norm(pts - mid, axis=1)))

    def f(p: np.ndarray) -> np.ndarray:
        return (p - mid) * scale + centre

    drawn = replace(layout, outline=f(layout.outline), hull=f(layout.hull), com=f(layout.com),
                    resting_edge=f(layout.resting_edge))
    return drawn, f(palms)


def _arc_path(a: np.ndarray, b: np.ndarray, bend: float) -> np.ndarray:
    """A quadratic Bezier from node a to node b bulging by `bend` times the chord to the
    right of the travel (so q->r and r->q part), cut where it leaves and reaches the nodes'
    footprints."""
    chord = b - a
    ctrl = 0.5 * (a + b) + bend * np.array([chord[1], -chord[0]])
    t = np.linspace(0.0, 1.0, 241)[:, None]
    pts = (1 - t) ** 2 * a + 2 * (1 - t) * t * ctrl + t ** 2 * b
    return pts[~in_footprint(pts, a) & ~in_footprint(pts, b)]


def _clear_arc(a: np.ndarray, b: np.ndarray, bend: float, others: list[np.ndarray]) -> np.ndarray:
    """The arc from a to b with the least change of bulge from `bend` (more to its side
    first, then to the other side) that passes over no other node, so an arc is never
    mistaken for one that starts or ends there."""
    steps = np.arange(0.0, 0.81, 0.08)
    for extra in [*steps, *(-bend - steps)]:
        path = _arc_path(a, b, bend + extra)
        if not any(in_footprint(path, c, ARC_CLEARANCE).any() for c in others):
            return path
    return _arc_path(a, b, bend)


def _loop_path(centre: np.ndarray, size: float) -> np.ndarray:
    """A self-loop of radius `size` outside the ring (sideways for the nodes low on it,
    whose names hang under them), from the node's footprint back to it."""
    outward = centre / np.linalg.norm(centre)
    if outward[1] < -0.3:
        outward = np.array([math.copysign(1.0, outward[0]) if abs(outward[0]) > 1e-9 else 1.0, -0.3])
        outward /= np.linalg.norm(outward)
    c = centre + outward * (NODE_RADIUS + 0.6 * size)
    start = math.atan2(-outward[1], -outward[0])
    t = np.linspace(0.0, 2.0 * math.pi, 241) + start
    pts = c + size * np.stack([np.cos(t), np.sin(t)], -1)
    return pts[~in_footprint(pts, centre)]


def rest_pose(mech: ConeMechanics, q: int, phi: float, phi_range: tuple[float, float]) -> tuple[float, float]:
    """A pose at which state q rests (frictionless), to draw it by: its palm horizontal at
    opening phi, else the other palm horizontal (it leans on its palm), else the middle of
    its region at phi, else where its region is widest over `phi_range`; its palm
    horizontal at phi if it rests nowhere."""
    h = half_span(phi)
    own, other = (h, -h) if q // mech.m == LEFT else (-h, h)
    for beta in (own, other):
        if mech.is_stable(q, phi, beta):
            return phi, beta
    best, width = (phi, own), 0.0
    for p in [phi, *np.linspace(*phi_range, 57)]:
        cfg = mech.configure(float(p))
        lo, hi = np.clip([cfg.lo[q], cfg.hi[q]], -half_span(p), half_span(p))
        if hi - lo > width + 1e-9:        # nan (empty) compares false
            best, width = (float(p), float(0.5 * (lo + hi))), float(hi - lo)
            if p == phi:
                break
    return best


def ring_order(graph, m: int) -> list[int]:
    """The states around the ring: edge order on the left palm, the right palm's states
    interleaved, 0:left, k:right, 1:left, k+1:right, ..., with the shift k that makes the
    arcs of the graph shortest (a tilt moves the part to the other palm, by a few edges)."""
    def order(k: int) -> list[int]:
        return [q for e in range(m) for q in (e, m + (e + k) % m)]

    def cost(k: int) -> int:
        pos = {q: i for i, q in enumerate(order(k))}
        n = 2 * m
        return sum(min((pos[q] - pos[r]) % n, (pos[r] - pos[q]) % n) for q, r in graph.edges())

    return order(min(range(m), key=cost))


def graph_layout(graph, mech: ConeMechanics, limits: DeviceLimits,
                 plan_steps: dict[int, int]) -> tuple[list[GraphNode], list[GraphArc]]:
    """The states on a ring (`ring_order`), each drawn at rest (`rest_pose`, mostly with its
    palm horizontal at the start opening); one arc per (source, target, direction) of the
    transition graph, self-loops outside the ring. `plan_steps`: goal state -> steps of
    its plan."""
    m = mech.m
    order = ring_order(graph, m)
    ring_radius = max(3.0, NODE_SPACING * len(order) / (2.0 * math.pi))
    nodes: dict[int, GraphNode] = {}
    for i, q in enumerate(order):
        angle = 0.5 * math.pi - 2.0 * math.pi * i / len(order)
        centre = ring_radius * np.array([math.cos(angle), math.sin(angle)])
        pose = rest_pose(mech, q, limits.start[0], (limits.phi_min, limits.phi_max))
        layout = state_layout(mech, q, *pose)
        reach = 1.25 * float(np.max(np.linalg.norm(layout.hull, axis=1)))
        drawing, palms = _scaled(layout, palm_segments(*pose, reach), centre, 0.92 * NODE_RADIUS)
        nodes[q] = GraphNode(q, layout.name, centre, drawing, palms, plan_steps.get(q))
    arcs = []
    for q, r, data in graph.edges(data=True):
        for direction in (CW, CCW):
            spans = tuple((float(a), float(b)) for a, b in data[direction])
            if not spans:
                continue
            a, b = nodes[q].centre, nodes[r].centre
            if q == r:
                path = _loop_path(a, LOOP_SIZE[direction])
            else:
                others = [n.centre for t, n in nodes.items() if t not in (q, r)]
                path = _clear_arc(a, b, ARC_BEND[direction], others)
            arcs.append(GraphArc(q, r, direction, spans, path))
    return [nodes[q] for q in order], arcs


def interval_text(intervals, per_line: int = 2) -> list[str]:
    """'20-72.5, 80-95' lines of opening intervals (degrees), `per_line` to a line; an
    interval narrower than the 0.1 degree shown is one opening."""
    def deg(v: float) -> str:
        return f"{v:.1f}".rstrip("0").rstrip(".")
    parts = [deg(a) if deg(a) == deg(b) else f"{deg(a)}\u2013{deg(b)}" for a, b in intervals]
    return [", ".join(parts[i:i + per_line]) for i in range(0, len(parts), per_line)]


# --- equivalence regions -----------------------------------------------------------------

@dataclass(frozen=True)
class RegionBand:
    """A state's region over a grid of openings: the tilts beta in [lo, hi] at each phi
    (nan where empty), frictionless (`lo`, `hi`) and held with friction mu (`held_lo`, ...)."""

    state: int
    phi: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    held_lo: np.ndarray
    held_hi: np.ndarray


def region_bands(mech: ConeMechanics, phis: np.ndarray, mu: float) -> list[RegionBand]:
    """Every state's equivalence region (frictionless) and held region at friction mu over
    the openings `phis`, with ends at a pose limit put at the limit; a state whose contacts
    would leave the palms has an empty region there."""
    n = mech.n_states
    out = np.full((4, n, len(phis)), np.nan)
    for k, phi in enumerate(phis):
        cfg = mech.configure(float(phi))
        h = half_span(float(phi))
        on = cfg.reach <= mech.palm_length
        bounds = (cfg.lo, cfg.hi) + (held_regions(cfg, mu) if mu > 0 else (cfg.lo, cfg.hi))
        for j, b in enumerate(bounds):
            out[j, :, k] = np.where(on, np.clip(b, -h, h), np.nan)
    return [RegionBand(q, np.asarray(phis), *out[:, q, :]) for q in range(n)]


def tilt_segments(library: MotionLibrary) -> list[tuple[str, float, float, float]]:
    """(direction, phi, beta from, beta to) of every tilt of the library: a vertical segment
    in the (phi, beta) plane; a half tilt starts at the start pose."""
    out = []
    for mo in library.half + library.full[CW] + library.full[CCW]:
        begin = library.limits.start if mo.kind == "half" else tilt_start(mo.direction, mo.phi)
        out.append((mo.direction, mo.phi, begin[1], tilt_end(mo.direction, mo.phi)[1]))
    return out
