"""Pictures (layout.py, drawing.py, palm-plan --draw*): the geometry laid out is the
mechanics' in the contract's world frame, each picture is written with its panels and its
size, labels do not overlap, and bad picture flags are one-line usage errors."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from palm_planner import drawing, layout
from palm_planner.cli import main
from palm_planner.config import load_planner_settings
from palm_planner.geometry import make_part
from palm_planner.mechanics import LEFT, RIGHT, ConeMechanics, half_span, palm_elevations
from palm_planner.part_io import load_part
from palm_planner.plan_io import Plan, PlanStep
from palm_planner.planning import Planner
from palm_planner.search import transition_graph
from part_strategies import convex_parts, star_parts

ROOT = Path(__file__).resolve().parents[3]
PARTS = ROOT / "config" / "parts"
PENTAGON = PARTS / "pentagon.yaml"
FAST = ["--mu-max", "0"]
TOL = 1e-9            # metres


@pytest.fixture(scope="module")
def frictionless():
    return Planner(load_part(PENTAGON), load_planner_settings(ROOT / "config", 0.0, 0.0))


def _valid_poses():
    return st.floats(5.0, 175.0).flatmap(
        lambda phi: st.tuples(st.just(math.radians(phi)),
                              st.floats(-1.0, 1.0).map(lambda f: f * half_span(math.radians(phi)))))


def assert_in_place(s: layout.StateLayout, phi: float, beta: float, length: float) -> None:
    """The state as the contract defines it: its edge flush on its palm, within the palm,
    a vertex on the other palm, nothing through either palm."""
    d = layout.palm_directions(phi, beta)
    n = layout.palm_inward_normals(phi, beta)
    scale = float(np.max(np.ptp(s.hull, axis=0)))
    tol = 1e-9 * max(scale, length)
    dist = s.hull @ n.T                                  # (m, 2) signed distance into the V
    assert np.all(dist >= -tol), "a vertex is through a palm"
    assert np.allclose(s.resting_edge @ n[s.palm], 0.0, atol=tol), "resting edge not on its palm"
    along = s.resting_edge @ d[s.palm]
    assert np.all(along >= -tol), "resting edge behind the hinge"
    assert dist[s.support, 1 - s.palm] == pytest.approx(0.0, abs=tol), "not touching the other palm"
    assert np.isclose(np.min(dist[:, 1 - s.palm]), 0.0, atol=tol)
    edge_dir = s.resting_edge[1] - s.resting_edge[0]
    outward = np.array([edge_dir[1], -edge_dir[0]]) / np.linalg.norm(edge_dir)
    assert outward @ n[s.palm] == pytest.approx(-1.0, abs=1e-9), "edge not flush (or facing away)"


# --- layout: the contract's frames ------------------------------------------------------

def test_palms_follow_the_contract():
    phi = math.radians(70.0)
    h = half_span(phi)
    left, right = layout.palm_segments(phi, h, 1.0)        # beta = +(180 - phi)/2: left palm horizontal
    assert np.allclose(left, [[0, 0], [-1, 0]], atol=1e-12)
    assert math.degrees(math.atan2(right[1, 1], right[1, 0])) == pytest.approx(110.0)   # phi from the left palm
    left, right = layout.palm_segments(phi, -h, 1.0)       # beta = -(180 - phi)/2: right palm horizontal
    assert np.allclose(right, [[0, 0], [1, 0]], atol=1e-12)
    for beta in (-0.3, 0.0, 0.4):
        d = layout.palm_directions(phi, beta)
        elev = palm_elevations(phi, beta)
        assert math.atan2(d[0, 1], -d[0, 0]) == pytest.approx(elev[0])   # left palm rises to the left
        assert math.atan2(d[1, 1], d[1, 0]) == pytest.approx(elev[1])
        assert math.acos(float(d[0] @ d[1])) == pytest.approx(phi)
    assert np.allclose(layout.palm_inward_normals(math.pi / 2, 0.0),
                       [[math.sqrt(0.5), math.sqrt(0.5)], [-math.sqrt(0.5), math.sqrt(0.5)]])


@settings(max_examples=40, deadline=None)
@given(part=st.one_of(convex_parts(), star_parts()), pose=_valid_poses())
def test_every_state_is_drawn_on_its_palm_touching_the_other(part, pose):
    phi, beta = pose
    mech = ConeMechanics(part, 0.3)
    for q in range(mech.n_states):
        s = layout.state_layout(mech, q, phi, beta)
        assert (s.edge, s.palm) == (q % mech.m, q // mech.m)
        assert_in_place(s, phi, beta, 0.3)
        assert s.orientation == pytest.approx(mech.orientation(q, phi, beta))
        # one rigid motion takes the part frame to the drawing: hull, outline and com agree
        turn = layout.rotation(s.orientation)
        origin = s.com - turn @ part.com_m
        assert np.allclose(part.hull_m @ turn.T + origin, s.hull, atol=TOL)
        assert np.allclose(part.vertices * part.metres_per_unit @ turn.T + origin, s.outline, atol=TOL)
        # the com as the mechanics puts it: its height is U at this orientation
        assert s.com[1] == pytest.approx(mech.com_height(s.orientation, phi, beta), abs=TOL)


def test_a_state_is_leaning_when_the_other_palm_is_horizontal():
    mech = ConeMechanics(make_part([[0, 0], [60, 0], [60, 20], [0, 20]], units="mm"), 0.3)
    phi = math.radians(80.0)
    h = half_span(phi)
    on_left, on_right = 0, mech.m            # edge 0 on the left palm, on the right palm
    assert not layout.state_layout(mech, on_left, phi, h).leaning       # resting on the horizontal palm
    assert layout.state_layout(mech, on_right, phi, h).leaning          # against the steep one
    assert layout.state_layout(mech, on_left, phi, -h).leaning
    assert not layout.state_layout(mech, on_left, phi, 0.0).leaning


# --- storyboard --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pentagon_plan(frictionless):
    return frictionless.plan(4 + 5)          # 4:right


def test_plan_panels_show_every_belief_at_the_end_of_its_step(frictionless, pentagon_plan):
    plan = pentagon_plan
    panels = layout.plan_panels(plan, frictionless.mechanics)
    assert len(panels) == len(plan.steps) + 1
    assert [s.state for s in panels[0].states] == sorted(plan.initial)
    assert panels[0].pose == pytest.approx(tuple(math.radians(v) for v in plan.start_pose))
    for p, st_ in zip(panels[1:], plan.steps):
        assert p.pose == pytest.approx(tuple(math.radians(v) for v in st_.waypoints[-1]))
        assert [s.state for s in p.states] == sorted(st_.belief)
        assert (p.direction, math.degrees(p.phi)) == (st_.direction, pytest.approx(st_.phi_deg))
    assert [p.goal for p in panels] == [False] * len(plan.steps) + [True]
    length = frictionless.mechanics.palm_length
    for p in panels:
        for s in p.states:
            assert_in_place(s, *p.pose, length)
        left, right = p.palms
        assert np.linalg.norm(left[1]) == pytest.approx(length)
        assert np.allclose(p.palms, layout.palm_segments(*p.pose, length))


def test_leaning_states_are_drawn_against_the_steep_palm(frictionless):
    """A belief with states on both palms after a tilt (friction plans hold such leaning
    states): those on the steep palm lean on it, each where the mechanics puts it."""
    part = frictionless.part
    step = PlanStep("ccw", 90.0, [(90.0, 0.0), (90.0, 45.0)], [1, 3, 5 + 2, 5 + 4], 0.1)
    plan = Plan(part, {}, (90.0, 0.0), [1, 5 + 2], 5 + 4, [step])
    panel = layout.plan_panels(plan, frictionless.mechanics)[1]
    assert [(s.name, s.leaning) for s in panel.states] == [("1:left", False), ("3:left", False),
                                                           ("2:right", True), ("4:right", True)]
    elev = palm_elevations(*panel.pose)
    assert elev[LEFT] == pytest.approx(0.0, abs=1e-12) and elev[RIGHT] == pytest.approx(math.pi / 2)
    for s in panel.states:
        assert_in_place(s, *panel.pose, frictionless.mechanics.palm_length)
    assert not panel.goal


def test_panel_views_have_one_size_and_hold_hinge_and_parts(frictionless, pentagon_plan):
    panels = layout.plan_panels(pentagon_plan, frictionless.mechanics)
    views = layout.panel_views(panels, 0.05)
    sizes = {(round(x1 - x0, 12), round(y1 - y0, 12)) for x0, x1, y0, y1 in views}
    assert len(sizes) == 1
    for (x0, x1, y0, y1), p in zip(views, panels):
        pts = np.vstack([np.zeros((1, 2))] + [s.outline for s in p.states])
        assert np.all((pts[:, 0] > x0) & (pts[:, 0] < x1) & (pts[:, 1] > y0) & (pts[:, 1] < y1))


# --- regions and the graph ----------------------------------------------------------------

def test_regions_come_from_the_mechanics(frictionless):
    mech = frictionless.mechanics
    phis = np.radians([25.0, 60.0, 90.0, 150.0])
    bands = layout.region_bands(mech, phis, 0.0)
    held = layout.region_bands(mech, phis, 0.2)
    for k, phi in enumerate(phis):
        h = half_span(phi)
        for b, bh in zip(bands, held):
            # the pentagon's edges are all statically stable: each rests on its palm when that palm is horizontal
            assert (b.hi[k] if b.state // mech.m == LEFT else -b.lo[k]) == pytest.approx(h)
            for beta in np.linspace(-h, h, 41):
                inside = b.lo[k] <= beta <= b.hi[k]
                assert inside == mech.is_stable(b.state, float(phi), float(beta)) or \
                    min(abs(beta - b.lo[k]), abs(beta - b.hi[k])) < 1e-9
            assert bh.held_lo[k] <= b.lo[k] + 1e-12 and b.hi[k] <= bh.held_hi[k] + 1e-12   # friction holds more


def test_tilt_segments_sweep_the_valid_range(frictionless):
    lib = frictionless.library
    segs = layout.tilt_segments(lib)
    assert len(segs) == 2 + len(lib.full["cw"]) + len(lib.full["ccw"])
    for direction, phi, b0, b1 in segs[2:]:
        h = half_span(phi)
        assert (b0, b1) == ((h, -h) if direction == "cw" else (-h, h))
    assert [s[2] for s in segs[:2]] == [lib.limits.start[1]] * 2


def test_graph_layout_has_every_state_and_arc_in_place(frictionless):
    g = transition_graph(frictionless.library)
    mech = frictionless.mechanics
    nodes, arcs = layout.graph_layout(g, mech, frictionless.settings.limits, {9: 6})
    assert sorted(n.state for n in nodes) == list(range(mech.n_states))
    expected = {(q, r, d) for q, r, data in g.edges(data=True) for d in ("cw", "ccw") if data[d]}
    assert {(a.source, a.target, a.direction) for a in arcs} == expected
    centres = {n.state: n.centre for n in nodes}
    gaps = [np.linalg.norm(a.centre - b.centre) for a in nodes for b in nodes if a.state < b.state]
    assert min(gaps) > 2 * layout.NODE_RADIUS, "nodes overlap"
    for a in arcs:
        # from the edge of the source (its disc or its name under it) to the edge of the target,
        # over no other node
        for end, q in ((a.path[:1], a.source), (a.path[-1:], a.target)):
            assert layout.in_footprint(end, centres[q], 0.05)[0] and not layout.in_footprint(end, centres[q])[0]
        for q, c in centres.items():
            if q not in (a.source, a.target):
                assert not layout.in_footprint(a.path, c).any(), (a.source, a.target, q)
        assert tuple(map(tuple, g.edges[a.source, a.target][a.direction])) == a.intervals
    for n in nodes:
        assert n.plan_steps == (6 if n.state == 9 else None)
        pts = np.vstack([n.drawing.outline, n.palms.reshape(-1, 2)])
        assert np.all(np.linalg.norm(pts - n.centre, axis=1) <= layout.NODE_RADIUS + 1e-9)
        # drawn at rest with its palm horizontal, the edge on that palm
        palm = n.palms[n.state // mech.m]
        assert not n.drawing.leaning
        assert palm[0, 1] == pytest.approx(palm[1, 1])
        assert np.allclose(n.drawing.resting_edge[:, 1], palm[0, 1])


def test_graph_nodes_show_each_state_at_rest():
    """The L bracket's edges 1 and 3 cannot rest on a horizontal palm at 90 degrees, nor lean
    on a palm with the other one horizontal: they are drawn inside their regions instead."""
    planner = Planner(load_part(PARTS / "l_bracket.yaml"), load_planner_settings(ROOT / "config", 0.0, 0.0))
    mech, limits = planner.mechanics, planner.settings.limits
    phi = limits.start[0]
    for q in range(mech.n_states):
        pose = layout.rest_pose(mech, q, phi, (limits.phi_min, limits.phi_max))
        assert mech.is_stable(q, *pose)
        assert limits.phi_min <= pose[0] <= limits.phi_max
        if planner.part.is_statically_stable(q % mech.m):
            assert pose == (phi, half_span(phi) if q < mech.m else -half_span(phi))
    nodes, _ = layout.graph_layout(transition_graph(planner.library), mech, limits, {})
    for n in nodes:
        own = n.palms[n.state // mech.m]
        d = (own[1] - own[0]) / np.linalg.norm(own[1] - own[0])
        for p in n.drawing.resting_edge:                               # the edge on its own palm
            rel = p - own[0]
            assert abs(d[0] * rel[1] - d[1] * rel[0]) < 1e-9


def test_ring_order_puts_tilt_neighbours_side_by_side(frictionless):
    g = transition_graph(frictionless.library)
    order = layout.ring_order(g, 5)
    pos = {q: i for i, q in enumerate(order)}
    assert sorted(order) == list(range(10))
    far = [min((pos[q] - pos[r]) % 10, (pos[r] - pos[q]) % 10) for q, r in g.edges()]
    assert max(far) <= 3 < 5


def test_interval_text():
    assert layout.interval_text([(20.0, 72.546875)]) == ["20\u201372.5"]
    assert layout.interval_text([(1, 2), (3, 4), (5, 6)]) == ["1\u20132, 3\u20134", "5\u20136"]
    assert layout.interval_text([(45.0, 45.0), (135.0, 135.01)]) == ["45, 135"]


# --- pictures -----------------------------------------------------------------------------

def _png_size(path: Path) -> tuple[int, int]:
    with Image.open(path) as im:
        assert im.format == "PNG"
        return im.size


def _same_size(pixels: tuple[int, int], fig) -> bool:
    """The picture is the figure's size at drawing.DPI (to the pixel matplotlib rounds)."""
    inches = fig.get_size_inches()
    return all(abs(p - i * drawing.DPI) < 1.0 for p, i in zip(pixels, inches))


