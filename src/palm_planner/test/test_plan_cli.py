"""`palm-plan` (CONTRACT sections 3 and 4) and plan files (plan_io.py): the documents it writes,
its exit statuses, one-line errors that leave nothing behind, and reading plans back."""
from __future__ import annotations

import copy
import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

from palm_planner.cli import main, summary
from palm_planner.errors import PalmInputError
from palm_planner.geometry import make_part
from palm_planner.part_io import load_part
from palm_planner.plan_io import plan_document, plan_from_document, read_plan

from part_strategies import WEDGED_AT_START  # this folder is on sys.path (conftest.py)

ROOT = Path(__file__).resolve().parents[3]
PARTS = ROOT / "config" / "parts"
PENTAGON = PARTS / "pentagon.yaml"
SQUARE = PARTS / "square.yaml"
PALM_PLAN = ROOT / ".venv" / "bin" / "palm-plan"
FAST = ["--mu-max", "0"]          # frictionless: the planner answers in a fraction of a second
POSE_TOL = 1e-9


def _run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _state_ok(part, obj):
    assert set(obj) >= {"edge", "palm", "normal_deg"}
    assert isinstance(obj["edge"], int) and 0 <= obj["edge"] < part.edge_count
    assert obj["palm"] in ("left", "right")
    assert -180.0 < obj["normal_deg"] <= 180.0
    assert obj["normal_deg"] == pytest.approx(float(part.normal_deg[obj["edge"]]), abs=1e-6)
    return (obj["edge"], obj["palm"])


def _valid_pose(phi, beta, model):
    assert 0.0 < phi < 180.0
    assert abs(beta) <= (180.0 - phi) / 2.0 + POSE_TOL, (phi, beta)
    assert model["phi_min_deg"] - POSE_TOL <= phi <= model["phi_max_deg"] + POSE_TOL


def check_plan_document(doc, part_path):
    """Everything CONTRACT section 3 says about a palm-plan/1 document."""
    part = load_part(part_path)
    assert doc["format"] == "palm-plan/1"
    assert doc["part"]["units"] == part.units and doc["part"]["name"] == part.name
    assert [list(map(float, v)) for v in doc["part"]["vertices"]] == part.vertices.tolist()
    assert doc["hull"] == part.hull.tolist()
    # contract numbering: ccw from the smallest x (ties: smallest y)
    hull = doc["hull"]
    assert hull[0] == min(hull)
    area = sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(hull, hull[1:] + hull[:1]))
    assert area > 0
    model = doc["model"]
    for key in ("mu_min", "mu_max", "phi_min_deg", "phi_max_deg", "palm_length"):
        assert isinstance(model[key], (int, float)), key
    start = (doc["start_pose"]["phi_deg"], doc["start_pose"]["beta_deg"])
    _valid_pose(*start, model)
    assert doc["initial"], "the initial belief is never empty"
    for s in doc["initial"]:
        _state_ok(part, s)
    goal = _state_ok(part, doc["goal"])
    if doc["steps"] is None:
        assert isinstance(doc.get("reason"), str) and doc["reason"]
        return
    if not doc["steps"]:      # nothing to do only when the part is known to be at the goal already
        assert [_state_ok(part, s) for s in doc["initial"]] == [goal]
        return
    pose = start
    for k, step in enumerate(doc["steps"]):
        assert step["direction"] in ("cw", "ccw")
        wps = step["waypoints"]
        assert len(wps) >= 2
        assert wps[0] == pytest.approx(list(pose), abs=1e-9), f"step {k} does not start where the device is"
        for phi, beta in wps:
            _valid_pose(phi, beta, model)
        # a tilt ends with the palm it turns towards horizontal, at the step's opening
        end_phi, end_beta = wps[-1]
        assert end_phi == pytest.approx(step["phi_deg"], abs=1e-6)
        half = (180.0 - end_phi) / 2.0
        assert end_beta == pytest.approx(-half if step["direction"] == "cw" else half, abs=1e-5)
        assert step["belief"]
        for s in step["belief"]:
            _state_ok(part, s)
        assert step["phi_margin_deg"] >= 0
        pose = tuple(wps[-1])
    last = {(s["edge"], s["palm"]) for s in doc["steps"][-1]["belief"]}
    target = {_state_ok(part, s) for s in doc["goal_class"]} if doc.get("goal_class") else {goal}
    assert last <= target


# ---------------------------------------------------------------- good runs

