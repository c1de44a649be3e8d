"""The simulated device as the simulator node runs it, without ROS: a PalmWorld whose palms track
a streamed setpoint (rate-limited, as a position controller does), advanced in fixed chunks of
simulated time, with the part's situation reported as settled states.

The palms move along the straight line from their pose to the setpoint (see `advance`).
`SimDevice.observation()` is 'moving' until the part has been at rest for settle_time_s, so an
observer never sees a passing rest as a state; 'fell' and 'wedged' are as observer.observe says.
Setpoints outside the joint limits or the valid poses are clamped to the nearest valid pose.
"""
from __future__ import annotations

import math

import numpy as np

from palm_planner.errors import PalmInputError
from palm_planner.geometry import Part
from palm_sim.config import DeviceParams, SimParams
from palm_sim.observer import Observation, observe
from palm_sim.placement import drop, place
from palm_sim.world import PALMS, PalmWorld

CHUNK_S = 0.01   # simulated time per advance at real time or slower (and per published joint state)


def chunk_for(time_scale: float) -> float:
    """Simulated time per advance at `time_scale`: 10 ms, or 10 ms of wall time when faster than
    real time, so that the node publishes (and its subscribers wake) at most 100 times a wall
    second whatever the speed-up; at 3x, 300 wakes a second per topic saturated two cores."""
    return CHUNK_S * max(1.0, time_scale)


class SimDevice:
    """The world, its setpoint and the rest tracking behind the simulator node."""

    def __init__(self, part: Part, mu: float, device: DeviceParams, sim: SimParams, chunk_s: float = CHUNK_S):
        self.world = PalmWorld(part, mu, device, sim)
        self.device = device
        self.steps_per_chunk = max(1, round(chunk_s / self.world.dt))
        self.target = (device.start_phi_deg, device.start_beta_deg)
        self._rest_since: float | None = None
        self._last = Observation("moving")

    @property
    def time(self) -> float:
        return self.world.time

    def set_target(self, phi_deg: float, beta_deg: float) -> bool:
        """Track this pose from now on, clamped into the valid poses; False when clamping changed it
        (beyond the rounding of a pose on the boundary, sent in radians)."""
        if not (math.isfinite(phi_deg) and math.isfinite(beta_deg)):
            return False
        d = self.device
        phi = min(d.phi_max_deg, max(d.phi_min_deg, phi_deg))
        room = (180.0 - phi) / 2
        beta = min(room, max(-room, beta_deg))
        self.target = (phi, beta)
        return abs(phi - phi_deg) <= 1e-6 and abs(beta - beta_deg) <= 1e-6

    def advance(self) -> None:
        """One chunk of simulated time with the palms tracking the target along the straight line
        from where they are, both joints slowed by one factor so that neither exceeds its speed
        limit: a device that lags its setpoints stays on the planned path (a joint racing ahead
        on its own could take a palm below horizontal)."""
        w, d = self.world, self.device
        dt = w.dt
        for _ in range(self.steps_per_chunk):
            phi, beta = w.pose
            dphi, dbeta = self.target[0] - phi, self.target[1] - beta
            k = min(1.0, d.hinge_speed_deg_s * dt / max(abs(dphi), 1e-12), d.tilt_speed_deg_s * dt / max(abs(dbeta), 1e-12))
            w.set_joint_rates(k * dphi / dt, k * dbeta / dt)
            w.step()
        w.set_joint_rates(0.0, 0.0)
        self._track_rest()

    def _track_rest(self) -> None:
        seen = observe(self.world)
        if seen.kind == "moving" or seen.kind == "fell":
            self._rest_since = None
            self._last = seen
            return
        if self._rest_since is None:
            self._rest_since = self.world.time
        settled = self.world.time - self._rest_since >= self.world.sim.settle_time_s - 1e-9
        self._last = seen if settled else Observation("moving")

    def observation(self) -> Observation:
        return self._last

    def reset(self, random_drop: bool, edge: int, palm: int, seed: int) -> Observation:
        """Palms to the start pose; the part placed in (edge, palm) or dropped with `seed`, then
        settled. PalmInputError for a state the part does not have."""
        d = self.device
        if random_drop:
            drop(self.world, np.random.default_rng(seed), d.start_phi_deg, d.start_beta_deg)
        else:
            if palm not in (0, 1):
                raise PalmInputError(f"palm {palm} must be LEFT (0) or RIGHT (1)")
            place(self.world, edge, PALMS[palm], d.start_phi_deg, d.start_beta_deg)
            self.world.settle()
        self.target = (d.start_phi_deg, d.start_beta_deg)
        self._last = observe(self.world)   # settle() has just waited for a settled rest
        self._rest_since = None if self._last.kind in ("moving", "fell") else self.world.time - self.world.sim.settle_time_s
        return self._last
