"""`palm-sim run --movie` (movie.py): frames sampled from the simulation at the asked rate,
every chapter of the run shown and held, a GIF of the expected size, one-line errors for
bad movie flags; and the planner's drawing of a state (palm_planner.layout) agreeing with
where the simulator puts the part in that state."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib import animation
from PIL import Image

from palm_planner.geometry import make_part
from palm_planner.layout import state_layout
from palm_planner.mechanics import ConeMechanics
from palm_planner.plan_io import Plan, PlanStep, plan_document
from palm_sim import movie
from palm_sim.cli import main
from palm_sim.observer import Observation
from palm_sim.placement import place
from palm_sim.world import PalmWorld

RECT = make_part([[0, 0], [80, 0], [80, 30], [0, 30]], units="mm", name="rectangle")
MODEL = {"mu_min": 0.0, "mu_max": 0.2, "phi_min_deg": 20, "phi_max_deg": 160, "palm_length": 0.3}
STEP1 = PlanStep("ccw", 90.0, [(90.0, 0.0), (90.0, 45.0)], [0, 2], 5.0)
STEP2 = PlanStep("cw", 90.0, [(90.0, 45.0), (90.0, -45.0)], [5, 7], 5.0)   # 1:right, 3:right
PLAN = Plan(RECT, dict(MODEL), (90.0, 0.0), [0, 2], 5, [STEP1, STEP2], goal_class=[5, 7])


@pytest.fixture
def plan_file(tmp_path) -> Path:
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan_document(PLAN)))
    return path


def test_recording_world_keeps_a_frame_every_1_over_fps_seconds():
    world = movie.RecordingWorld(RECT, 0.1, fps=20)
    place(world, 0, "left", 90.0, 0.0)
    world.move_to(90.0, 30.0)
    times = np.array([f.time_s for f in world.frames])
    assert len(times) > 10
    assert np.allclose(np.diff(times), 0.05, atol=world.dt / 2)
    assert world.frames[0].time_s == pytest.approx(0.05, abs=world.dt)
    betas = [f.beta_deg for f in world.frames]           # the tilt, as the palms moved
    assert all(b1 >= b0 - 1e-9 for b0, b1 in zip(betas, betas[1:]))
    assert 30.0 - world.device.tilt_speed_deg_s * 0.05 <= betas[-1] <= 30.0 + 1e-9


def test_movie_frames_show_every_chapter_in_order_and_hold_its_end():
    frames = [movie.Frame(0.1 * k, 90.0, 0.0, 0.0, 0.0, 0.0) for k in range(1, 31)]   # 0.1 .. 3.0 s
    obs = Observation("state", 0, "left", -90.0)
    story = [(0.45, None, obs), (1.95, STEP1, obs), (3.0, STEP2, obs)]
    chapters = movie.chapters_of(PLAN, story)
    assert [c.belief for c in chapters] == [(0, 2), (0, 2), (5, 7)]
    assert [c.pose_deg for c in chapters] == [(90.0, 0.0), (90.0, 45.0), (90.0, -45.0)]
    pictures = movie.movie_frames(frames, chapters, fps=10)
    hold = round(movie.HOLD_S * 10)
    assert len(pictures) == len(frames) + 3 * hold
    order = [k for _, k, _ in pictures]
    assert order == sorted(order)
    for k, chapter in enumerate(chapters):
        shown = [f for f, c, held in pictures if c == k and not held]
        assert all(f.time_s <= chapter.end_s + 1e-9 for f in shown)
        held = [f for f, c, h in pictures if c == k and h]
        assert len(held) == hold and held[0].time_s <= chapter.end_s + 1e-9


def test_run_writes_a_gif_of_the_run(plan_file, tmp_path, capsys):
    out = tmp_path / "run.gif"
    assert main(["run", str(plan_file), "--initial", "2:left", "--mu", "0.1", "--movie", str(out),
                 "--movie-fps", "5"]) == 0
    stdout = capsys.readouterr().out
    assert f"written to {out}" in stdout and "goal reached" in stdout
    n = int(stdout.split("movie of ")[1].split()[0])
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.size[0] == round(5.0 * movie.DPI)
        assert 10 < im.n_frames <= n            # Pillow merges the held (identical) frames
        assert im.info["duration"] == 200       # 5 frames per simulated second: real time
    assert out.stat().st_size < 1_000_000
    assert not list(tmp_path.glob(".run.gif*")), "a temporary file was left behind"


@pytest.mark.parametrize("flags,words", [
    (["--movie", "{d}/run.avi"], "must end in .gif, .mp4"),
    (["--movie", "{d}/missing/run.gif"], "does not exist"),
    (["--movie", "{d}"], "must end in"),
    (["--movie-fps", "10"], "--movie-fps needs --movie"),
    (["--movie", "{d}/run.gif", "--movie-fps", "0"], "integer >= 1"),
    (["--movie", "{d}/run.gif", "--movie-fps", "61"], "at most 60"),
])
def test_bad_movie_flags_exit_2_with_one_line(plan_file, tmp_path, capsys, flags, words):
    before = sorted(tmp_path.iterdir())
    code = main(["run", str(plan_file), "--initial", "0:left", *[f.format(d=tmp_path) for f in flags]])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("palm-sim") and words in lines[0], err
    assert sorted(tmp_path.iterdir()) == before


@pytest.mark.skipif(animation.writers.is_available("ffmpeg"), reason="ffmpeg is installed: .mp4 works")
def test_mp4_without_ffmpeg_is_a_usage_error(plan_file, tmp_path, capsys):
    assert main(["run", str(plan_file), "--initial", "0:left", "--movie", str(tmp_path / "run.mp4")]) == 2
    assert "needs ffmpeg" in capsys.readouterr().err


@pytest.mark.parametrize("pose", [(90.0, 0.0), (70.0, 55.0), (120.0, -30.0), (40.0, -70.0)])
def test_the_planner_draws_a_state_where_the_simulator_places_it(pentagon, pose):
    """Both follow the contract's frames: the drawn hull is the simulator's, vertex by vertex."""
    phi, beta = pose
    mech = ConeMechanics(pentagon, 0.3)
    world = PalmWorld(pentagon, 0.0)
    for q in range(mech.n_states):
        drawn = state_layout(mech, q, math.radians(phi), math.radians(beta))
        place(world, drawn.edge, ("left", "right")[drawn.palm], phi, beta)
        assert np.allclose(world.hull_world(), drawn.hull, atol=1e-9), drawn.name
        assert np.allclose(world.com_world(), drawn.com, atol=1e-9)