def test_plan_picture_has_one_panel_per_step_and_its_size(tmp_path, frictionless, pentagon_plan):
    panels = layout.plan_panels(pentagon_plan, frictionless.mechanics)
    fig = drawing.plan_figure(panels, frictionless.part, "t")
    assert len(fig.axes) == len(pentagon_plan.steps) + 1
    goal_axes = [ax for ax in fig.axes if ax.spines["top"].get_linewidth() == 3]
    assert goal_axes == [fig.axes[-1]]
    # each panel's legend names its belief
    for ax, p in zip(fig.axes, panels):
        assert [t.get_text() for t in ax.get_legend().get_texts()] == [s.name for s in p.states]
    out = tmp_path / "plan.png"
    drawing.save_figure(fig, out)
    assert _same_size(_png_size(out), fig)


def test_palm_plan_draws_all_three_pictures(tmp_path, capsys):
    plan, graph, regions = tmp_path / "plan.png", tmp_path / "graph.svg", tmp_path / "regions.png"
    code = main([str(PENTAGON), "--goal", "4:right", *FAST, "--out", str(tmp_path / "p.json"),
                 "--draw", str(plan), "--draw-graph", str(graph), "--draw-regions", str(regions)])
    err = capsys.readouterr().err
    assert code == 0
    for p in (plan, graph, regions):
        assert p.stat().st_size > 10_000 and f"picture written to {p}" in err
    assert graph.read_text().lstrip().startswith("<?xml") and "<svg" in graph.read_text()[:2000]
    w, h = _png_size(regions)
    assert w > h > 300
    assert not list(tmp_path.glob(".*")), "a temporary file was left behind"