def test_goal_writes_a_plan_document(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code, stdout, err = _run([PENTAGON, "--goal", "3:right", *FAST, "--out", out], capsys)
    assert code == 0, err
    doc = json.loads(out.read_text())
    check_plan_document(doc, PENTAGON)
    assert doc["goal"]["edge"] == 3 and doc["goal"]["palm"] == "right"
    assert doc["start_pose"] == {"phi_deg": 90.0, "beta_deg": 0.0}       # config/device.yaml
    assert doc["model"]["mu_min"] == 0.0 and doc["model"]["mu_max"] == 0.0
    assert [(s["edge"], s["palm"]) for s in doc["steps"][-1]["belief"]] == [(3, "right")]
    assert "goal_class" not in doc
    assert "3:right" in stdout           # the summary table goes to stdout when --out is given


def test_goal_without_out_prints_the_document(capsys, tmp_path):
    code, stdout, err = _run([PENTAGON, "--goal", "0:left", *FAST], capsys)
    assert code == 0
    doc = json.loads(stdout)
    check_plan_document(doc, PENTAGON)
    out = tmp_path / "plan.json"
    _run([PENTAGON, "--goal", "0:left", *FAST, "--out", out], capsys)
    assert json.loads(out.read_text()) == doc


def test_known_initial_states(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code, _, err = _run([PENTAGON, "--goal", "2:left", "--initial", "0:left,4:right", *FAST, "--out", out], capsys)
    assert code == 0, err
    doc = json.loads(out.read_text())
    check_plan_document(doc, PENTAGON)
    assert [(s["edge"], s["palm"]) for s in doc["initial"]] == [(0, "left"), (4, "right")]


def test_initial_state_at_the_goal_needs_no_step(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code, _, err = _run([PENTAGON, "--goal", "0:left", "--initial", "0:left", *FAST, "--out", out], capsys)
    assert code == 0, err
    doc = json.loads(out.read_text())
    check_plan_document(doc, PENTAGON)
    assert doc["steps"] == []


def test_unknown_initial_is_every_state_resting_at_the_start(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    _run([PENTAGON, "--goal", "2:left", *FAST, "--out", a], capsys)
    _run([PENTAGON, "--goal", "2:left", "--initial", "unknown", *FAST, "--out", b], capsys)
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert da == db
    assert len(da["initial"]) == 8     # the pentagon at (90, 0): 4 states per palm


def test_explicit_zero_friction_equals_mu_max_zero(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    _run([PENTAGON, "--goal", "1:right", "--mu-max", "0", "--out", a], capsys)
    _run([PENTAGON, "--goal", "1:right", "--mu-min", "0", "--mu-max", "0", "--out", b], capsys)
    assert json.loads(a.read_text()) == json.loads(b.read_text())


def test_symmetric_part_names_its_goal_class(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code, _, err = _run([SQUARE, "--goal", "1:left", *FAST, "--out", out], capsys)
    assert code == 0, err
    doc = json.loads(out.read_text())
    check_plan_document(doc, SQUARE)
    assert sorted((s["edge"], s["palm"]) for s in doc["goal_class"]) == [(e, "left") for e in range(4)]


def test_all_goals_writes_one_plan_per_goal(tmp_path, capsys):
    out = tmp_path / "goals.json"
    code, stdout, err = _run([PENTAGON, "--all-goals", *FAST, "--out", out], capsys)
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert doc["format"] == "palm-goals/1"
    goals = [(p["goal"]["edge"], p["goal"]["palm"]) for p in doc["plans"]]
    part = load_part(PENTAGON)
    expected = [(e, palm) for palm in ("left", "right") for e in part.stable_edges]
    assert sorted(goals) == sorted(expected) and len(goals) == len(set(goals))
    for plan in doc["plans"]:
        check_plan_document(plan, PENTAGON)
        assert plan["steps"] is not None
    assert "10 of 10" in stdout


def _narrow_config(tmp_path: Path) -> Path:
    """Device limits that allow openings 89-91 deg only: too few tilts to home the pentagon."""
    d = tmp_path / "narrow"
    d.mkdir()
    device = yaml.safe_load((ROOT / "config" / "device.yaml").read_text())
    device.update(phi_min_deg=89.0, phi_max_deg=91.0)
    (d / "device.yaml").write_text(yaml.safe_dump(device))
    (d / "planner.yaml").write_text((ROOT / "config" / "planner.yaml").read_text())
    return d


@pytest.mark.parametrize("exc, status, last_line", [
    (RuntimeError("the part found no rest at a valid pose"), 3,
     "palm-plan: internal error (a bug, please report it with the input): RuntimeError: the part found no rest "
     "at a valid pose"),
    (KeyboardInterrupt(), 130, "palm-plan: interrupted"),
])
def test_a_bug_exits_3_and_ctrl_c_130_not_the_1_of_no_plan(tmp_path, capsys, monkeypatch, exc, status, last_line):
    """An exception no input explains (a planner bug) used to end palm-plan with Python's 1,
    which says a plan file was written and no plan exists."""
    def fail(*args, **kwargs):
        raise exc

    monkeypatch.setattr("palm_planner.cli.Planner.plan", fail)
    out = tmp_path / "plan.json"
    code, stdout, err = _run([PENTAGON, "--goal", "0:left", *FAST, "--out", out], capsys)
    assert code == status and err.splitlines()[-1] == last_line and not out.exists() and not stdout
    assert ("Traceback" in err) == (status == 3)


def test_no_plan_exits_1_and_still_writes_the_file(tmp_path, capsys):
    cfg = _narrow_config(tmp_path)
    out = tmp_path / "plan.json"
    code, _, _ = _run([PENTAGON, "--goal", "0:left", *FAST, "--config", cfg, "--out", out], capsys)
    assert code == 1
    doc = json.loads(out.read_text())
    check_plan_document(doc, PENTAGON)
    assert doc["steps"] is None and "no homing sequence" in doc["reason"]
    assert doc["model"]["phi_min_deg"] == 89.0

    goals = tmp_path / "goals.json"
    code, _, _ = _run([PENTAGON, "--all-goals", *FAST, "--config", cfg, "--out", goals], capsys)
    assert code == 1
    gdoc = json.loads(goals.read_text())
    assert gdoc["format"] == "palm-goals/1" and len(gdoc["plans"]) == 10
    for plan in gdoc["plans"]:
        check_plan_document(plan, PENTAGON)
    assert any(p["steps"] is None for p in gdoc["plans"])


def test_a_build_late_for_the_budget_names_the_budget_not_asking_again(tmp_path, capsys):
    """palm-plan asks its planner once and exits, so a build that the time budget runs out for
    is lost with the process: the reason names the budget, not the node's "ask again"."""
    part = tmp_path / "wedged.yaml"
    part.write_text(yaml.safe_dump({"name": "wedged", "units": "mm", "vertices": WEDGED_AT_START}))
    cfg = tmp_path / "late"
    cfg.mkdir()
    (cfg / "device.yaml").write_text((ROOT / "config" / "device.yaml").read_text())
    planner_yaml = yaml.safe_load((ROOT / "config" / "planner.yaml").read_text())
    planner_yaml["palm_planner"]["ros__parameters"]["search_time_budget_s"] = 1e-6
    (cfg / "planner.yaml").write_text(yaml.safe_dump(planner_yaml))
    out = tmp_path / "plan.json"
    # no plan from the unknown initial state can start (test_planner_bounds): a known one that a
    # half tilt is allowed from needs the full tilts, built for it within the budget
    code, _, _ = _run([part, "--goal", "1:right", "--initial", "0:left", "--mu-max", "0.2", "--config", cfg,
                       "--out", out], capsys)
    reason = json.loads(out.read_text())["reason"]
    assert code == 1
    assert "the time budget ran out while they were built for this initial belief (a larger " \
           "search_time_budget_s in planner.yaml gives it the time)" in reason, reason
    assert "ask again" not in reason


def test_console_script_runs_as_a_subprocess(tmp_path):
    assert PALM_PLAN.exists(), "run `make setup` first"
    out = tmp_path / "plan.json"
    done = subprocess.run([str(PALM_PLAN), str(PENTAGON), "--goal", "4:left", *FAST, "--out", str(out)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    check_plan_document(json.loads(out.read_text()), PENTAGON)
    bad = subprocess.run([str(PALM_PLAN), str(PENTAGON), "--goal", "9:left", *FAST, "--out", str(tmp_path / "x.json")],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr
    assert not (tmp_path / "x.json").exists()


def test_planning_imports_only_what_it_uses(tmp_path):
    """palm-plan's process start is part of every answer a person waits for: a plan with
    friction (no pictures) imports neither networkx (the transition graph's, 0.4 s), scipy
    (the LP reference's, about 1 s) nor matplotlib (drawing's)."""
    argv = [str(PENTAGON), "--goal", "4:left", "--mu-max", "0.1", "--out", str(tmp_path / "plan.json")]
    code = ("import sys; from palm_planner.cli import main; status = main(%r); "
            "print(status, sorted(m for m in ('networkx', 'scipy', 'matplotlib') if m in sys.modules))" % argv)
    done = subprocess.run([str(ROOT / ".venv" / "bin" / "python"), "-c", code],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "0 []"


def test_a_reader_that_closes_the_output_early_ends_it_quietly():
    """`palm-plan ... | head`: no traceback, and the shell's status of a tool SIGPIPE stopped.
    The reader is gone before the command has even started, so every write meets a closed
    pipe, buffered or not."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.Popen([str(PALM_PLAN), str(PENTAGON), "--goal", "4:left", *FAST], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=ROOT, env=env)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(120) == 141, err
    assert "Traceback" not in err and "BrokenPipe" not in err and "Exception ignored" not in err


def test_palm_plan_documents_are_the_planner_s_plans(tmp_path, capsys):
    """palm-plan --all-goals writes exactly the Planner's plans."""
    from palm_planner.config import load_planner_settings
    from palm_planner.planning import Planner
    out = tmp_path / "goals.json"
    assert _run([PENTAGON, "--all-goals", *FAST, "--out", out], capsys)[0] == 0
    planner = Planner(load_part(PENTAGON), load_planner_settings(ROOT / "config", mu_max=0.0))
    assert json.loads(out.read_text())["plans"] == [plan_document(p) for p in planner.plan_goals(planner.goal_states)]


# ---------------------------------------------------------------- bad input: exit 2

BAD_PARTS = {
    "self_intersecting": "units: mm\nvertices: [[0, 0], [10, 10], [10, 0], [0, 10]]\n",
    "collinear": "units: mm\nvertices: [[0, 0], [1, 1], [2, 2], [3, 3]]\n",
    "too_few_points": "units: mm\nvertices: [[0, 0], [1, 1]]\n",
    "nan": "units: mm\nvertices: [[0, 0], [.nan, 0], [0, 1]]\n",
    "com_outside": "units: mm\nvertices: [[0, 0], [10, 0], [0, 10]]\ncenter_of_mass: [8, 8]\n",
    "unknown_units": "units: furlongs\nvertices: [[0, 0], [1, 0], [0, 1]]\n",
    "empty": "",
    "not_yaml": "units: mm\nvertices: [[0, 0], [1, 0]\n",
}


def _assert_usage_error(code, out, err, out_file: Path | None):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("palm-plan: ") and "Traceback" not in err
    if out_file is not None:
        assert not out_file.exists()
        assert not list(out_file.parent.glob(f".{out_file.name}.*")), "a temporary file was left behind"
    return lines[0]


@pytest.mark.parametrize("case", sorted(BAD_PARTS))
def test_bad_part_file_exits_2(tmp_path, capsys, case):
    part = tmp_path / f"{case}.yaml"
    part.write_text(BAD_PARTS[case])
    out = tmp_path / "plan.json"
    line = _assert_usage_error(*_run([part, "--goal", "0:left", *FAST, "--out", out], capsys), out)
    assert str(part) in line
    goals = tmp_path / "goals.json"
    _assert_usage_error(*_run([part, "--all-goals", *FAST, "--out", goals], capsys), goals)


@pytest.mark.parametrize("argv,words", [
    (["--goal", "3"], "EDGE:PALM"),
    (["--goal", "3:middle"], "EDGE:PALM"),
    (["--goal", "x:left"], "EDGE:PALM"),
    (["--goal=-1:left"], "EDGE:PALM"),
    (["--goal", "-1:left"], "goes as --option=VALUE"),
    (["--goal", "5:left"], "edges 0..4"),
    (["--goal", "99:right"], "edges 0..4"),
    (["--goal", "0:left", "--initial", "7:up"], "EDGE:PALM"),
    (["--goal", "0:left", "--initial", "9:left"], "edges 0..4"),
    (["--goal", "0:left", "--initial", "0:left,"], "EDGE:PALM"),
    (["--goal", "0:left", "--initial", "3:left"], "cannot rest at the start pose"),
    (["--goal", "0:left", "--mu-min", "0.2", "--mu-max", "0.1"], "greater than"),
    (["--goal", "0:left", "--mu-min", "-0.1"], "mu-min"),
    (["--goal", "0:left", "--mu-max", "nan"], "mu-max"),
    (["--goal", "0:left", "--mu-max", "inf"], "mu-max"),
    (["--goal", "0:left", "--mu-max", "1.5"], "below 1"),
    (["--goal", "0:left", "--mu-max", "abc"], "mu-max"),
    (["--all-goals"], "--out"),
    (["--goal", "0:left", "--all-goals"], "usage"),
    ([], "usage"),
])
def test_bad_arguments_exit_2(tmp_path, capsys, argv, words):
    out = tmp_path / "plan.json"
    args = [PENTAGON, *argv]
    if not any(a.startswith("--mu") for a in argv):
        args += FAST
    if argv != ["--all-goals"]:
        args += ["--out", out]
    line = _assert_usage_error(*_run(args, capsys), out)
    assert words in line, line


def test_missing_part_file_exits_2(tmp_path, capsys):
    out = tmp_path / "plan.json"
    line = _assert_usage_error(*_run([tmp_path / "nope.yaml", "--goal", "0:left", *FAST, "--out", out], capsys), out)
    assert "no such file" in line


def test_out_in_a_missing_directory_exits_2(tmp_path, capsys):
    out = tmp_path / "missing" / "plan.json"
    _assert_usage_error(*_run([PENTAGON, "--goal", "0:left", *FAST, "--out", out], capsys), out)


def test_out_naming_a_directory_exits_2(tmp_path, capsys):
    code, _, err = _run([PENTAGON, "--goal", "0:left", *FAST, "--out", tmp_path], capsys)
    assert code == 2 and err.strip() == f"palm-plan: --out {tmp_path}: is a directory, not a file to write"
    assert list(tmp_path.iterdir()) == []


def test_an_output_that_cannot_be_written_exits_2_with_one_line(tmp_path, capsys, monkeypatch):
    """A full disk, say: one line, not a traceback and Python's 1 (which says no plan exists)."""
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("palm_planner.cli.write_json_atomic", full)
    code, _, err = _run([PENTAGON, "--all-goals", *FAST, "--out", tmp_path / "goals.json"], capsys)
    assert code == 2 and err.splitlines()[-1] == "palm-plan: [Errno 28] No space left on device"


def test_bad_input_leaves_an_existing_output_untouched(tmp_path, capsys):
    out = tmp_path / "plan.json"
    out.write_text("old")
    code = main([str(PENTAGON), "--goal", "77:left", *FAST, "--out", str(out)])
    capsys.readouterr()
    assert code == 2 and out.read_text() == "old"


# ---------------------------------------------------------------- plan files: round trip

@pytest.fixture(scope="module")
def plan_doc(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    assert main([str(PENTAGON), "--goal", "1:left", *FAST, "--out", str(out)]) == 0
    return json.loads(out.read_text())


def test_plan_document_round_trip(plan_doc):
    plan = plan_from_document(plan_doc)
    again = plan_document(plan)
    assert again == plan_doc
    twice = plan_from_document(again)
    assert twice.goal == plan.goal and twice.initial == plan.initial and twice.start_pose == plan.start_pose
    assert twice.model == plan.model and twice.goal_class == plan.goal_class
    assert [(s.direction, s.phi_deg, s.waypoints, s.belief, s.phi_margin_deg) for s in twice.steps] == \
        [(s.direction, s.phi_deg, s.waypoints, s.belief, s.phi_margin_deg) for s in plan.steps]


def test_planner_plan_round_trips_through_its_document():
    from palm_planner.config import load_planner_settings
    from palm_planner.planning import Planner
    planner = Planner(load_part(SQUARE), load_planner_settings(ROOT / "config", mu_min=0.0, mu_max=0.0))
    for plan in planner.plan_goals(planner.goal_states[:2]):
        back = plan_from_document(plan_document(plan))
        assert back.goal == plan.goal and back.initial == plan.initial
        assert sorted(back.goal_class) == sorted(plan.goal_class)
        assert back.start_pose == plan.start_pose and back.model == plan.model
        assert len(back.steps) == len(plan.steps)
        for a, b in zip(back.steps, plan.steps):
            assert a.direction == b.direction and a.belief == b.belief
            assert a.phi_deg == pytest.approx(b.phi_deg, abs=1e-6)
            assert a.phi_margin_deg == pytest.approx(b.phi_margin_deg, abs=1e-6)
            assert len(a.waypoints) == len(b.waypoints)
            for p, q in zip(a.waypoints, b.waypoints):
                assert p == pytest.approx(q, abs=2e-6)
        assert back.part.hull.tolist() == plan.part.hull.tolist()


def test_read_plan_accepts_a_written_plan(tmp_path, plan_doc):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan_doc))
    plan = read_plan(path)
    assert plan.goal == 1 and plan.steps


def _corrupt(doc, how):
    d = copy.deepcopy(doc)
    if how == "format":
        d["format"] = "palm-plan/2"
    elif how == "pose":
        d["steps"][0]["waypoints"][-1] = [90.0, 60.0]          # right palm below horizontal
    elif how == "start_pose":
        d["start_pose"] = {"phi_deg": 200.0, "beta_deg": 0.0}
    elif how == "edge":
        d["steps"][0]["belief"][0]["edge"] = 99
    elif how == "palm":
        d["goal"]["palm"] = "middle"
    elif how == "normal":
        d["goal"]["normal_deg"] += 10.0
    elif how == "continuity":
        d["steps"][1]["waypoints"][0] = [d["steps"][1]["waypoints"][0][0] - 1.0, d["steps"][1]["waypoints"][0][1]]
    elif how == "first_waypoint":
        d["steps"][0]["waypoints"][0] = [91.0, 0.0]
    elif how == "hull":
        d["hull"] = d["hull"][1:] + d["hull"][:1]               # numbered from another vertex
    elif how == "direction":
        d["steps"][0]["direction"] = "up"
    elif how == "empty_belief":
        d["steps"][0]["belief"] = []
    elif how == "initial":
        d["initial"] = []
    return d


CORRUPTIONS = {
    "format": "format must be", "pose": "not a valid pose", "start_pose": "not a valid pose",
    "edge": "not an edge of the hull", "palm": "must be 'left' or 'right'", "normal": "does not match edge",
    "continuity": "is not where the device is", "first_waypoint": "is not where the device is",
    "hull": "hull does not match", "direction": "direction must be", "empty_belief": "belief must be",
    "initial": "initial must be",
}


@pytest.mark.parametrize("how", sorted(CORRUPTIONS))
def test_read_plan_rejects_bad_documents(tmp_path, plan_doc, how):
    assert len(plan_doc["steps"]) >= 2
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(_corrupt(plan_doc, how)))
    with pytest.raises(PalmInputError) as err:
        read_plan(path)
    msg = str(err.value)
    assert CORRUPTIONS[how] in msg and "\n" not in msg and msg.startswith(str(path)), msg


def test_read_plan_rejects_non_json_and_missing_files(tmp_path):
    path = tmp_path / "plan.json"
    path.write_text("{not json")
    with pytest.raises(PalmInputError, match="not JSON"):
        read_plan(path)
    with pytest.raises(PalmInputError, match="no such file"):
        read_plan(tmp_path / "missing.json")


def test_no_plan_document_round_trips(tmp_path, capsys):
    cfg = _narrow_config(tmp_path)
    out = tmp_path / "plan.json"
    assert _run([PENTAGON, "--goal", "0:left", *FAST, "--config", cfg, "--out", out], capsys)[0] == 1
    plan = read_plan(out)
    assert plan.steps is None and "no homing sequence" in plan.reason
    assert plan_document(plan) == json.loads(out.read_text())


def test_normal_deg_is_in_the_contract_range_for_a_180_degree_normal(tmp_path, capsys):
    """The rectangle's left edge has normal exactly 180 deg: written as 180, never -180."""
    part = make_part([[0, 0], [80, 0], [80, 30], [0, 30]], units="mm")
    assert float(part.normal_deg[3]) == 180.0
    out = tmp_path / "plan.json"
    code, _, err = _run([PARTS / "rectangle.yaml", "--goal", "3:left", *FAST, "--out", out], capsys)
    assert code == 0, err
    doc = json.loads(out.read_text())
    normals = [s["normal_deg"] for s in doc["initial"] + [doc["goal"]] + doc["goal_class"]]
    assert 180.0 in normals and -180.0 not in normals


def test_the_summary_names_the_friction_cells_a_plan_was_made_for(tmp_path, capsys):
    """A plan made by two friction cells (friction_cells.py) says so in its model and its summary."""
    out = tmp_path / "plan.json"
    code, _, err = _run([PENTAGON, "--goal", "3:right", *FAST, "--out", out], capsys)
    assert code == 0, err
    doc = json.loads(out.read_text())
    doc["model"]["friction_cells"] = [[0.0, 0.175], [0.175, 0.2]]
    text = summary(plan_from_document(doc))
    assert "friction cells [0, 0.175] and [0.175, 0.2] each alone" in text
    assert "friction cells" not in summary(plan_from_document(json.loads(out.read_text())))
