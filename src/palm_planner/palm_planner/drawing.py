"""Pictures of plans, of the transition graph and of the equivalence regions (matplotlib,
Agg, no pyplot state): the geometry comes from `layout`, this module only renders it.

Each `*_figure` function returns a Figure so tests can count its panels; `save_figure`
writes it without ever leaving half a file.
"""
from __future__ import annotations

import math
import os
import textwrap
from pathlib import Path
from typing import cast

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Polygon
from matplotlib.path import Path as MplPath
from matplotlib.transforms import Bbox

from palm_planner.atomic_file import replacing
from palm_planner.errors import PalmInputError
from palm_planner.geometry import Part
from palm_planner.layout import (NODE_RADIUS, GraphArc, GraphNode, Panel, RegionBand, StateLayout, graph_layout,
                                 interval_text, panel_views, plan_panels, region_bands,
                                 tilt_segments)
from palm_planner.mechanics import PALM_NAMES, half_span
from palm_planner.search import transition_graph

PICTURE_SUFFIXES = (".png", ".svg", ".pdf")
DPI = 100
DIRECTION_COLOURS = {"cw": "#1f5fa8", "ccw": "#d9660b"}
PALM_COLOUR = "0.25"
GOAL_COLOUR = "#1a9641"
FILL_ALPHA = 0.15          # a part's fill: light, so the states of a belief show through each other


