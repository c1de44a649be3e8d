"""Makes docs/gallery/ and docs/gallery.md: the pictures of the example parts, drawn by the
project's own commands (`palm-plan --draw/--draw-graph/--draw-regions`, `palm-sim run
--movie`), PNGs reduced to 256 colours to keep the repository small.

    .venv/bin/python docs/make_gallery.py            # from the repository root, after make setup
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
BIN = ROOT / ".venv" / "bin"
OUT = ROOT / "docs" / "gallery"
PAGE = ROOT / "docs" / "gallery.md"


@dataclass(frozen=True)
class Entry:
    """The pictures of one part for one friction range."""

    part: str
    goal: str
    mu_max: float
    regions: bool = False
    movie_seed: int | None = None    # a movie of the plan run from this random drop, at mu_max / 2

    @property
    def stem(self) -> str:
        return f"{self.part}_mu{self.mu_max:g}".replace(".", "")

    @property
    def friction(self) -> str:
        return "frictionless" if self.mu_max == 0 else f"friction 0-{self.mu_max:g}"


ENTRIES = [
    Entry("pentagon", "4:right", 0.0, regions=True),
    Entry("pentagon", "4:right", 0.1, regions=True, movie_seed=3),
    Entry("l_bracket", "0:right", 0.0, regions=True),
    Entry("trapezoid", "1:right", 0.0),
    Entry("right_triangle", "0:right", 0.0),
    Entry("rectangle", "1:right", 0.0),
    Entry("square", "0:right", 0.0),
]


def run(*argv: str) -> None:
    done = subprocess.run([str(a) for a in argv], cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(map(str, argv))}: exit {done.returncode}\n{done.stderr}")


def exact_colours() -> list[tuple[int, int, int]]:
    """The colours the pictures draw lines and single fills in: kept exact when the palette
    is reduced, so two states never come out in one colour."""
    from matplotlib.colors import to_rgb

    from palm_planner import drawing
    states = [*drawing.state_colours(10), *drawing.state_colours(20)]
    named = [*states, *drawing.DIRECTION_COLOURS.values(), drawing.GOAL_COLOUR, drawing.PALM_COLOUR,
             "black", "white", "0.4", "0.5", "0.6", "0.94"]
    rgb = [to_rgb(c) for c in named]
    rgb += [tuple(drawing.FILL_ALPHA * v + 1.0 - drawing.FILL_ALPHA for v in to_rgb(c)) for c in states]
    return sorted({tuple(round(255 * v) for v in c) for c in rgb})


def shrink(png: Path) -> None:
    """256 colours: the line colours exact, the rest (overlapping fills, anti-aliasing) an
    adaptive palette, every pixel to its nearest entry (Pillow's own mapping to a given
    palette is approximate and turns white off-white); the pictures are flat colours and
    thin lines, so nothing visible is lost."""
    fixed = exact_colours()
    with Image.open(png) as im:
        rgb = im.convert("RGB")
    adaptive = rgb.quantize(colors=256 - len(fixed), method=Image.Quantize.MAXCOVERAGE)
    extra = np.array(adaptive.getpalette()[:3 * len(adaptive.getcolors())]).reshape(-1, 3)
    palette = np.vstack([np.array(fixed), extra])
    pixels = np.asarray(rgb).reshape(-1, 3).astype(int)
    colours, which = np.unique(pixels, axis=0, return_inverse=True)
    nearest = np.argmin(((colours[:, None, :] - palette[None, :, :]) ** 2).sum(axis=2), axis=1)
    out = Image.fromarray(nearest[which.ravel()].reshape(rgb.size[1], rgb.size[0]).astype(np.uint8), mode="P")
    out.putpalette(palette.astype(np.uint8).ravel().tolist())
    out.save(png, optimize=True)


def config_dir(tmp: Path) -> Path:
    """The repository's config with a search time budget no machine load can exhaust, so
    the plans drawn are the shortest ones, not the greedy fallback's."""
    d = tmp / "config"
    d.mkdir()
    shutil.copy(ROOT / "config" / "device.yaml", d)
    params = yaml.safe_load((ROOT / "config" / "planner.yaml").read_text())
    params["palm_planner"]["ros__parameters"]["search_time_budget_s"] = 3600.0
    (d / "planner.yaml").write_text(yaml.safe_dump(params))
    return d


