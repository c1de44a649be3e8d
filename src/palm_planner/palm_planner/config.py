"""Reading the project's parameter files (config/*.yaml): flat mappings or the ROS parameter
file layout, so nodes take the same files with `--params-file` and libraries read them
directly; and the planner's settings from config/device.yaml and config/planner.yaml.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from palm_planner import yaml_io
from palm_planner.errors import PalmInputError
from palm_planner.friction import FrictionRange
from palm_planner.motions import DeviceLimits


def read_params(path: Path, node: str = "palm_sim") -> dict[str, Any]:
    """The parameters in a YAML file: a flat mapping as it is, or what `node` sees in a ROS
    parameter file (`/**` first, then its own section, else every other section)."""
    try:
        doc = yaml_io.load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise PalmInputError(f"cannot read parameter file {path}: {exc}".splitlines()[0]) from exc
    if not isinstance(doc, dict):
        raise PalmInputError(f"parameter file {path} is not a mapping")
    sections = [k for k, v in doc.items() if isinstance(v, dict) and "ros__parameters" in v]
    if not sections:
        return doc
    chosen = [k for k in ("/**", node) if k in sections] if node in sections else sections
    out: dict[str, Any] = {}
    for key in sorted(chosen, key=lambda k: k != "/**"):
        params = doc[key]["ros__parameters"]
        if not isinstance(params, dict):
            raise PalmInputError(f"parameter file {path}: {key}.ros__parameters is not a mapping")
        out.update(params)
    return out


def find_config_dir(start: Path | None = None) -> Path | None:
    """The repository's config/ directory: searched upward from `start` (default: the working
    directory), then from this file; else the copy a colcon install keeps in
    share/palm_planner/config (this file is then <prefix>/lib/pythonX.Y/site-packages/palm_planner/),
    so that `ros2 run` finds the device's files from any working directory."""
    here = Path(__file__).resolve().parent
    for base in (Path(start or Path.cwd()).resolve(), here):
        for d in (base, *base.parents):
            if _is_config_dir(d / "config"):
                return d / "config"
    if len(here.parents) > 3 and _is_config_dir(installed := here.parents[3] / "share" / "palm_planner" / "config"):
        return installed
    return None


def _is_config_dir(d: Path) -> bool:
    return (d / "device.yaml").is_file() or (d / "sim.yaml").is_file()