def check_output(path: str, flag: str, suffixes: tuple[str, ...] = PICTURE_SUFFIXES) -> Path:
    """The output path of `flag`, or PalmInputError (one line) for a wrong suffix, a missing
    or unwritable directory, or a directory in its place."""
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise PalmInputError(f"{flag} {path}: the file name must end in {', '.join(suffixes)}")
    if p.is_dir():
        raise PalmInputError(f"{flag} {path}: is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise PalmInputError(f"{flag} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise PalmInputError(f"{flag} {path}: directory {parent} is not writable")
    return p


def save_figure(fig: Figure, path: str | os.PathLike) -> None:
    """Render to a temporary file beside `path`, then rename it into place."""
    with replacing(path) as tmp:
        fig.savefig(tmp, format=Path(path).suffix[1:].lower(), dpi=DPI)


def state_colours(n_states: int) -> list:
    """One colour per state, the same in every panel of a picture."""
    cmap = colormaps["tab10" if n_states <= 10 else "tab20"]
    return [cmap(q % cmap.N) for q in range(n_states)]


def _deg(x: float, digits: int = 1) -> str:
    return f"{math.degrees(x):.{digits}f}"


def _nice_length(span: float) -> float:
    """A round length (1, 2 or 5 times a power of ten) of about a quarter of `span`."""
    target = span / 4.0
    base = 10.0 ** math.floor(math.log10(target))
    return max(f * base for f in (1.0, 2.0, 5.0) if f * base <= target)


def draw_state(ax, s: StateLayout, colour, scale: float = 1.0, zorder: float = 2,
               label: str | None = None) -> None:
    """The part's outline (filled lightly), its resting edge thick on the palm, and its
    centre of mass; `scale` thins the lines for small drawings."""
    ax.add_patch(Polygon(s.outline, closed=True, facecolor=(*colour[:3], FILL_ALPHA), edgecolor=colour,
                         linewidth=1.3 * scale, label=label, zorder=zorder))
    ax.plot(*s.resting_edge.T, color=colour, linewidth=4.0 * scale, solid_capstyle="butt", zorder=zorder)
    ax.plot(*s.com, marker="o", markersize=3.5 * scale, color=colour, markeredgecolor="black",
            markeredgewidth=0.4 * scale, zorder=zorder)


def draw_palms(ax, palms: np.ndarray, width: float = 3.0, zorder: float = 1) -> None:
    for seg in palms:
        ax.plot(*seg.T, color=PALM_COLOUR, linewidth=width, solid_capstyle="round", zorder=zorder)


# --- plan storyboard ---------------------------------------------------------------------

def _panel_title(p: Panel, total: int) -> str:
    if p.step == 0:
        return f"start: phi {_deg(p.pose[0])}\u00b0, beta {_deg(p.pose[1])}\u00b0\ninitial belief"
    phi, margin = cast(float, p.phi), cast(float, p.margin)     # (set in a step's panel: its tilt's)
    return (f"step {p.step}/{total}: {p.direction} tilt at phi {_deg(phi)}\u00b0" + (" \u2014 goal" if p.goal else "")
            + f"\nmargin \u00b1{_deg(margin, 2)}\u00b0, ends at beta {_deg(p.pose[1])}\u00b0")


PANEL_WIDTH = 3.0          # inches
LEGEND_ROW = 0.19          # inches per row of a panel's legend


def plan_figure(panels: list[Panel], part: Part, title: str, note: str = "") -> Figure:
    """One panel per step, all at one scale, each with a legend of its belief underneath
    (the states keep their colour from panel to panel); the goal panel framed in green."""
    n = len(panels)
    cols = min(n, 5)
    rows = math.ceil(n / cols)
    colours = state_colours(2 * part.edge_count)
    legend_cols = [3 if len(p.states) > 6 else 2 for p in panels]
    legend_rows = max(math.ceil(len(p.states) / c) for p, c in zip(panels, legend_cols))
    views = panel_views(panels, 0.05)
    x0, x1, y0, y1 = views[0]
    panel_h = (PANEL_WIDTH - 0.2) * (y1 - y0) / (x1 - x0)
    fig_w = cols * PANEL_WIDTH + 0.2
    title_lines = textwrap.wrap(title, int(fig_w * 72 / (11.5 * 0.58)))
    note_lines = textwrap.wrap(note, int(fig_w * 72 / (8.5 * 0.55)))
    head = 0.15 + 0.22 * len(title_lines) + 0.16 * len(note_lines) + 0.1     # inches above the panels
    title_h = 0.45                                                             # a panel's own title
    cell_h = title_h + panel_h + 0.1 + LEGEND_ROW * legend_rows
    fig_h = head + rows * cell_h
    fig = Figure(figsize=(fig_w, fig_h), dpi=DPI)
    FigureCanvasAgg(fig)
    fig.text(0.5, 1.0 - 0.1 / fig_h, "\n".join(title_lines), ha="center", va="top", fontsize=11.5)
    if note_lines:
        fig.text(0.5, 1.0 - (0.12 + 0.22 * len(title_lines)) / fig_h, "\n".join(note_lines), ha="center",
                 va="top", fontsize=8.5, color="0.25")
    for k, p in enumerate(panels):
        r, c = divmod(k, cols)
        top = head + r * cell_h + title_h
        ax = fig.add_axes(((0.2 + c * PANEL_WIDTH) / fig_w, 1.0 - (top + panel_h) / fig_h,
                           (PANEL_WIDTH - 0.2) / fig_w, panel_h / fig_h))
        x0, x1, y0, y1 = views[k]
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        draw_palms(ax, p.palms)
        ax.plot(0.0, 0.0, marker="o", color=PALM_COLOUR, markersize=4)
        for s in p.states:
            draw_state(ax, s, colours[s.state], label=s.name + (" leaning" if s.leaning else ""))
        goal = p.goal and p.step > 0
        ax.set_title(_panel_title(p, n - 1), fontsize=8.5, pad=3, color=GOAL_COLOUR if goal else "black",
                     fontweight="bold" if goal else "normal")
        if goal:
            for spine in ax.spines.values():
                spine.set_edgecolor(GOAL_COLOUR)
                spine.set_linewidth(3)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.01), ncol=legend_cols[k], fontsize=7.5,
                  frameon=False, handlelength=1.2, columnspacing=0.9, borderaxespad=0.2)
        if k == 0:
            _scale_bar(ax, part, *views[0])
    return fig


def _scale_bar(ax, part: Part, x0: float, x1: float, y0: float, y1: float) -> None:
    """A bar of a round length in part units and the direction of gravity, in the bottom
    corners (below the palms at the usual start pose)."""
    length = _nice_length((x1 - x0) / part.metres_per_unit) * part.metres_per_unit
    w, h = x1 - x0, y1 - y0
    x, y = x0 + 0.04 * w, y0 + 0.06 * h
    ax.plot([x, x + length], [y, y], color="black", linewidth=2)
    ax.text(x + 0.5 * length, y + 0.03 * h, f"{length / part.metres_per_unit:g} {part.units}",
            ha="center", va="bottom", fontsize=7)
    gx = x1 - 0.05 * w
    ax.annotate("", xy=(gx, y0 + 0.04 * h), xytext=(gx, y0 + 0.2 * h),
                arrowprops={"arrowstyle": "-|>", "color": "0.4", "linewidth": 1})
    ax.text(gx - 0.025 * w, y0 + 0.12 * h, "g", ha="right", va="center", fontsize=7, color="0.4")


# --- transition graph --------------------------------------------------------------------

