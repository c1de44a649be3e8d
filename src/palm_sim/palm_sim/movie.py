"""A movie of one simulated execution (`palm-sim run --movie`): the palms and the part as
pymunk moves them, sampled at a fixed rate of simulated time, with the plan's predicted
belief and the observed state of every step; at the end of each step the predicted states
are drawn dashed where the planner's mechanics puts them, beside the simulated part.

GIF through Pillow, MP4 through ffmpeg when it is installed (matplotlib's writers, Agg).
"""
from __future__ import annotations

import math
import os
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from palm_planner.atomic_file import replacing
from palm_planner.drawing import GOAL_COLOUR, PALM_COLOUR, check_output, state_colours
from palm_planner.errors import PalmInputError
from palm_planner.geometry import Part
from palm_planner.layout import palm_segments, rotation, state_layout
from palm_planner.mechanics import PALM_NAMES, ConeMechanics
from palm_planner.plan_io import Plan, PlanStep
from palm_sim.observer import Observation
from palm_sim.world import PalmWorld

MOVIE_SUFFIXES = (".gif", ".mp4")
MOVIE_FPS = 10        # frames per simulated second, by default: the movie plays in real time
MAX_FPS = 60
HOLD_S = 0.8          # the end of each step is held this long, with the prediction drawn
DPI = 80
MISS_COLOUR = "#c0392b"


@dataclass(frozen=True)
class Frame:
    """The device and the part at one instant: pose in degrees, the part frame's origin in
    metres and its orientation in radians (world frame)."""

    time_s: float
    phi_deg: float
    beta_deg: float
    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class Chapter:
    """One stretch of the run, ending at `end_s`: the placement or drop (`step` None) or a
    plan step, with the belief the plan predicts after it and what was observed."""

    end_s: float
    number: int                   # 0: the start
    step: PlanStep | None
    belief: tuple[int, ...]
    observed: Observation
    pose_deg: tuple[float, float]   # the planned pose at its end


