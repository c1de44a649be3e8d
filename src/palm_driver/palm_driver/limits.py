"""The device's limits as the driver enforces them (config/device.yaml, degrees and seconds), and
the driver's own settings. ROS-free: the node builds DriverSettings from its parameters."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from palm_planner.config import find_config_dir, read_params
from palm_planner.errors import PalmInputError


def _positive(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise PalmInputError(f"parameter {name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class DeviceLimits:
    """Joint position, speed and acceleration limits and the valid-pose rule (both palms at or
    above horizontal, up to horizontal_margin_deg below it)."""

    phi_min_deg: float = 20.0
    phi_max_deg: float = 160.0
    hinge_speed_deg_s: float = 30.0
    tilt_speed_deg_s: float = 30.0
    hinge_accel_deg_s2: float = 120.0
    tilt_accel_deg_s2: float = 120.0
    horizontal_margin_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("hinge_speed_deg_s", "tilt_speed_deg_s", "hinge_accel_deg_s2", "tilt_accel_deg_s2"):
            _positive(name, getattr(self, name))
        if not 0 < self.phi_min_deg <= self.phi_max_deg < 180:
            raise PalmInputError("need 0 < phi_min_deg <= phi_max_deg < 180")
        if not 0 <= self.horizontal_margin_deg < 10:
            raise PalmInputError("horizontal_margin_deg must be in [0, 10)")

    @property
    def speed(self) -> tuple[float, float]:
        return self.hinge_speed_deg_s, self.tilt_speed_deg_s

    @property
    def accel(self) -> tuple[float, float]:
        return self.hinge_accel_deg_s2, self.tilt_accel_deg_s2

    def pose_error(self, phi_deg: float, beta_deg: float) -> str | None:
        """Why (phi, beta) is not a pose the device may take, or None when it may."""
        if not (math.isfinite(phi_deg) and math.isfinite(beta_deg)):
            return "not a finite pose"
        if not self.phi_min_deg - 1e-9 <= phi_deg <= self.phi_max_deg + 1e-9:
            return f"opening {phi_deg:.3f} deg outside the joint limits [{self.phi_min_deg:g}, {self.phi_max_deg:g}]"
        room = (180.0 - phi_deg) / 2 + self.horizontal_margin_deg
        if abs(beta_deg) > room + 1e-9:
            palm = "right" if beta_deg < 0 else "left"
            return (f"tilt {beta_deg:.3f} deg puts the {palm} palm below horizontal "
                    f"(|tilt| must be <= {room:.3f} at opening {phi_deg:.3f})")
        return None

    def clamp(self, phi_deg: float, beta_deg: float) -> tuple[float, float]:
        """The nearest pose the device may take (a last guard on every setpoint)."""
        phi = min(self.phi_max_deg, max(self.phi_min_deg, phi_deg))
        room = (180.0 - phi) / 2 + self.horizontal_margin_deg
        return phi, min(room, max(-room, beta_deg))


@dataclass(frozen=True)
class DriverSettings:
    """How the driver runs a plan: setpoint rate, how close the joints must come to a step's end
    pose, the settle dwell there, and the timeouts that abort a goal."""

    limits: DeviceLimits = field(default_factory=DeviceLimits)
    rate_hz: float = 100.0
    tolerance_deg: float = 0.5        # joints within this of a step's end pose = arrived
    settle_dwell_s: float = 0.5       # then hold this long before the step counts as done
    arrive_timeout_s: float = 5.0     # abort when not arrived this long after the last setpoint
    joint_state_timeout_s: float = 1.0  # abort when /joint_states is older than this (wall clock)
    start_tolerance_deg: float = 1.0  # the device must be this close to the plan's first pose
    # Trajectories use this fraction of the speed and acceleration limits: a rate-limited joint
    # controller that fell behind (a late or lost setpoint) can then catch up instead of lagging
    # for the rest of the motion.
    speed_scale: float = 0.8

    def __post_init__(self) -> None:
        for name in ("rate_hz", "tolerance_deg", "arrive_timeout_s", "joint_state_timeout_s", "start_tolerance_deg"):
            _positive(name, getattr(self, name))
        if not 0 < self.speed_scale <= 1:
            raise PalmInputError(f"speed_scale must be in (0, 1], got {self.speed_scale!r}")
        if not (math.isfinite(self.settle_dwell_s) and self.settle_dwell_s >= 0):
            raise PalmInputError(f"settle_dwell_s must be >= 0, got {self.settle_dwell_s!r}")

    @property
    def motion_limits(self) -> DeviceLimits:
        """The limits trajectories are planned with: speed and acceleration times speed_scale."""
        k, lim = self.speed_scale, self.limits
        return replace(lim, hinge_speed_deg_s=k * lim.hinge_speed_deg_s, tilt_speed_deg_s=k * lim.tilt_speed_deg_s,
                       hinge_accel_deg_s2=k * lim.hinge_accel_deg_s2, tilt_accel_deg_s2=k * lim.tilt_accel_deg_s2)


LIMIT_KEYS = ("phi_min_deg", "phi_max_deg", "hinge_speed_deg_s", "tilt_speed_deg_s", "hinge_accel_deg_s2",
              "tilt_accel_deg_s2", "horizontal_margin_deg")


def device_values(config_dir: Path | None = None) -> dict[str, float]:
    """The driver's keys of config/device.yaml (limits and settle_dwell_s), for parameter defaults."""
    d = Path(config_dir) if config_dir is not None else find_config_dir()
    defaults: dict[str, float] = {k: getattr(DeviceLimits(), k) for k in LIMIT_KEYS}
    defaults["settle_dwell_s"] = DriverSettings().settle_dwell_s
    if d is not None and (d / "device.yaml").is_file():
        values = read_params(d / "device.yaml", "palm_driver")
        defaults.update({k: float(values[k]) for k in defaults if isinstance(values.get(k), (int, float))
                         and not isinstance(values.get(k), bool)})
    return defaults


def settings_from_values(values: dict[str, Any]) -> DriverSettings:
    """DriverSettings from a flat mapping of parameter values (unknown keys ignored)."""
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise PalmInputError(f"parameter {k} must be a number, got {v!r}")
    limits = DeviceLimits(**{k: float(values[k]) for k in LIMIT_KEYS if k in values})
    fields = ("rate_hz", "tolerance_deg", "settle_dwell_s", "arrive_timeout_s", "joint_state_timeout_s",
              "start_tolerance_deg", "speed_scale")
    return DriverSettings(limits, **{k: float(values[k]) for k in fields if k in values})