LABEL_SPOTS = sorted(np.arange(0.12, 0.881, 0.04), key=lambda t: abs(t - 0.5))   # along an arc, middle first
UNITS_PER_INCH = 1.85                   # graph units per inch of the figure: fixes the labels' size relative to the nodes
GRAPH_MIN_WIDTH = 10.8                  # inches


def _overlap(a: Bbox, b: Bbox) -> float:
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return w * h if w > 0 and h > 0 else 0.0


def graph_figure(nodes: list[GraphNode], arcs: list[GraphArc], title: str, note: str) -> tuple[Figure, list]:
    """The nodes as small drawings in circles, named underneath (a green ring and a star:
    a homing plan reaches the state), the arcs coloured by direction with their openings;
    labels are put along their arc where they overlap no other label, node or name.
    Returns the figure and the arc labels (Text), whose boxes tests check."""
    pts = np.vstack([n.centre for n in nodes] + [a.path for a in arcs])
    lo = pts.min(axis=0) - np.array([3.0, 1.8]) * NODE_RADIUS   # room for the loops' labels
    hi = pts.max(axis=0) + np.array([3.0, 1.6]) * NODE_RADIUS
    widen = max(0.0, GRAPH_MIN_WIDTH * UNITS_PER_INCH - (hi[0] - lo[0]))   # room for the title, note, legend
    lo[0], hi[0] = lo[0] - 0.5 * widen, hi[0] + 0.5 * widen
    width, graph_h = (hi - lo) / UNITS_PER_INCH
    top, bottom = 0.75, 0.55                    # inches for the title and note, and the legend
    fig = Figure(figsize=(width, graph_h + top + bottom), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    height = fig.get_figheight()
    ax = fig.add_axes((0.0, bottom / height, 1.0, graph_h / height))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.axis("off")
    fig.text(0.5, 1.0 - 0.12 / height, title, ha="center", va="top", fontsize=12)
    fig.text(0.5, 1.0 - 0.42 / height, note, ha="center", va="top", fontsize=8.5, color="0.25")
    colours = state_colours(len(nodes))
    names = []
    for n in nodes:
        planned = n.plan_steps is not None
        ax.add_patch(Circle(tuple(n.centre), NODE_RADIUS, facecolor="white", edgecolor=GOAL_COLOUR if planned else "0.6",
                            linewidth=3.0 if planned else 1.0, zorder=3))
        draw_palms(ax, n.palms, width=2.0, zorder=4)
        draw_state(ax, n.drawing, colours[n.state], scale=0.75, zorder=5)
        names.append(ax.text(n.centre[0], n.centre[1] - 1.04 * NODE_RADIUS,
                             n.name + (" leaning" if n.drawing.leaning else "")
                             + (f" \u2605{n.plan_steps}" if planned else ""), ha="center", va="top",
                             fontsize=8.5, fontweight="bold", color=GOAL_COLOUR if planned else "black", zorder=6,
                             bbox={"boxstyle": "square,pad=0.1", "facecolor": "white", "edgecolor": "none"}))
    for a in arcs:
        ax.add_patch(FancyArrowPatch(path=MplPath(a.path), arrowstyle="-|>,head_length=5,head_width=2.5",
                                     color=DIRECTION_COLOURS[a.direction], linewidth=1.1, zorder=2,
                                     shrinkA=0, shrinkB=0))
    canvas.draw()
    renderer = canvas.get_renderer()
    blocked = [Bbox.from_extents(*ax.transData.transform(n.centre - NODE_RADIUS),
                                 *ax.transData.transform(n.centre + NODE_RADIUS)) for n in nodes]
    blocked += [t.get_window_extent(renderer) for t in names]
    frame, far = ax.bbox, 1e5                   # labels stay inside the graph's part of the figure
    blocked += [Bbox.from_extents(frame.x0 - far, frame.y0 - far, frame.x0, frame.y1 + far),
                Bbox.from_extents(frame.x1, frame.y0 - far, frame.x1 + far, frame.y1 + far),
                Bbox.from_extents(frame.x0 - far, frame.y0 - far, frame.x1 + far, frame.y0),
                Bbox.from_extents(frame.x0 - far, frame.y1, frame.x1 + far, frame.y1 + far)]
    texts = []
    for a in sorted(arcs, key=lambda a: len(a.path)):
        text = ax.text(0, 0, "\n".join(_arc_label(a)), ha="center", va="center", fontsize=7,
                       color=DIRECTION_COLOURS[a.direction], zorder=7, linespacing=1.05,
                       bbox={"boxstyle": "square,pad=0.12", "facecolor": "white", "edgecolor": "none", "alpha": 0.9})
        blocked.append(_place_label(text, a.path, ax, renderer, blocked))
        texts.append(text)
    fig.legend(handles=[Line2D([], [], color=DIRECTION_COLOURS["cw"], label="cw tilt: starts with the left palm horizontal"),
                        Line2D([], [], color=DIRECTION_COLOURS["ccw"], label="ccw tilt: starts with the right palm horizontal"),
                        Patch(facecolor="white", edgecolor=GOAL_COLOUR, linewidth=2.5,
                              label="\u2605n: a homing plan of n steps ends in this state")],
               loc="lower center", ncol=3, fontsize=8.5, frameon=False)
    return fig, texts


def _place_label(text, path: np.ndarray, ax, renderer, blocked: list[Bbox]) -> Bbox:
    """Put `text` on the first spot along `path` (middle first), on the path or beside it,
    whose box overlaps none of `blocked`; else on the spot of least overlap. Returns its box."""
    screen = ax.transData.transform(path)
    best = None
    for t in LABEL_SPOTS:
        i = int(round(t * (len(path) - 1)))
        j = min(i + 1, len(path) - 1)
        tangent = screen[j] - screen[max(i - 1, 0)]
        normal = np.array([-tangent[1], tangent[0]]) / (np.linalg.norm(tangent) + 1e-12)
        text.set_position(tuple(path[i]))
        box = text.get_window_extent(renderer).padded(1.5)
        reach = 0.5 * (abs(normal[0]) * box.width + abs(normal[1]) * box.height) + 1.0
        for side in (0.0, 1.0, -1.0):
            moved = box.translated(*(side * reach * normal))
            cost = sum(_overlap(moved, b) for b in blocked)
            if best is None or cost < best[0]:
                best = (cost, side * reach * normal, i, moved)
            if cost == 0:
                break
        if cast(tuple, best)[0] == 0:     # (best is set: the first side tried sets it)
            break
    _, shift, i, box = cast(tuple, best)
    anchor = ax.transData.inverted().transform(screen[i] + shift)
    text.set_position(tuple(anchor))
    return box


def _arc_label(a: GraphArc) -> list[str]:
    lines = interval_text(a.intervals)
    return [f"{a.direction} {lines[0]}\u00b0"] + lines[1:]


# --- equivalence regions -----------------------------------------------------------------

def regions_figure(bands: list[RegionBand], part: Part, tilts: list[tuple[str, float, float, float]],
                   start: tuple[float, float], mu: float, title: str) -> Figure:
    """One panel per state, palms in rows: the equivalence region (frictionless) filled, the
    region held with friction mu behind it, the valid poses' limits, the library's tilts as
    vertical lines (phi_deg, from beta_deg to beta_deg: a full tilt sweeps the whole range
    at its opening, a half tilt starts at the start pose) and the start pose."""
    m = part.edge_count
    fig = Figure(figsize=(2.5 * m + 0.8, 5.3), dpi=DPI)
    FigureCanvasAgg(fig)
    fig.suptitle(title, fontsize=11)
    axes = fig.subplots(2, m, sharex=True, sharey=True, squeeze=False)
    fig.subplots_adjust(left=0.6 / (2.5 * m + 0.8), right=0.99, bottom=0.2, top=0.83, wspace=0.08, hspace=0.3)
    colours = state_colours(2 * m)
    normals = part.normal_deg
    for band in bands:
        ax = axes[band.state // m][band.state % m]
        phi = np.degrees(band.phi)
        h = np.degrees([half_span(p) for p in band.phi])
        ax.fill_between(phi, -h, h, color="0.94", linewidth=0)
        ax.plot(phi, h, color="0.5", linewidth=0.8)
        ax.plot(phi, -h, color="0.5", linewidth=0.8)
        colour = colours[band.state]
        if mu > 0:
            ax.fill_between(phi, np.degrees(band.held_lo), np.degrees(band.held_hi),
                            where=~np.isnan(band.held_lo), color=colour, alpha=0.3, linewidth=0)
        ax.fill_between(phi, np.degrees(band.lo), np.degrees(band.hi), where=~np.isnan(band.lo),
                        color=colour, alpha=0.85, linewidth=0)
        for direction, p, b0, b1 in tilts:
            ax.plot([p, p], [b0, b1], color=DIRECTION_COLOURS[direction], linewidth=0.6, alpha=0.6,
                    linestyle="-" if direction == "cw" else (0, (2, 1.5)))
        ax.plot(*start, marker="x", color="black", markersize=5)
        edge, palm = band.state % m, band.state // m
        ax.set_title(f"{edge}:{PALM_NAMES[palm]}  (normal {normals[edge]:.0f}\u00b0)", fontsize=8.5)
        ax.tick_params(labelsize=7)
    for ax in axes[1]:
        ax.set_xlabel("opening phi (deg)", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("tilt beta (deg)", fontsize=8)
    handles = [Patch(color="0.5", alpha=0.85, label="equivalence region (frictionless)"),
               Line2D([], [], color=DIRECTION_COLOURS["cw"], linewidth=1, label="cw tilts of the library"),
               Line2D([], [], color=DIRECTION_COLOURS["ccw"], linewidth=1, linestyle=(0, (2, 1.5)),
                      label="ccw tilts of the library"),
               Line2D([], [], marker="x", color="black", linestyle="none", label="start pose")]
    if mu > 0:
        handles.insert(1, Patch(color="0.5", alpha=0.3, label=f"held with friction up to {mu:g}"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles) if m >= 5 else 3, fontsize=8, frameon=False)
    return fig


# --- from the planner to files -----------------------------------------------------------

def _friction_text(planner) -> str:
    f = planner.settings.friction
    return "frictionless" if f.frictionless else f"friction {f.mu_min:g}\u2013{f.mu_max:g}"


def _state_names(part: Part, states) -> str:
    m = part.edge_count
    return ", ".join(f"{q % m}:{PALM_NAMES[q // m]}" for q in states)


def plan_picture(planner, plan, path: str | os.PathLike) -> None:
    """The storyboard of `plan` (a Plan of `planner`); a plan with no steps shows the
    initial belief and the reason."""
    part = plan.part
    goal = _state_names(part, plan.goal_class or [plan.goal])
    panels = plan_panels(plan, planner.mechanics)
    if plan.steps is None:
        title = f"{part.name}: no homing plan to {goal} ({_friction_text(planner)})"
        note = plan.reason or ""
    else:
        title = f"{part.name}: homing plan to {goal} in {len(plan.steps)} steps ({_friction_text(planner)})"
        note = ("each panel: the device at the end of the step, drawn to scale, with every state the part "
                "may be in (resting edge thick, dot: centre of mass)")
    save_figure(plan_figure(panels, part, title, note), path)


def graph_picture(planner, plans, path: str | os.PathLike) -> None:
    """The single-state transition graph of the planner's motion library; `plans` (one per
    goal state) mark the states a homing plan reaches."""
    part = planner.part
    steps = {p.goal: len(p.steps) for p in plans if p.steps is not None}
    phi = planner.settings.limits.start[0]
    nodes, arcs = graph_layout(transition_graph(planner.library), planner.mechanics, planner.settings.limits, steps)
    model = planner.model
    title = (f"{part.name}: transition graph of full tilts at openings {model['phi_min_deg']:g}\u2013"
             f"{model['phi_max_deg']:g}\u00b0 ({_friction_text(planner)})")
    note = (f"node: the state at rest, with its palm horizontal at phi {_deg(phi)}\u00b0 where it can; arc: a tilt "
            f"that may take the part from state to state, with the openings phi (deg) at which it does")
    save_figure(graph_figure(nodes, arcs, title, note)[0], path)


REGION_STEP = math.radians(0.25)


def regions_picture(planner, path: str | os.PathLike) -> None:
    """Every state's equivalence region in (phi, beta) with the motion library's tilts."""
    part = planner.part
    limits, friction = planner.settings.limits, planner.settings.friction
    phis = np.linspace(limits.phi_min, limits.phi_max,
                       max(2, math.ceil((limits.phi_max - limits.phi_min) / REGION_STEP) + 1))
    bands = region_bands(planner.mechanics, phis, friction.mu_max)
    # (four each: a direction, then phi and the two betas in numpy floats)
    tilts = cast(list[tuple[str, float, float, float]],
                 [(d, *np.degrees(v)) for d, *v in tilt_segments(planner.library)])
    start = (math.degrees(limits.start[0]), math.degrees(limits.start[1]))
    title = f"{part.name}: equivalence regions in the (phi, beta) plane ({_friction_text(planner)})"
    save_figure(regions_figure(bands, part, tilts, start, friction.mu_max, title), path)
