import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from palm_planner.config import load_planner_settings
from palm_planner.friction import FrictionRange
from palm_planner.mechanics import PALM_NAMES, ConeMechanics
from palm_planner.motions import CCW, CW, MotionLibrary, tilt_start
from palm_planner.part_io import load_part
from palm_planner.tracking import Tracker
from palm_sim.config import DeviceParams, load_params
from palm_sim.executor import execute, run_trial
from palm_sim.observer import observe
from palm_sim.placement import drop, place
from palm_sim.world import PalmWorld


def _tilt(phi: float, direction: str) -> list[list[float]]:
    h = (180.0 - phi) / 2
    return [[phi, h], [phi, -h]] if direction == "cw" else [[phi, -h], [phi, h]]


@pytest.mark.parametrize("phi,start,end", [(100, 0, 1), (100, 1, 2), (130, 0, 0), (70, 2, 3)])
def test_frictionless_rectangle_tilt_ends_stable_on_the_right_palm(rectangle, phi, start, end):
    """Left palm horizontal to right palm horizontal. The expected edges are where the
    centre of mass height U(theta) has its local minimum followed from the start state
    (the rectangle rolls over its corner on the hinge side, or stays on its face)."""
    w = PalmWorld(rectangle, 0.0)
    place(w, start, "left", phi, (180 - phi) / 2)
    assert w.settle()
    run = execute(w, [_tilt(phi, "cw")])
    assert run.final.key == (end, "right")
    assert rectangle.is_statically_stable(end)
    assert run.steps[0].settled
    assert w.pose == pytest.approx((phi, -(180 - phi) / 2))


def test_frictionless_pentagon_plan_follows_the_quasi_static_model(pentagon):
    """Four tilts at different openings, each step starting where the last ended (the opening
    changes with the horizontal palm kept horizontal). Expected: the local minimum of the centre
    of mass height followed through every step (computed on a 0.05-degree pose grid)."""
    w = PalmWorld(pentagon, 0.0)
    place(w, 0, "left", 90, 45)
    assert w.settle()
    plan, pose = [], [90.0, 45.0]
    for phi, direction in ((100, "cw"), (40, "ccw"), (130, "cw"), (70, "ccw")):
        plan.append([pose] + _tilt(phi, direction))
        pose = plan[-1][-1]
    t0 = w.time
    run = execute(w, plan)
    assert run.sim_time_s == pytest.approx(w.time - t0)
    assert [s.observed.key for s in run.steps] == [(1, "right"), (4, "left"), (0, "right"), (3, "left")]
    assert all(s.settled for s in run.steps)
    assert [s.time_s for s in run.steps] == sorted(s.time_s for s in run.steps)


def test_steps_with_several_waypoints(pentagon):
    w = PalmWorld(pentagon, 0.0)
    place(w, 0, "left", 90, 45)
    assert w.settle()
    run = execute(w, [[[90, 45], [100, 40], [100, -40]]])
    assert run.final.key == (1, "right")


def test_seeded_drops_are_reproducible(pentagon):
    steps = [_tilt(100, "ccw")]
    runs = [run_trial(pentagon, 0.1, steps, (100, -40), None, seed) for seed in (7, 7, 8)]
    assert runs[0] == runs[1]
    a, b = PalmWorld(pentagon, 0.0), PalmWorld(pentagon, 0.0)
    drop(a, np.random.default_rng(3), 90, 0)
    drop(b, np.random.default_rng(3), 90, 0)
    assert a.part_pose == b.part_pose and observe(a) == observe(b)
    assert observe(a).kind == "state"


def test_trial_results_are_plain_and_picklable(pentagon):
    run = run_trial(pentagon, 0.0, [_tilt(100, "cw")], (100, 40), (0, "left"))
    assert run.initial.key == (0, "left")
    assert pickle.loads(pickle.dumps(run)) == run
    assert run.final.as_state() == {"edge": 1, "palm": "right", "normal_deg": float(pentagon.normal_deg[1])}


def test_a_run_stops_at_a_fall(rectangle):
    w = PalmWorld(rectangle, 0.5)
    place(w, 0, "left", 90, 45, gap=0.3)
    run = execute(w, [_tilt(90, "cw"), _tilt(90, "ccw")])
    assert run.final.kind == "fell"
    assert len(run.steps) == 1


def test_a_part_pushed_off_the_end_of_its_palm_fell(rectangle):
    """Closing the V from 90 to 20 degrees with the left palm horizontal, the right palm pushes
    the rectangle out along the left palm until its top corner fits under it, 30 / tan 20 = 82 mm
    out: the centre of mass goes about 112 mm from the hinge, past the end of a 100 mm palm.
    The run stops there. On a 150 mm palm the same push leaves the part resting."""
    for length, kinds in ((0.10, ["fell"]), (0.15, ["state", "state"])):
        w = PalmWorld(rectangle, 0.0, DeviceParams(palm_length=length))
        place(w, 0, "left", 90, 45)
        assert w.settle()
        run = execute(w, [[[90, 45], [20, 80]], _tilt(20, "cw")])
        assert [s.observed.kind for s in run.steps] == kinds
    assert observe(w).key == (2, "right")


EXAMPLE_PARTS = sorted((Path(__file__).resolve().parents[3] / "config" / "parts").glob("*.yaml"))


@pytest.mark.parametrize("path", EXAMPLE_PARTS, ids=lambda p: p.stem)
def test_frictionless_tilts_reproduce_the_planners_transitions(path):
    """Per example part, the half tilts and, per direction, the full tilt of the planner's
    frictionless library with the widest interval of openings, from every state the model lets
    rest at its start: the simulated part (mu 0, joints at their speed limits, then settled)
    ends where the planner's transition says (a rest flush on two palms under either label).
    bench/agreement.py runs every motion of every library."""
    part = load_part(path)
    settings = load_planner_settings(path.parents[2] / "config", mu_min=0.0, mu_max=0.0)
    mech = ConeMechanics(part, settings.limits.palm_length)
    lib = MotionLibrary(Tracker(mech, FrictionRange()), settings.limits, settings.resolution)
    device, sim = load_params(path.parents[2] / "config")
    m = part.edge_count
    checked = 0
    for motion in lib.half + [max(lib.full[d], key=lambda mo: mo.margin) for d in (CW, CCW)]:
        start = settings.limits.start if motion.kind == "half" else tilt_start(motion.direction, motion.phi)
        waypoints = [[math.degrees(p), math.degrees(b)] for p, b in motion.path_from(start)]

        def labels(states, phi: float) -> set[str]:
            twins = mech.twins(phi)
            return {f"{s % m}:{PALM_NAMES[s // m]}" for t in states for s in (t, *twins[t])}

        for q, out in motion.transitions.items():
            assert out.failure is None
            run = run_trial(part, 0.0, [waypoints], tuple(waypoints[0]), (q % m, PALM_NAMES[q // m]),
                            device=device, sim=sim)
            assert str(run.initial) in labels([q], start[0])
            assert str(run.final) in labels(out.states, motion.phi), (motion.direction, math.degrees(motion.phi), q)
            checked += 1
    assert checked >= 2 * len(part.stable_edges)