def _number(values: dict[str, Any], key: str, default: float, source: str) -> float:
    v = values.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise PalmInputError(f"{source}: {key} must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class PlannerSettings:
    """Device limits, friction range and search resolution, in radians and metres."""

    limits: DeviceLimits
    friction: FrictionRange
    resolution: float
    search_time_budget: float = 60.0   # seconds one search may take before it gives up
    # tilt (rad) the palms may cover while a part that lost its state falls (0: it lands at once)
    fall_lag: float = 0.0
    # full tilts at openings closer than this (rad) to a change of their map are not used
    min_margin: float = 0.0
    # a state left where its two pivots fail within this tilt (rad) of each other may fall
    # either way (mechanics.pivot_gap; 0: always in its pivot's sense); frictionless plans only
    # (planning.Planner)
    pivot_tie: float = 0.0


# The planner's parameters by name, with the defaults used where the files leave one out:
# device.yaml's keys (start_pose's two dotted, as a ROS parameter file names nested keys) and
# planner.yaml's. The planner node declares exactly these as its ROS parameters.
DEVICE_PARAM_DEFAULTS = {"palm_length": 0.3, "phi_min_deg": 20.0, "phi_max_deg": 160.0,
                         "start_pose.phi_deg": 90.0, "start_pose.beta_deg": 0.0, "tilt_speed_deg_s": 30.0}
PLANNER_PARAM_DEFAULTS = {"mu_min": 0.0, "mu_max": 0.2, "phi_resolution_deg": 0.05,
                          "search_time_budget_s": 60.0, "fall_time_s": 0.0, "min_phi_margin_deg": 0.0,
                          "pivot_tie_deg": 0.0}


def planner_params(config_dir: Path | None = None) -> dict[str, float]:
    """The planner's parameters (DEVICE_PARAM_DEFAULTS and PLANNER_PARAM_DEFAULTS keys) as
    config/device.yaml and config/planner.yaml give them, defaults where missing."""
    d = Path(config_dir) if config_dir is not None else find_config_dir()
    device: dict[str, Any] = {}
    planner: dict[str, Any] = {}
    if d is not None and (d / "device.yaml").is_file():
        device = read_params(d / "device.yaml", "palm_planner")
    if d is not None and (d / "planner.yaml").is_file():
        planner = read_params(d / "planner.yaml", "palm_planner")
    start = device.get("start_pose", {})
    if not isinstance(start, dict):
        raise PalmInputError("device.yaml: start_pose must be a mapping with phi_deg and beta_deg")
    device = {**device, **{f"start_pose.{k}": v for k, v in start.items()}}
    values = {k: _number(device, k, v, "device.yaml") for k, v in DEVICE_PARAM_DEFAULTS.items()}
    values.update({k: _number(planner, k, v, "planner.yaml") for k, v in PLANNER_PARAM_DEFAULTS.items()})
    return values


def settings_from_params(values: dict[str, Any], source: str = "parameter") -> PlannerSettings:
    """Settings (radians) from parameter values named as in planner_params (degrees), checked."""
    def get(key: str) -> float:
        if key not in values:
            raise PalmInputError(f"{source}: {key} is missing")
        return _number(values, key, 0.0, source)

    limits = DeviceLimits(
        phi_min=math.radians(get("phi_min_deg")),
        phi_max=math.radians(get("phi_max_deg")),
        palm_length=get("palm_length"),
        start=(math.radians(get("start_pose.phi_deg")), math.radians(get("start_pose.beta_deg"))))
    friction = FrictionRange(mu_min=get("mu_min"), mu_max=get("mu_max"))
    resolution = math.radians(get("phi_resolution_deg"))
    if not resolution > 0:
        raise PalmInputError(f"{source}: phi_resolution_deg must be positive")
    budget = get("search_time_budget_s")
    if not budget > 0:
        raise PalmInputError(f"{source}: search_time_budget_s must be positive")
    # a part that loses its state during a tilt lands within fall_time_s, while the palms turn
    # on at up to the tilt speed limit (the simulator's falls: docs/agreement.md)
    fall_time = get("fall_time_s")
    if not fall_time >= 0:
        raise PalmInputError(f"{source}: fall_time_s must be zero or positive, got {fall_time:g}")
    tilt_speed = get("tilt_speed_deg_s")
    if not tilt_speed > 0:
        raise PalmInputError(f"{source}: tilt_speed_deg_s must be positive, got {tilt_speed:g} "
                             "(device.yaml's tilt speed limit: with fall_time_s it gives the fall lag)")
    min_margin = get("min_phi_margin_deg")
    if not min_margin >= 0:
        raise PalmInputError(f"{source}: min_phi_margin_deg must be zero or positive, got {min_margin:g}")
    tie = get("pivot_tie_deg")
    if not 0 <= tie < 90:
        raise PalmInputError(f"{source}: pivot_tie_deg must be at least 0 and below 90, got {tie:g}")
    return PlannerSettings(limits, friction, resolution, budget, math.radians(fall_time * tilt_speed),
                           math.radians(min_margin), math.radians(tie))


def load_planner_settings(config_dir: Path | None = None, mu_min: float | None = None,
                          mu_max: float | None = None) -> PlannerSettings:
    """Settings from config/device.yaml and config/planner.yaml (defaults where missing);
    explicit friction values override the file."""
    values = planner_params(config_dir)
    if mu_min is not None:
        values["mu_min"] = mu_min
    if mu_max is not None:
        values["mu_max"] = mu_max
    return settings_from_params(values, "planner.yaml")
