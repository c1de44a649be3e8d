"""The driver's settings refuse values it cannot run with, as one PalmInputError line (the node
then exits 2 before serving). A NaN settle dwell would end no step and time none out
(`now - arrived >= nan` and `now - end > timeout + nan` are both false): the goal would hang at
the first step's end pose."""
import math

import pytest

from palm_driver.limits import DriverSettings, device_values, settings_from_values
from palm_planner.errors import PalmInputError


@pytest.mark.parametrize("dwell", [-0.1, math.nan, math.inf, -math.inf])
def test_a_settle_dwell_that_is_not_a_finite_non_negative_time_is_refused(dwell):
    with pytest.raises(PalmInputError, match="settle_dwell_s must be >= 0"):
        DriverSettings(settle_dwell_s=dwell)
    with pytest.raises(PalmInputError, match="settle_dwell_s must be >= 0"):
        settings_from_values({"settle_dwell_s": dwell})


def test_no_dwell_is_allowed():
    assert settings_from_values({"settle_dwell_s": 0.0}).settle_dwell_s == 0.0


def test_a_bad_dwell_in_device_yaml_is_refused(tmp_path):
    (tmp_path / "device.yaml").write_text("settle_dwell_s: .nan\n")
    values = device_values(tmp_path)
    assert math.isnan(values["settle_dwell_s"])
    with pytest.raises(PalmInputError, match="settle_dwell_s must be >= 0, got nan"):
        settings_from_values(values)


@pytest.mark.parametrize("key, value, words", [
    ("rate_hz", 0.0, "rate_hz must be a positive number"),
    ("joint_state_timeout_s", math.nan, "joint_state_timeout_s must be a positive number"),
    ("speed_scale", 1.5, "speed_scale must be in (0, 1]"),
])
def test_other_bad_settings_are_refused(key, value, words):
    with pytest.raises(PalmInputError, match=words.replace("(", r"\(").replace(")", r"\)").replace("]", r"\]")):
        settings_from_values({key: value})