def make(entry: Entry, tmp: Path, config: Path) -> list[tuple[str, str]]:
    """Draw one entry's pictures; returns (file name, caption) pairs."""
    plan = tmp / f"{entry.stem}.json"
    names = {"plan": f"{entry.stem}_plan.png", "graph": f"{entry.stem}_graph.png", "regions": f"{entry.stem}_regions.png"}
    argv = [BIN / "palm-plan", f"config/parts/{entry.part}.yaml", "--goal", entry.goal, "--mu-min", "0",
            "--mu-max", f"{entry.mu_max:g}", "--out", plan, "--draw", OUT / names["plan"],
            "--draw-graph", OUT / names["graph"], "--config", config]
    if entry.regions:
        argv += ["--draw-regions", OUT / names["regions"]]
    run(*argv)
    shown = [(names["plan"], f"homing plan to {entry.goal}, {entry.friction}: one panel per step, every "
                             "state of the belief drawn where the mechanics puts it"),
             (names["graph"], f"transition graph, {entry.friction}: each node the state at rest (its palm "
                              "horizontal where it can), arcs with the openings (deg) of the tilts"
                              + ("; with friction a tilt may also leave a state as it is (loops) or lean it on "
                                 "the steep palm, hence the many more arcs" if entry.mu_max > 0 else ""))]
    if entry.regions:
        shown.append((names["regions"], f"equivalence regions in (phi, beta), {entry.friction}, with the "
                                        "tilts of the motion library"))
    for name, _ in shown:
        shrink(OUT / name)
    if entry.movie_seed is not None:
        name = f"{entry.stem}_run.gif"
        mu = f"{entry.mu_max / 2:g}"
        run(BIN / "palm-sim", "run", plan, "--initial", "drop", "--seed", str(entry.movie_seed), "--mu", mu,
            "--movie", OUT / name, "--movie-fps", "6")
        shown.append((name, f"the plan run in the simulator at mu {mu} from a random drop (seed "
                            f"{entry.movie_seed}); dashed: the states the plan predicts at each step's end"))
    return shown


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    lines = ["# Gallery", "",
             "Pictures of the example parts (`config/parts/`), made by `docs/make_gallery.py` with the",
             "project's commands:", "",
             "```",
             "palm-plan PART.yaml --goal EDGE:PALM [--mu-min X --mu-max X] --draw PLAN.png "
             "[--draw-graph GRAPH.png] [--draw-regions REGIONS.png]",
             "palm-plan PART.yaml --draw-graph GRAPH.png      # no --goal needed for the graph and the regions",
             "palm-sim run PLAN.json --initial EDGE:PALM|drop [--mu X] --movie RUN.gif [--movie-fps N]",
             "```", "",
             "Pictures are `.png`, `.svg` or `.pdf`; movies `.gif` (or `.mp4` where ffmpeg is installed).",
             "Frames are the contract's world frame (x right, y up, hinge at the origin). In a plan",
             "picture each panel is the device at the end of a step, drawn to scale (all panels at one",
             "scale), with every state of the belief: outline, resting edge thick, centre of mass as a",
             "dot; a state marked *leaning* stands on a vertex on the horizontal palm with its edge",
             "flush against the steep one (held by friction). Colours follow a state from panel to panel.",
             "The plans are searched without a time limit, so they are the shortest ones.",
             ""]
    with tempfile.TemporaryDirectory() as tmp:
        config = config_dir(Path(tmp))
        for entry in ENTRIES:
            print(f"{entry.part} ({entry.friction})", flush=True)
            lines += [f"## {entry.part}, {entry.friction}", ""]
            for name, caption in make(entry, Path(tmp), config):
                lines += [f"![{entry.part}: {caption}](gallery/{name})", "", f"*{caption}.*", ""]
    PAGE.write_text("\n".join(lines))
    print(f"wrote {PAGE} and {len(list(OUT.iterdir()))} files in {OUT}")


if __name__ == "__main__":
    main()