def test_pictures_without_a_goal(tmp_path, capsys):
    graph, regions = tmp_path / "graph.png", tmp_path / "regions.pdf"
    assert main([str(PENTAGON), *FAST, "--draw-graph", str(graph), "--draw-regions", str(regions)]) == 0
    assert capsys.readouterr().out == ""
    assert _png_size(graph)[0] > 800
    assert regions.read_bytes()[:4] == b"%PDF"


def test_regions_picture_has_a_panel_per_state(frictionless):
    phis = np.radians(np.arange(20.0, 160.1, 5.0))
    bands = layout.region_bands(frictionless.mechanics, phis, 0.0)
    tilts = [(d, *np.degrees(v)) for d, *v in layout.tilt_segments(frictionless.library)]
    fig = drawing.regions_figure(bands, frictionless.part, tilts, (90.0, 0.0), 0.0, "t")
    assert len(fig.axes) == 10
    assert {ax.get_title().split()[0] for ax in fig.axes} == {f"{e}:{p}" for e in range(5) for p in ("left", "right")}


@pytest.mark.parametrize("mu_max", [0.0, 0.1])
def test_graph_labels_overlap_no_label_and_no_node(mu_max):
    planner = Planner(load_part(PENTAGON), load_planner_settings(ROOT / "config", 0.0, mu_max))
    nodes, arcs = layout.graph_layout(transition_graph(planner.library), planner.mechanics, planner.settings.limits, {})
    fig, texts = drawing.graph_figure(nodes, arcs, "t", "n")
    assert len(texts) == len(arcs)
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    boxes = [t.get_window_extent(renderer) for t in texts]
    discs = [(ax.transData.transform(n.centre), ax.transData.transform(n.centre + [layout.NODE_RADIUS, 0])[0]
              - ax.transData.transform(n.centre)[0]) for n in nodes]
    frame = ax.bbox
    crowded = 0
    for i, b in enumerate(boxes):
        assert frame.x0 <= b.x0 and b.x1 <= frame.x1 and frame.y0 <= b.y0 and b.y1 <= frame.y1, texts[i].get_text()
        hits = sum(drawing._overlap(b, c) > 0 for c in boxes[i + 1:])
        for (cx, cy), r in discs:        # the label's box against the node's disc
            nx, ny = min(max(cx, b.x0), b.x1), min(max(cy, b.y0), b.y1)
            hits += (nx - cx) ** 2 + (ny - cy) ** 2 < r * r
        crowded += hits > 0
    # frictionless (30 arcs): every label is free; with friction (57 arcs, up to 4 intervals
    # each) a few may have to touch a neighbour
    assert crowded <= (0 if mu_max == 0 else 4), crowded


