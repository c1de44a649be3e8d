"""The physical world of the orienter in pymunk: two kinematic palms hinged at the origin and the
part as one rigid dynamic body, with gravity along -y.

Real dynamics, scaled units. Internally one length unit is the part's radius of gyration r_g
(so the part has mass 1 and moment of inertia 1) and gravity is 9.81 / r_g units/s^2: the motion
is exactly that of the real-sized part in real seconds, while Chipmunk's tolerances (slop,
contact bias, rest speeds) act at the part's own scale, whatever its size. Every pose and speed
this class reports is in metres, radians and seconds.

Numerics, chosen for quasi-static fidelity (mechanics-facts, fact 3):
- Fixed time step, 1/600 s by default. At real size that is coarser relative to the part's
  natural period than fact 3's setting (0.04 instead of 0.005 periods for r_g = 20 mm), yet on
  272 frictionless single tilts (8 parts, random openings, every stable start) 600 Hz and
  2400 Hz gave the same end state every time, and 267 of them (98 %) the state the
  quasi-static model predicts; the other 5 overshoot into a shallow neighbouring well.
- Damping of linear and angular velocity, the energy sink that stops a falling part from
  overshooting into the neighbouring well. Fact 3 found 2 /s right for a part with r_g = 1 m;
  what matters is damping per natural period sqrt(r_g / g), so the rate applied is
  `SimParams.linear_damping_per_s * sqrt(1 m / r_g)` (e.g. 14 /s for r_g = 20 mm), likewise for
  the angular rate. It acts on velocities in the world frame (pymunk's own C update, no Python
  per step), so it also drags a part carried by a turning palm, by about c * omega * r / g of
  its weight (~1.5 % for r_g = 20 mm at 30 deg/s). Damping relative to the turning cone instead
  removes that bias but costs a Python velocity callback per step (2.5x slower); on 250 tilts
  of the example parts at mu = 0, 0.1, 0.2 both gave identical end states.
- Contact: restitution 0; Coulomb friction with the contact coefficient equal to mu (pymunk
  multiplies the two shapes' friction: palms 1.0, part mu); collision slop 1e-3 r_g; overlap
  correction such that 1e-3 of an overlap is left after one natural period.
- Palms are pymunk segments of length palm_length, thick (0.25 r_g half-thickness) for robust
  contact, and shifted behind their ideal lines so that their contact surface is exactly the ray
  of the contract: the V the part sees is the ideal one, the hinge apex included.
- Palms move only by angular velocity within the joint speed and acceleration limits; their
  angles are set directly only by `reset`, which takes the part out of the space meanwhile.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pymunk

from palm_planner.geometry import Part, signed_area
from palm_planner.errors import PalmInputError
from palm_sim.config import DeviceParams, SimParams
from palm_sim.decompose import convex_pieces

G = 9.81
PALMS = ("left", "right")


def palm_angles(phi_deg: float, beta_deg: float) -> tuple[float, float]:
    """World direction angles (rad) of the left and right palm rays for pose (phi, beta)."""
    return math.radians(90.0 + phi_deg / 2 + beta_deg), math.radians(90.0 - phi_deg / 2 + beta_deg)


def palm_vectors(palm: str, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """(direction away from the hinge, inward normal) of a palm whose ray has world angle `angle`."""
    d = np.array([math.cos(angle), math.sin(angle)])
    return d, (np.array([d[1], -d[0]]) if palm == "left" else np.array([-d[1], d[0]]))


def check_pose(phi_deg: float, beta_deg: float) -> None:
    """Raise PalmInputError unless (phi, beta) keeps both palms at or above horizontal."""
    if not (0.0 < phi_deg < 180.0 and abs(beta_deg) <= (180.0 - phi_deg) / 2 + 1e-9):
        raise PalmInputError(f"invalid pose phi={phi_deg} beta={beta_deg}: need |beta| <= (180 - phi)/2")


class PalmWorld:
    """pymunk space holding the palms and the part; see the module docstring for the units."""

    def __init__(self, part: Part, mu: float, device: DeviceParams | None = None,
                 sim: SimParams | None = None) -> None:
        if not (math.isfinite(mu) and mu >= 0):
            raise PalmInputError(f"friction coefficient must be finite and >= 0, got {mu}")
        self.part = part
        self.mu = float(mu)
        self.device = device or DeviceParams()
        self.sim = sim or SimParams()
        self.unit = part.radius_of_gyration * part.metres_per_unit  # metres per internal unit
        self.dt = self.sim.time_step_s
        self.natural_period = math.sqrt(self.unit / G)
        self.linear_damping = self.sim.linear_damping_per_s / math.sqrt(self.unit)    # 1/s
        self.angular_damping = self.sim.angular_damping_per_s / math.sqrt(self.unit)  # 1/s
        self._steps = 0

        space = pymunk.Space()
        space.gravity = (0.0, -G / self.unit)
        space.iterations = self.sim.iterations
        space.collision_slop = self.sim.collision_slop
        space.collision_bias = self.sim.overlap_left_per_period ** (1.0 / self.natural_period)
        self._space = space

        length = self.device.palm_length / self.unit
        r = self.sim.palm_radius
        # local +y/-y is away from the V for the left/right palm (inward normals: local -y/+y)
        self._palms = tuple(self._make_palm(length, side * r) for side in (1.0, -1.0))

        self._hull = part.hull_m / self.unit
        bound = float(np.max(np.linalg.norm(self._hull - part.com_m / self.unit, axis=1)))
        self._reach = self.device.palm_length / self.unit + bound   # farthest a resting com can be
        body = pymunk.Body(mass=1.0, moment=1.0)
        body.center_of_gravity = tuple(part.com_m / self.unit)
        hull_area = abs(signed_area(part.hull))
        convex = hull_area - abs(signed_area(part.vertices)) <= 1e-9 * hull_area
        pieces = [part.hull] if convex else convex_pieces(part.vertices)
        self._part_shapes = []
        for piece in pieces:
            shape = pymunk.Poly(body, [tuple(p) for p in piece * part.metres_per_unit / self.unit])
            shape.friction = self.mu
            shape.elasticity = 0.0
            self._part_shapes.append(shape)
        space.damping = math.exp(-self.linear_damping)   # fraction of velocity kept after 1 s
        if self.angular_damping != self.linear_damping:
            body.velocity_func = self._update_velocity
        self._extra_angular = math.exp((self.linear_damping - self.angular_damping) * self.dt)
        self._body = body
        self._in_space = False
        self.reset(self.device.start_phi_deg, self.device.start_beta_deg, (0.0, 2.0 * self.device.palm_length), 0.0)

    def _make_palm(self, length: float, offset: float) -> pymunk.Body:
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        seg = pymunk.Segment(body, (0.0, offset), (length, offset), abs(offset))
        seg.friction = 1.0
        seg.elasticity = 0.0
        self._space.add(body, seg)
        return body

    def _update_velocity(self, body: pymunk.Body, gravity: pymunk.Vec2d, damping: float, dt: float) -> None:
        """pymunk's velocity update with the angular damping at its own rate (installed only when
        it differs from the linear rate, which space.damping applies to both)."""
        pymunk.Body.update_velocity(body, gravity, damping, dt)
        body.angular_velocity *= self._extra_angular

    # --- state ---------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated seconds since construction."""
        return self._steps * self.dt

    @property
    def pose(self) -> tuple[float, float]:
        """Current (phi_deg, beta_deg) of the palms."""
        tl, tr = self._palms[0].angle, self._palms[1].angle
        return math.degrees(tl - tr), (math.degrees(tl + tr) - 180.0) / 2

    @property
    def elevations(self) -> tuple[float, float]:
        """Elevation above horizontal of the left and right palm, degrees."""
        tl, tr = self._palms[0].angle, self._palms[1].angle
        return 180.0 - math.degrees(tl), math.degrees(tr)

    def palm_frame(self, palm: str) -> tuple[np.ndarray, np.ndarray]:
        """(direction away from the hinge, inward normal) of a palm, unit vectors."""
        return palm_vectors(palm, self._palms[PALMS.index(palm)].angle)

    @property
    def part_pose(self) -> tuple[float, float, float]:
        """World position (m) of the part frame's origin and the part's orientation (rad)."""
        p = self._body.position
        return p.x * self.unit, p.y * self.unit, self._body.angle

    def hull_world(self) -> np.ndarray:
        """Hull vertices in world coordinates, metres, contract numbering."""
        c, s = math.cos(self._body.angle), math.sin(self._body.angle)
        p = self._body.position
        return (self._hull @ np.array([[c, s], [-s, c]]) + (p.x, p.y)) * self.unit

    def com_world(self) -> np.ndarray:
        """Centre of mass in world coordinates, metres."""
        w = self._body.local_to_world(self._body.center_of_gravity)
        return np.array([w.x, w.y]) * self.unit

    def at_rest(self) -> bool:
        """Part speeds below the rest thresholds of SimParams (instantaneous)."""
        return (abs(self._body.velocity) < self.sim.rest_speed
                and abs(self._body.angular_velocity) < self.sim.rest_angular_speed)

    def off_palms(self) -> bool:
        """The part has left the V: its centre of mass is below the hinge, behind a palm's line
        (it went past the free end; inside the V it cannot be) or farther from the hinge than the
        palms reach. Vertices are not used: an impact can push one a little into a palm.
        Plain floats, no numpy: this runs every 10 ms of simulated time."""
        c = self._body.local_to_world(self._body.center_of_gravity)
        tl, tr = self._palms[0].angle, self._palms[1].angle
        return (c.y < 0.0 or c.length > self._reach
                or c.x * math.sin(tl) - c.y * math.cos(tl) < 0.0       # behind the left palm line
                or c.y * math.cos(tr) - c.x * math.sin(tr) < 0.0)      # behind the right palm line

    # --- motion --------------------------------------------------------------------------

    def set_joint_rates(self, phi_dot_deg_s: float, beta_dot_deg_s: float) -> None:
        """Drive the palms at these joint rates (deg/s) from now on."""
        self._palms[0].angular_velocity = math.radians(phi_dot_deg_s / 2 + beta_dot_deg_s)
        self._palms[1].angular_velocity = math.radians(-phi_dot_deg_s / 2 + beta_dot_deg_s)

    def step(self, n: int = 1) -> None:
        """Advance n fixed time steps with the current palm rates."""
        space, dt = self._space, self.dt
        for _ in range(n):
            space.step(dt)
        self._steps += n

    def drive_toward(self, phi_deg: float, beta_deg: float, duration_s: float) -> None:
        """Track a commanded pose for `duration_s`, each joint at most at its speed limit (what a
        rate-limited position controller does with a streamed setpoint)."""
        hinge, tilt = self.device.hinge_speed_deg_s, self.device.tilt_speed_deg_s
        for _ in range(max(1, round(duration_s / self.dt))):
            phi, beta = self.pose
            self.set_joint_rates(min(hinge, max(-hinge, (phi_deg - phi) / self.dt)),
                                 min(tilt, max(-tilt, (beta_deg - beta) / self.dt)))
            self.step()
        self.set_joint_rates(0.0, 0.0)

    def move_to(self, phi_deg: float, beta_deg: float) -> bool:
        """Move along the straight segment in (phi, beta) to the target, from rest to rest, with a
        trapezoidal speed profile within both joints' speed and acceleration limits. Returns
        False, stopping the palms where they are, as soon as the part has fallen off."""
        check_pose(phi_deg, beta_deg)
        phi0, beta0 = self.pose
        delta = np.array([phi_deg - phi0, beta_deg - beta0])
        check = self._check_interval()
        since_check = 0
        for ds, run in itertools.groupby(self._profile(delta)):
            self.set_joint_rates(*(delta * (ds / self.dt)))
            n = len(list(run))
            while n > 0:
                k = min(n, check - since_check)
                self.step(k)
                n -= k
                since_check = (since_check + k) % check
                if since_check == 0 and self.off_palms():
                    self.set_joint_rates(0.0, 0.0)
                    return False
        self.set_joint_rates(0.0, 0.0)
        return not self.off_palms()

    def _profile(self, delta: np.ndarray) -> np.ndarray:
        """Fraction of the segment `delta` (deg) covered in each time step: accelerate, cruise,
        decelerate, stretched to a whole number of steps; sums to 1. Cruise steps are exactly
        equal, so they run as one batch."""
        dev = self.device
        span = np.abs(delta)
        if float(np.max(span)) < 1e-12:
            return np.zeros(0)
        with np.errstate(divide="ignore"):
            v = float(np.min(np.array([dev.hinge_speed_deg_s, dev.tilt_speed_deg_s]) / span))
            a = float(np.min(np.array([dev.hinge_accel_deg_s2, dev.tilt_accel_deg_s2]) / span))
        t_acc = min(v / a, math.sqrt(1.0 / a))
        v = a * t_acc
        t_cruise = (1.0 - a * t_acc * t_acc) / v
        total = 2.0 * t_acc + t_cruise
        n = math.ceil(total / self.dt - 1e-9)
        t = np.linspace(0.0, total, n + 1)
        s = np.where(t < t_acc, 0.5 * a * t * t,
                     np.where(t <= t_acc + t_cruise, 0.5 * a * t_acc * t_acc + v * (t - t_acc),
                              1.0 - 0.5 * a * (total - t) ** 2))
        fractions = np.diff(s)
        cruising = (t[:-1] >= t_acc) & (t[1:] <= t_acc + t_cruise)
        fractions[cruising] = v * total / n
        fractions[-1] = 1.0 - float(np.sum(fractions[:-1]))
        return fractions

    def settle(self) -> bool:
        """Hold the palms still until the part has been at rest for settle_time_s (True), or it
        falls off or the timeout passes (False)."""
        self.set_joint_rates(0.0, 0.0)
        chunk = self._check_interval()
        rest = 0.0
        start = self._steps
        while (self._steps - start) * self.dt < self.sim.settle_timeout_s:
            self.step(chunk)
            if self.at_rest():
                rest += chunk * self.dt
                if rest >= self.sim.settle_time_s - 1e-9:
                    return True
            else:
                rest = 0.0
                if self.off_palms():
                    return False
        return False

    def _check_interval(self) -> int:
        """Steps between checks of rest and falls: 10 ms."""
        return max(1, round(0.01 / self.dt))

    # --- placement -----------------------------------------------------------------------

    def reset(self, phi_deg: float, beta_deg: float, origin_xy: tuple[float, float], theta: float) -> None:
        """Put the palms at a pose and the part, motionless, with its frame's origin at
        `origin_xy` (m) and orientation `theta` (rad). The only place where anything is teleported:
        the part leaves the space meanwhile, so no stale contact survives."""
        check_pose(phi_deg, beta_deg)
        if self._in_space:
            self._space.remove(self._body, *self._part_shapes)
        for palm, angle in zip(self._palms, palm_angles(phi_deg, beta_deg)):
            palm.angle = angle
            palm.angular_velocity = 0.0
        body = self._body
        body.angle = theta
        body.position = (origin_xy[0] / self.unit, origin_xy[1] / self.unit)
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0
        self._space.add(body, *self._part_shapes)
        self._in_space = True