class RecordingWorld(PalmWorld):
    """A PalmWorld that keeps a Frame every 1/fps simulated seconds as it steps."""

    def __init__(self, *args, fps: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.frames: list[Frame] = []
        self._interval = max(1, round(1.0 / (fps * self.dt)))
        self._to_next = self._interval

    def step(self, n: int = 1) -> None:
        while n > 0:
            k = min(n, self._to_next)
            super().step(k)
            n -= k
            self._to_next -= k
            if self._to_next == 0:
                self.frames.append(Frame(self.time, *self.pose, *self.part_pose))
                self._to_next = self._interval


def check_movie_output(path: str) -> Path:
    """The --movie path, or PalmInputError: a .gif or .mp4 (this only with ffmpeg) in a
    writable directory."""
    p = check_output(path, "--movie", MOVIE_SUFFIXES)
    if p.suffix.lower() == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise PalmInputError(f"--movie {path}: writing .mp4 needs ffmpeg, which is not installed; write a .gif")
    return p


def movie_frames(frames: Sequence[Frame], chapters: Sequence[Chapter], fps: int) -> list[tuple[Frame, int, bool]]:
    """(frame, chapter index, held) for every picture of the movie: each recorded frame in
    the chapter it falls in, then the last frame before each chapter's end held for HOLD_S."""
    hold = max(1, round(HOLD_S * fps))
    out: list[tuple[Frame, int, bool]] = []
    k, last = 0, frames[0]
    for f in frames:
        while k < len(chapters) - 1 and f.time_s > chapters[k].end_s:
            out += [(last, k, True)] * hold
            k += 1
        out.append((f, k, False))
        last = f
    while k < len(chapters):
        out += [(last, k, True)] * hold
        k += 1
    return out


def _names(part: Part, states) -> str:
    m = part.edge_count
    return ", ".join(f"{q % m}:{PALM_NAMES[q // m]}" for q in states) or "-"


def _part_points(part: Part, f: Frame, points: np.ndarray) -> np.ndarray:
    return points * part.metres_per_unit @ rotation(f.theta).T + np.array([f.x, f.y])


def chapters_of(plan: Plan, story: Sequence[tuple[float, PlanStep | None, Observation]]) -> list[Chapter]:
    """The run's chapters from (end time, plan step or None for the start, observation)."""
    return [Chapter(end, k, st, tuple(st.belief if st else plan.initial), obs,
                    (st.waypoints[-1][0], st.waypoints[-1][1]) if st else plan.start_pose)
            for k, (end, st, obs) in enumerate(story)]


def write_movie(path: str | os.PathLike, plan: Plan, palm_length: float, frames: Sequence[Frame],
                story: Sequence[tuple[float, PlanStep | None, Observation]], fps: int, title: str) -> int:
    """Render the movie of a run of `plan` to `path` (a temporary file, then renamed);
    `story` has (end time, step or None for the start, observation) per chapter of the run.
    Returns the number of pictures."""
    if not frames:
        raise PalmInputError("the simulation recorded no frames: nothing to show")
    target = Path(path)
    part = plan.part
    chapters = chapters_of(plan, story)
    mech = ConeMechanics(part, palm_length)
    colours = state_colours(2 * part.edge_count)
    pictures = movie_frames(frames, chapters, fps)
    pts = np.vstack([np.zeros((1, 2))] + [_part_points(part, f, part.hull) for f in frames])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.12 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    width = 5.0
    wrap = int(width * 72 / (8 * 0.56))                  # characters of 8 pt text to a line
    belief_lines = max(len(textwrap.wrap(_belief_text(part, c), wrap)) for c in chapters)
    graph_h = width * (hi[1] - lo[1]) / (hi[0] - lo[0])
    text_h = 0.62 + 0.16 * belief_lines
    fig = Figure(figsize=(width, graph_h + text_h), dpi=DPI)
    FigureCanvasAgg(fig)
    height = fig.get_figheight()
    ax = fig.add_axes((0.0, 0.0, 1.0, graph_h / height))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.axis("off")
    fig.text(0.5, 1.0 - 0.06 / height, title, ha="center", va="top", fontsize=9)
    heading = fig.text(0.03, 1.0 - 0.27 / height, "", ha="left", va="top", fontsize=8.5)
    predicted = fig.text(0.03, 1.0 - 0.44 / height, "", ha="left", va="top", fontsize=8, linespacing=1.1)
    observed = fig.text(0.03, 1.0 - (0.46 + 0.16 * belief_lines) / height, "", ha="left", va="top", fontsize=8,
                        fontweight="bold")
    clock = ax.text(0.98, 0.02, "", transform=ax.transAxes, ha="right", va="bottom", fontsize=8, color="0.3")
    reach = 2.0 * float(np.max(np.linalg.norm(hi - lo)))
    palms = [ax.plot([], [], color=PALM_COLOUR, linewidth=3, solid_capstyle="round")[0] for _ in range(2)]
    ax.plot(0.0, 0.0, marker="o", color=PALM_COLOUR, markersize=4)
    body = Polygon(np.zeros((3, 2)), closed=True, facecolor="#9ecae1", edgecolor="#08519c", linewidth=1.4, zorder=3)
    ax.add_patch(body)
    com = ax.plot([], [], marker="o", color="#08519c", markersize=3.5, zorder=4)[0]
    ghosts: list = []
    suffix = target.suffix.lower()
    writer = animation.PillowWriter(fps=fps) if suffix == ".gif" else animation.FFMpegWriter(fps=fps, bitrate=600)
    with replacing(target) as tmp:
        with writer.saving(fig, tmp, DPI):
            shown = None
            for f, c, held in pictures:
                chapter = chapters[c]
                for seg, line in zip(palm_segments(math.radians(f.phi_deg), math.radians(f.beta_deg), reach), palms):
                    line.set_data(*seg.T)
                body.set_xy(_part_points(part, f, part.vertices))
                com.set_data(*_part_points(part, f, part.center_of_mass[None, :]).T)
                clock.set_text(f"t = {f.time_s:.1f} s (simulated)")
                if (c, held) != shown:
                    shown = (c, held)
                    _caption(part, chapter, len(plan.steps or []), held, wrap, heading, predicted, observed)
                    for g in ghosts:
                        g.remove()
                    ghosts = _ghosts(ax, mech, chapter, colours) if held else []
                writer.grab_frame()
    return len(pictures)


def _belief_text(part: Part, chapter: Chapter) -> str:
    what = "plan's initial belief" if chapter.step is None else "predicted after the step"
    return f"{what}: {_names(part, chapter.belief)}"


def _caption(part: Part, chapter: Chapter, steps: int, held: bool, wrap: int, heading, predicted, observed) -> None:
    if chapter.step is None:
        heading.set_text("start: the part settles at the start pose")
    else:
        st = chapter.step
        heading.set_text(f"step {chapter.number}/{steps}: {st.direction} tilt at phi {st.phi_deg:.1f}\u00b0")
    predicted.set_text("\n".join(textwrap.wrap(_belief_text(part, chapter), wrap)))
    if not held:
        observed.set_text("observed: (at the end of the step)")
        observed.set_color("0.4")
        return
    obs = chapter.observed
    # (a state's edge is set: Observation checks it)
    q = PALM_NAMES.index(obs.palm) * part.edge_count + cast(int, obs.edge) if obs.kind == "state" else None
    inside = q in chapter.belief
    observed.set_text(f"observed: {obs}  " + ("(in the belief; dashed: predicted)" if inside
                                              else "(NOT in the belief; dashed: predicted)"))
    observed.set_color(GOAL_COLOUR if inside else MISS_COLOUR)


def _ghosts(ax, mech: ConeMechanics, chapter: Chapter, colours) -> list:
    """The predicted states, dashed, where the mechanics puts them at the planned pose."""
    phi, beta = (math.radians(v) for v in chapter.pose_deg)
    out = []
    for q in chapter.belief:
        s = state_layout(mech, q, phi, beta)
        out.append(ax.add_patch(Polygon(s.outline, closed=True, fill=False, edgecolor=colours[q],
                                        linewidth=1.1, linestyle=(0, (3, 2)), zorder=5)))
        out.append(ax.plot(*s.resting_edge.T, color=colours[q], linewidth=2.5, alpha=0.7, zorder=5)[0])
    return out
