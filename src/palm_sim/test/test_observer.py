from pathlib import Path

import numpy as np
import pytest

from palm_planner.geometry import make_part
from palm_planner.part_io import load_part
from palm_sim.observer import Observation, flush_edges, observe
from palm_sim.placement import place
from palm_sim.world import PalmWorld


@pytest.mark.parametrize("beta,palm", [(45, "left"), (-45, "right")])
def test_placed_stable_states_are_named(rectangle, pentagon, right_triangle, trapezoid, l_bracket, beta, palm):
    for part in (rectangle, pentagon, right_triangle, trapezoid, l_bracket):
        for edge in part.stable_edges:
            w = PalmWorld(part, 0.0)
            place(w, edge, palm, 90, beta)
            assert w.settle()
            obs = observe(w)
            assert obs == Observation("state", edge, palm, float(part.normal_deg[edge])), part.name
            assert obs.as_state() == {"edge": edge, "palm": palm, "normal_deg": float(part.normal_deg[edge])}


def test_states_on_tilted_palms_held_by_friction(pentagon):
    for edge in range(pentagon.edge_count):
        for palm, beta in (("left", 20), ("right", -20)):
            w = PalmWorld(pentagon, 1.0)
            place(w, edge, palm, 100, beta)
            assert w.settle()
            assert observe(w).key == (edge, palm)


def test_leaning_state_is_the_flush_edge_on_the_steep_palm(rectangle):
    # right palm horizontal, left at 60 degrees: the rectangle leans on the left palm on its
    # long edge, standing on a corner on the right palm; friction holds it there
    w = PalmWorld(rectangle, 0.6)
    place(w, 0, "left", 120, -30)
    assert w.settle()
    assert observe(w).key == (0, "left")
    w = PalmWorld(rectangle, 0.0)     # frictionless it falls flat onto the horizontal palm
    place(w, 0, "left", 120, -30)
    assert w.settle()
    assert observe(w).key == (0, "right")


def test_flush_on_both_palms_reports_the_palm_nearer_horizontal(rectangle):
    w = PalmWorld(rectangle, 0.0)
    place(w, 0, "left", 90, 30)       # nested in the right-angled V: edge 0 on left, 1 on right
    assert w.settle()
    assert sorted(flush_edges(w)) == [(0, "left"), (1, "right")]
    assert observe(w).key == (0, "left")          # left at 15 deg, right at 75 deg
    w = PalmWorld(rectangle, 0.0)
    place(w, 1, "right", 90, -30)
    assert w.settle()
    assert observe(w).key == (1, "right")
    w = PalmWorld(rectangle, 0.0)
    place(w, 1, "right", 90, 0)       # both at 45 deg: the tie goes to the left palm
    assert w.settle()
    assert observe(w).key == (0, "left")


def test_resting_on_one_palm_short_of_the_other(pentagon):
    w = PalmWorld(pentagon, 0.0)
    place(w, 1, "left", 90, 45, gap=0.05)
    assert w.settle()
    assert observe(w).key == (1, "left")
    assert flush_edges(w) == [(1, "left")]
    assert float(np.min(w.hull_world() @ w.palm_frame("right")[1])) > 0.04


def test_part_beyond_the_palm_end_fell(rectangle):
    w = PalmWorld(rectangle, 0.5)
    place(w, 0, "left", 90, 45, gap=0.30)         # palm is 0.3 m long: centre of mass past its end
    w.settle()
    assert observe(w).kind == "fell"
    assert observe(w).as_state() is None


@pytest.mark.parametrize("overhang,kind", [(-0.005, "state"), (0.005, "fell")])
def test_the_palm_ends_where_it_should(rectangle, overhang, kind):
    """Centre of mass 5 mm inside the free end: it rests; 5 mm past it: it falls."""
    w = PalmWorld(rectangle, 0.5)
    place(w, 0, "left", 90, 45)
    d = w.palm_frame("left")[0]
    reach = float(np.dot(w.com_world(), d))
    place(w, 0, "left", 90, 45, gap=w.device.palm_length - reach + overhang)
    w.settle()
    assert observe(w).kind == kind


def test_moving_and_wedged():
    bar = make_part([[0, 0], [100, 0], [100, 10], [0, 10]], units="mm")
    w = PalmWorld(bar, 1.0)
    w.reset(90, 0, (-0.05, 0.05), 0.0)            # spanning the V on its two bottom corners
    assert w.settle()
    assert observe(w).kind == "wedged"
    w = PalmWorld(bar, 0.0)
    place(w, 0, "left", 90, 20, gap=0.05)         # frictionless, alone on a 25-degree palm: slides
    w.step(30)
    assert observe(w).kind == "moving"
    assert str(observe(w)) == "moving"


def test_example_part_files():
    """Every stable state of every part in config/parts is placed and named, on both palms."""
    files = sorted((Path(__file__).resolve().parents[3] / "config" / "parts").glob("*.yaml"))
    if not files:
        pytest.skip("no example parts in config/parts")
    for path in files:
        part = load_part(path)
        for palm, beta in (("left", 45), ("right", -45)):
            for edge in part.stable_edges:
                w = PalmWorld(part, 0.1)
                place(w, edge, palm, 90, beta)
                assert w.settle()
                assert observe(w).key == (edge, palm), (part.name, edge, palm)
