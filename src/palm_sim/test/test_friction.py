"""The engine reproduces Coulomb friction (mechanics-facts, fact 7)."""
import math

import numpy as np
import pytest

from palm_planner.friction import push_tips
from palm_planner.geometry import make_part
from palm_planner.mechanics import LEFT, ConeMechanics
from palm_sim.config import DeviceParams
from palm_sim.executor import execute
from palm_sim.placement import place
from palm_sim.world import PalmWorld

SLOW = DeviceParams(tilt_speed_deg_s=2.0)


def _slip_on_incline(mu: float, elevation: float) -> float:
    """Metres the block slides along the left palm when it is raised slowly from horizontal to
    `elevation` and held there for 1 s; the block sits far from the hinge, alone on its palm."""
    block = make_part([[0, 0], [40, 0], [40, 20], [0, 20]], units="mm")
    w = PalmWorld(block, mu, SLOW)
    place(w, 0, "left", 120, 30, gap=0.12)
    assert w.settle()

    def along() -> float:
        return float(np.dot(w.com_world(), w.palm_frame("left")[0]))

    start = along()
    assert w.move_to(120, 30 - elevation)
    w.step(round(1.0 / w.dt))
    return start - along()


@pytest.mark.parametrize("mu,holds,slides", [(0.2, 10.0, 12.0), (0.5, 25.0, 28.0)])
def test_block_holds_below_atan_mu_and_slides_above(mu, holds, slides):
    assert holds < math.degrees(math.atan(mu)) < slides
    assert abs(_slip_on_incline(mu, holds)) < 1e-4
    assert _slip_on_incline(mu, slides) > 3e-3


def test_tall_block_tips_at_atan_of_its_aspect():
    """w/h = 1/3 with mu = 0.6 > 1/3: it tips over its downhill corner, without sliding, when
    the palm passes atan(1/3) = 18.4 degrees."""
    tall = make_part([[0, 0], [20, 0], [20, 60], [0, 60]], units="mm")
    w = PalmWorld(tall, 0.6, SLOW)
    place(w, 0, "left", 160, 10, gap=0.12)
    assert w.settle()
    theta0 = w.part_pose[2]
    w.set_joint_rates(0.0, -SLOW.tilt_speed_deg_s)
    tipped_at = None
    while w.pose[1] > -10.0 and tipped_at is None:
        w.step(6)
        elevation = w.elevations[0]
        if abs(math.degrees(w.part_pose[2] - theta0) + elevation) > 0.5:   # turning relative to the palm
            tipped_at = elevation
    assert tipped_at is not None
    assert 17.5 < tipped_at < 19.5


def _closing_ends_in(part, mu: float, speed_deg_s: float) -> tuple[int, str] | str:
    """Where a part standing on edge 1 on the right palm (horizontal) ends when the cone closes
    from 90 to 80 deg with that palm kept horizontal, the joints at `speed_deg_s`."""
    w = PalmWorld(part, mu, DeviceParams(hinge_speed_deg_s=speed_deg_s, tilt_speed_deg_s=speed_deg_s))
    place(w, 1, "right", 90.0, -45.0)
    assert w.settle()
    run = execute(w, [[(90.0, -45.0), (80.0, -50.0)]])
    return run.final.key if run.final.kind == "state" else run.final.kind


def test_a_slowly_closing_palm_tips_a_standing_part_at_the_planners_friction():
    """The closing palm pushes a block 30 mm wide and 80 mm tall along the horizontal palm;
    the planner's quasi-static push rule (friction.push_tips) tips it from mu 0.195 on this
    closing (sampled as the tracker samples it). At 1 deg/s the engine keeps it standing just
    below that friction and tips it just above; at the device's 30 deg/s it tips it sooner
    (docs/benchmarks.md: 0.172), so the rule holds in the slow limit only."""
    block = make_part([[0, 0], [80, 0], [80, 30], [0, 30]], units="mm")
    mech = ConeMechanics(block, 0.3)
    cfg = mech.configure_many(np.radians(np.arange(90.0, 79.9, -0.25)))
    mus = np.arange(1, 121) * 0.0025
    tips = push_tips(cfg.contacts, cfg.contact_normals, cfg.phi, mech.palms == LEFT, mus)[:, :, 1 + mech.m].any(axis=1)
    model = float(mus[np.argmax(tips)])
    assert 0.19 < model < 0.2
    assert _closing_ends_in(block, model - 0.01, 1.0) == (1, "right")
    assert _closing_ends_in(block, model + 0.005, 1.0) != (1, "right")
    assert _closing_ends_in(block, model - 0.01, 30.0) != (1, "right")
