"""Parts shared by the simulator tests, made directly with make_part (sizes like the example parts)."""
import pytest

from palm_planner.geometry import make_part


@pytest.fixture
def rectangle():
    return make_part([[0, 0], [60, 0], [60, 30], [0, 30]], units="mm", name="rectangle")


@pytest.fixture
def pentagon():
    return make_part([[0, 0], [40, 0], [52, 30], [20, 50], [-10, 28]], units="mm", name="pentagon")


@pytest.fixture
def l_bracket():
    return make_part([[0, 0], [60, 0], [60, 12], [12, 12], [12, 40], [0, 40]], units="mm", name="l_bracket")


@pytest.fixture
def right_triangle():
    return make_part([[0, 0], [50, 0], [0, 30]], units="mm", name="right_triangle")


@pytest.fixture
def trapezoid():
    return make_part([[0, 0], [60, 0], [45, 25], [15, 25]], units="mm", name="trapezoid")