# --- bad flags ----------------------------------------------------------------------------

@pytest.mark.parametrize("argv,words", [
    (["--goal", "0:left", "--draw", "{d}/plan.jpg"], "must end in .png, .svg, .pdf"),
    (["--goal", "0:left", "--draw", "{d}/missing/plan.png"], "does not exist"),
    (["--goal", "0:left", "--draw", "{d}"], "must end in"),
    (["--goal", "0:left", "--draw-graph", "{d}/sub.png"], "is a directory"),
    (["--draw", "{d}/plan.png"], "--draw needs --goal"),
    (["--all-goals", "--out", "{d}/g.json", "--draw", "{d}/plan.png"], "--draw needs --goal"),
    (["--draw-regions", "{d}/r"], "must end in"),
    ([], "usage: one of --goal, --all-goals, --draw-graph or --draw-regions"),
])
def test_bad_picture_flags_exit_2_with_one_line(tmp_path, capsys, argv, words):
    (tmp_path / "sub.png").mkdir()
    code = main([str(PENTAGON), *FAST, *[a.format(d=tmp_path) for a in argv]])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("palm-plan: ") and words in lines[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sub.png"], "something was written"


def test_a_goal_without_a_plan_is_drawn_with_its_initial_belief(tmp_path, capsys):
    """Openings 89-91 deg only: too few tilts to home the pentagon (as in test_plan_cli)."""
    cfg = tmp_path / "narrow"
    cfg.mkdir()
    device = yaml.safe_load((ROOT / "config" / "device.yaml").read_text())
    device.update(phi_min_deg=89.0, phi_max_deg=91.0)
    (cfg / "device.yaml").write_text(yaml.safe_dump(device))
    out = tmp_path / "plan.png"
    code = main([str(PENTAGON), "--goal", "0:left", *FAST, "--config", str(cfg), "--out", str(tmp_path / "p.json"),
                 "--draw", str(out)])
    capsys.readouterr()
    assert code == 1
    w, h = _png_size(out)
    assert 250 < w < 400 and h > 200          # one panel: the initial belief
