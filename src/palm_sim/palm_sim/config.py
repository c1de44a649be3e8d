"""Device and simulator parameters, with their defaults, and the loader of config/device.yaml and
config/sim.yaml.

config/device.yaml is a flat mapping of device facts (a ROS `<node>: ros__parameters:` layout is
read too); config/sim.yaml uses the ROS parameter-file layout, so the simulator node can take it
with `--params-file`; this library reads the same files. In a ROS file, parameters under `/**`
apply to every node and `palm_sim`'s own section overrides them. Keys that are not simulator or
device parameters (`mu`, `time_scale`, driver settings) belong to their owners and are ignored.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from palm_planner.config import find_config_dir, read_params
from palm_planner.errors import PalmInputError


@dataclass(frozen=True)
class DeviceParams:
    """The physical device: palm length (m), opening limits, start pose and joint limits (deg)."""

    palm_length: float = 0.3
    phi_min_deg: float = 20.0
    phi_max_deg: float = 160.0
    start_phi_deg: float = 90.0        # device.yaml: start_pose.phi_deg
    start_beta_deg: float = 0.0        # device.yaml: start_pose.beta_deg
    hinge_speed_deg_s: float = 30.0    # phi
    tilt_speed_deg_s: float = 30.0     # beta
    hinge_accel_deg_s2: float = 120.0
    tilt_accel_deg_s2: float = 120.0

    def __post_init__(self) -> None:
        _require_positive(self, "palm_length", "hinge_speed_deg_s", "tilt_speed_deg_s",
                          "hinge_accel_deg_s2", "tilt_accel_deg_s2")
        if not 0 < self.phi_min_deg <= self.phi_max_deg < 180:
            raise PalmInputError("need 0 < phi_min_deg <= phi_max_deg < 180")


@dataclass(frozen=True)
class SimParams:
    """Numerics of the simulation. Lengths are in units of the part's radius of gyration r_g, so
    one setting suits parts of every size (see world.py)."""

    time_step_s: float = 1.0 / 600.0
    iterations: int = 20
    # Damping rates (1/s) as for a part with r_g = 1 m (mechanics-facts, fact 3); the world
    # applies rate * sqrt(1 m / r_g), which keeps the damping per natural period sqrt(r_g / g)
    # the same at every size.
    linear_damping_per_s: float = 2.0
    angular_damping_per_s: float = 2.0
    settle_time_s: float = 0.2            # at rest this long = settled
    settle_timeout_s: float = 10.0
    collision_slop: float = 1e-3          # allowed overlap, r_g
    overlap_left_per_period: float = 1e-3  # fraction of an overlap left after sqrt(r_g / g)
    palm_radius: float = 0.25             # half-thickness of a palm, behind its surface, r_g
    rest_speed: float = 0.01              # r_g per second, centre of mass
    rest_angular_speed: float = 0.01      # rad/s
    contact_tol: float = 0.01             # a vertex this close to a palm touches it, r_g
    flush_tol_deg: float = 1.0            # an edge this close to parallel lies flush

    def __post_init__(self) -> None:
        _require_positive(self, *(f.name for f in dataclasses.fields(self) if "damping" not in f.name))
        if min(self.linear_damping_per_s, self.angular_damping_per_s) < 0:
            raise PalmInputError("damping rates must be >= 0")
        if self.time_step_s > 1.0 / 500 + 1e-9:
            raise PalmInputError(f"time_step_s must be at most 1/500 s for contact fidelity, got {self.time_step_s}")
        if self.overlap_left_per_period >= 1:
            raise PalmInputError("overlap_left_per_period must be below 1")


def _require_positive(params: object, *names: str) -> None:
    for name in names:
        if not getattr(params, name) > 0:
            raise PalmInputError(f"parameter {name} must be positive, got {getattr(params, name)!r}")


P = TypeVar("P", DeviceParams, SimParams)


def params_from_mapping(cls: type[P], values: dict[str, Any]) -> P:
    """Build `cls` from a parameter mapping, ignoring keys it does not have."""
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name not in values:
            continue
        v = values[f.name]
        want = int if f.type in (int, "int") else float
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (want is int and not isinstance(v, int)):
            raise PalmInputError(f"parameter {f.name} must be a number, got {v!r}")
        if not math.isfinite(v):
            raise PalmInputError(f"parameter {f.name} must be finite, got {v!r}")
        kwargs[f.name] = want(v)
    return cls(**kwargs)


def load_params(config_dir: Path | None = None) -> tuple[DeviceParams, SimParams]:
    """Device and simulator parameters from config/device.yaml and config/sim.yaml; defaults for
    a missing file or key."""
    d = Path(config_dir) if config_dir is not None else find_config_dir()
    device_values: dict[str, Any] = {}
    sim_values: dict[str, Any] = {}
    if d is not None and (d / "device.yaml").is_file():
        device_values = read_params(d / "device.yaml")
        start = device_values.get("start_pose")
        if isinstance(start, dict):
            device_values.update({f"start_{k}": v for k, v in start.items()})
    if d is not None and (d / "sim.yaml").is_file():
        sim_values = read_params(d / "sim.yaml")
    return params_from_mapping(DeviceParams, device_values), params_from_mapping(SimParams, sim_values)
