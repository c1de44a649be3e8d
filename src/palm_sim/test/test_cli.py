"""The palm-sim command (CONTRACT section 4): `trials` and `run`, in-process through main() and
once as the installed console script.

Test plans are written by hand for the 80 x 30 mm rectangle. Hull edges (contract numbering):
0 bottom (normal -90), 1 right (0), 2 top (90), 3 left (180). At the start pose (90, 0) the
rectangle nests in the 90-degree V with a corner in the hinge, one edge flush on each palm;
placed with edge e on the left palm, edge e+1 lies on the right palm. A tilt is a rigid rotation
of the V with the part nested in it, so, whatever the friction:
  step 1, ccw to (90, 45): the left palm becomes horizontal, the part rests on it: e:left;
  step 2, cw to (90, -45): the right palm becomes horizontal: (e+1):right.
From initial {0:left, 2:left} (the two long edges, one symmetry class) the beliefs are
{0:left, 2:left} and then {1:right, 3:right}.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from palm_planner.geometry import make_part
from palm_planner.plan_io import Plan, PlanStep, plan_document
from palm_sim.cli import main

RECT = make_part([[0, 0], [80, 0], [80, 30], [0, 30]], units="mm", name="rectangle")
MODEL = {"mu_min": 0.0, "mu_max": 0.2, "phi_min_deg": 20, "phi_max_deg": 160, "palm_length": 0.3}
STEP1 = PlanStep("ccw", 90.0, [(90.0, 0.0), (90.0, 45.0)], [0, 2], 5.0)
STEP2 = PlanStep("cw", 90.0, [(90.0, 45.0), (90.0, -45.0)], [5, 7], 5.0)   # 1:right, 3:right


def one_step_doc(model=MODEL):
    return plan_document(Plan(RECT, dict(model), (90.0, 0.0), [0, 2], 0, [STEP1], goal_class=[0, 2]))


def two_step_doc():
    return plan_document(Plan(RECT, dict(MODEL), (90.0, 0.0), [0, 2], 5, [STEP1, STEP2], goal_class=[5, 7]))


def write(path: Path, doc) -> Path:
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def palm_sim_script() -> Path:
    for d in (Path(sys.executable).parent, Path(__file__).resolve().parents[3] / ".venv" / "bin"):
        if (d / "palm-sim").exists():
            return d / "palm-sim"
    pytest.fail("the palm-sim console script is not installed (run `make setup`)")


def state(edge, palm):
    return {"edge": edge, "palm": palm, "normal_deg": float(RECT.normal_deg[edge])}


# --- trials ----------------------------------------------------------------------------------

def test_trials_file_has_every_case_and_a_consistent_success_rate(tmp_path, capsys):
    plan = write(tmp_path / "plan.json", one_step_doc())
    out = tmp_path / "trials.json"
    rc = main(["trials", str(plan), "--mu", "0", "--mu", "0.2", "--drops", "3", "--seed", "5",
               "--jobs", "2", "--out", str(out)])
    assert rc == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "palm-trials/1"
    trials = doc["trials"]
    assert len(trials) == 2 * 2 + 3 * 2                     # (initial states + drops) x mu values
    assert sorted({t["mu"] for t in trials}) == [0.0, 0.2]
    assert doc["success_rate"] == pytest.approx(sum(t["success"] for t in trials) / len(trials))
    placed = [t for t in trials if t["initial"] != "drop"]
    drops = [t for t in trials if t["initial"] == "drop"]
    assert len(placed) == 4 and len(drops) == 6
    # placed in a long edge on the left palm, the ccw tilt keeps it there (module docstring)
    for t in placed:
        assert t["success"] and t["final"] == t["initial"] and t["observed"] == [t["initial"]]
        assert t["in_belief"] == [True]
    goal_class = [state(0, "left"), state(2, "left")]
    for t in drops:
        assert t["seed"] in (5, 6, 7) and "dropped_into" in t
        assert t["success"] == (t["final"] in goal_class)
        assert t["in_belief"] == [t["final"] in goal_class]
    # the same seeds at every friction value
    assert sorted(t["seed"] for t in drops) == [5, 5, 6, 6, 7, 7]
    # the table: one row per friction value with placed and drop counts, and a total row
    text = capsys.readouterr().out
    rows = {line.split()[0]: line for line in text.splitlines() if line.split() and line.split()[0] in ("0.000", "0.200", "all")}
    assert set(rows) == {"0.000", "0.200", "all"}
    for mu in (0.0, 0.2):
        ok = sum(t["success"] for t in drops if t["mu"] == mu)
        assert "2/2" in rows[f"{mu:.3f}"] and f"{ok}/3" in rows[f"{mu:.3f}"]
    summary = {r["mu"]: r for r in doc["summary"]}
    assert summary[0.2]["placed_trials"] == 2 and summary[0.2]["drop_trials"] == 3


def test_trials_default_mu_from_the_plan_deduplicated_and_drops_reproducible(tmp_path):
    plan = write(tmp_path / "plan.json", one_step_doc(dict(MODEL, mu_min=0.1, mu_max=0.1)))
    docs = []
    for name in ("a.json", "b.json"):
        assert main(["trials", str(plan), "--drops", "2", "--jobs", "1", "--out", str(tmp_path / name)]) == 0
        docs.append(json.loads((tmp_path / name).read_text()))
    assert [t["mu"] for t in docs[0]["trials"]] == [0.1] * 4
    assert docs[0]["trials"] == docs[1]["trials"]


def test_a_bug_exits_3_with_the_traceback_and_one_line_naming_it(tmp_path, capsys, monkeypatch):
    def fail(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr("palm_sim.cli.cmd_trials", fail)
    plan = write(tmp_path / "plan.json", one_step_doc())
    assert main(["trials", str(plan), "--out", str(tmp_path / "trials.json")]) == 3
    err = capsys.readouterr().err
    assert "Traceback" in err and err.splitlines()[-1].endswith("internal error (a bug, please report it with "
                                                              "the input): RuntimeError: boom")


def test_trials_on_a_file_without_a_plan_exit_1_with_an_empty_trials_file(tmp_path, capsys):
    doc = one_step_doc()
    doc["steps"], doc["reason"] = None, "no homing plan for this goal"
    plan = write(tmp_path / "plan.json", doc)
    out = tmp_path / "trials.json"
    assert main(["trials", str(plan), "--out", str(out)]) == 1
    assert len(capsys.readouterr().err.splitlines()) == 1
    got = json.loads(out.read_text())
    assert got["format"] == "palm-trials/1" and got["trials"] == [] and got["success_rate"] is None


def test_console_script_runs_trials_as_a_subprocess(tmp_path):
    plan = write(tmp_path / "plan.json", two_step_doc())
    out = tmp_path / "trials.json"
    proc = subprocess.run([str(palm_sim_script()), "trials", str(plan), "--mu", "0.1", "--drops", "2",
                           "--jobs", "2", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert len(doc["trials"]) == 2 + 2
    placed = [t for t in doc["trials"] if t["initial"] != "drop"]
    assert [t["observed"] for t in placed] == [[state(0, "left"), state(1, "right")],
                                               [state(2, "left"), state(3, "right")]]
    assert all(t["success"] and t["in_belief"] == [True, True] for t in placed)
    assert "0.100" in proc.stdout
    bad = write(tmp_path / "bad.json", "{not json")
    proc = subprocess.run([str(palm_sim_script()), "trials", str(bad), "--out", str(tmp_path / "x.json")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.json").exists()


# --- run -------------------------------------------------------------------------------------

def test_run_prints_one_row_per_step_beside_the_belief(tmp_path, capsys):
    plan = write(tmp_path / "plan.json", two_step_doc())
    assert main(["run", str(plan), "--initial", "2:left", "--mu", "0.1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    steps = [line.split() for line in lines if line.split() and line.split()[0].isdigit()]
    assert len(steps) == 2
    # step, direction, pose (2 tokens), observed, in belief, belief
    assert steps[0][1] == "ccw" and steps[0][4] == "2:left" and steps[0][5] == "yes" and steps[0][6] == "0:left,2:left"
    assert steps[1][1] == "cw" and steps[1][4] == "3:right" and steps[1][5] == "yes"
    assert "goal reached" in lines[-1]


def test_run_outside_the_belief_says_no(tmp_path, capsys):
    plan = write(tmp_path / "plan.json", one_step_doc())
    assert main(["run", str(plan), "--initial", "1:left"]) == 0      # mu: the plan's mu_min
    lines = capsys.readouterr().out.splitlines()
    step = [line.split() for line in lines if line.split() and line.split()[0] == "1"]
    assert len(step) == 1 and step[0][4] == "1:left" and step[0][5] == "no"
    assert "NOT reached" in lines[-1]


# --- bad input -------------------------------------------------------------------------------

def _bad_plans():
    def edit(f):
        doc = one_step_doc()
        f(doc)
        return doc
    return {
        "wrong format": edit(lambda d: d.update(format="palm-plan/2")),
        "invalid start pose": edit(lambda d: d.update(start_pose={"phi_deg": 90.0, "beta_deg": 60.0})),
        "invalid waypoint": edit(lambda d: d["steps"][0]["waypoints"].append([90.0, 50.0])),
        "unknown edge": edit(lambda d: d["initial"].append({"edge": 7, "palm": "left", "normal_deg": 0.0})),
        "unknown palm": edit(lambda d: d.update(goal={"edge": 0, "palm": "up", "normal_deg": -90.0})),
        "normal_deg mismatch": edit(lambda d: d["steps"][0]["belief"][0].update(normal_deg=90.0)),
        "hull mismatch": edit(lambda d: d.update(hull=d["hull"][1:] + d["hull"][:1])),
        "bad mu in model": edit(lambda d: d["model"].update(mu_min="low")),
        "not JSON": '{"format": "palm-plan/1", ',
        "not an object": "[1, 2]",
        "missing file": None,
    }


@pytest.mark.parametrize("case", list(_bad_plans()))
@pytest.mark.parametrize("command", ["trials", "run"])
def test_bad_plan_files_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, case, command):
    doc = _bad_plans()[case]
    if command == "run" and case == "bad mu in model":
        doc["model"]["mu_min"] = -1.0     # run reads mu_min only when --mu is not given
    plan = tmp_path / "plan.json"
    if doc is not None:
        write(plan, doc)
    out = tmp_path / "trials.json"
    args = ["trials", str(plan), "--drops", "1", "--jobs", "1", "--out", str(out)] if command == "trials" \
        else ["run", str(plan), "--initial", "0:left"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("palm-sim"), err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == (["plan.json"] if doc is not None else [])


@pytest.mark.parametrize("flags", [
    [],
    ["bogus"],
    ["trials", "{plan}"],                                       # no --out
    ["trials", "{plan}", "--out", "{out}", "--mu", "-1"],
    ["trials", "{plan}", "--out", "{out}", "--mu", "nan"],
    ["trials", "{plan}", "--out", "{out}", "--mu", "inf"],
    ["trials", "{plan}", "--out", "{out}", "--mu", "x"],
    ["trials", "{plan}", "--out", "{out}", "--drops", "-1"],
    ["trials", "{plan}", "--out", "{out}", "--drops", "1.5"],
    ["trials", "{plan}", "--out", "{out}", "--jobs", "0"],
    ["trials", "{plan}", "--out", "{out}", "--frobnicate"],
    ["trials", "{plan}", "--out", "{tmp}/no/such/dir/t.json"],
    ["trials", "{plan}", "--out", "{out}", "--config", "{tmp}/nowhere"],
    ["run", "{plan}"],                                          # no --initial
    ["run", "{plan}", "--initial", "1:up"],
    ["run", "{plan}", "--initial", "nine:left"],
    ["run", "{plan}", "--initial", "9:left"],                   # the rectangle has 4 edges
    ["run", "{plan}", "--initial", "0:left", "--mu", "-0.5"],
])
def test_bad_flags_exit_2_with_one_line(tmp_path, capsys, flags):
    plan = write(tmp_path / "plan.json", one_step_doc())
    out = tmp_path / "trials.json"
    argv = [f.format(plan=plan, out=out, tmp=tmp_path) for f in flags]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "usage" not in err, err
    assert not out.exists()


def test_help_exits_0(capsys):
    assert main(["trials", "--help"]) == 0
    assert "drop" in capsys.readouterr().out
