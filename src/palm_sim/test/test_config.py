import pytest

from palm_planner.errors import PalmInputError
from palm_sim.config import DeviceParams, SimParams, load_params


def test_defaults_without_files(tmp_path):
    device, sim = load_params(tmp_path)
    assert device == DeviceParams() and sim == SimParams()
    assert sim.time_step_s <= 1 / 500


def test_flat_device_file(tmp_path):
    (tmp_path / "device.yaml").write_text(
        "palm_length: 0.25\nstart_pose: {phi_deg: 80.0, beta_deg: -5.0}\nhinge_speed_deg_s: 12\n"
        "settle_dwell_s: 0.5\n")
    device, _ = load_params(tmp_path)
    assert (device.palm_length, device.start_phi_deg, device.start_beta_deg) == (0.25, 80.0, -5.0)
    assert device.hinge_speed_deg_s == 12.0


def test_the_repository_config_files_load():
    device, sim = load_params()          # found upward from the working directory or this file
    assert device.palm_length > 0 and sim.time_step_s <= 1 / 500


def test_ros_parameter_files(tmp_path):
    (tmp_path / "device.yaml").write_text(
        "/**:\n  ros__parameters:\n    palm_length: 0.25\n    tilt_speed_deg_s: 20\n"
        "palm_driver:\n  ros__parameters:\n    hinge_speed_deg_s: 12.5\n    command_rate_hz: 50\n")
    (tmp_path / "sim.yaml").write_text(
        "palm_sim:\n  ros__parameters:\n    time_step_s: 0.001\n    iterations: 30\n"
        "    linear_damping_per_s: 3\n    time_scale: 1.0\n    mu: 0.1\n")
    device, sim = load_params(tmp_path)
    assert (device.palm_length, device.tilt_speed_deg_s, device.hinge_speed_deg_s) == (0.25, 20.0, 12.5)
    assert (sim.time_step_s, sim.iterations, sim.linear_damping_per_s) == (0.001, 30, 3.0)


@pytest.mark.parametrize("text", [
    "palm_sim:\n  ros__parameters:\n    time_step_s: fast\n",
    "palm_sim:\n  ros__parameters:\n    time_step_s: 0.01\n",
    "palm_sim:\n  ros__parameters:\n    iterations: 2.5\n",
    "palm_sim: [1, 2\n",
])
def test_bad_values_are_input_errors(tmp_path, text):
    (tmp_path / "sim.yaml").write_text(text)
    with pytest.raises(PalmInputError):
        load_params(tmp_path)
