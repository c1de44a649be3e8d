"""What every benchmark script writes into docs/benchmarks.md: its own "## " section, replaced in
place, and a line naming the machine and the code measured."""
from __future__ import annotations

import hashlib
import math
import os
import platform
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def machine_line() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{os.cpu_count()} cores (nproc {len(os.sched_getaffinity(0))}), {cpu}, "
            f"Python {platform.python_version()}, {platform.system()} {platform.release()}")


def speed_probe(repeats: int = 5) -> float:
    """Milliseconds for a fixed pure-Python workload (float arithmetic, a dict, a loop: what the
    planner's event loop is made of), best of `repeats`: the machine's speed at that moment. It
    drifts by up to 2x between hours, and a run that records it at its start and end says how
    steady it was. (It is no exact scale for a run's figures: over 30 alternations with the
    frictionless pentagon's planning their times correlated at 0.3 only.)"""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        kept: dict[int, float] = {}
        s = 0.0
        for i in range(200_000):
            s += math.sin(i * 1e-3) * 0.5
            kept[i & 1023] = s
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def probe_text(start_ms: float, end_ms: float) -> str:
    """The sentence a run's header gives its speed probes (taken at its start and end)."""
    return (f"speed probe (bench_doc.speed_probe, a fixed pure-Python workload, best of 5) {start_ms:.1f} ms "
            f"at the start, {end_ms:.1f} ms at the end (the machine's speed drifts, within a run and between "
            "runs: the same code's figures differ by up to 2x between runs)")


def code_version(sources: str = "src") -> str:
    """The commit measured, and which files under `sources` had uncommitted changes."""
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], text=True,
                              capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", sources],
                               text=True, capture_output=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "code version unknown (no git)"
    files = sorted({line[3:].rsplit("/", 1)[-1] for line in dirty.splitlines()})
    return f"commit {head}" + (f" plus uncommitted changes to {', '.join(files)}" if files else "")


def write_section(text: str, path: Path, section: str) -> None:
    """Replace the section headed `section` (up to the next "## " heading), or add it at the end;
    "### " subsections that others added to it and `text` does not contain are kept, after it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists():
        path.write_text("# Benchmarks\n\n" + text.rstrip("\n") + "\n")
        return
    doc = path.read_text()
    start = doc.find(section)
    if start < 0:
        path.write_text(doc.rstrip("\n") + "\n\n" + text.rstrip("\n") + "\n")
        return
    nxt = doc.find("\n## ", start + len(section))
    end = len(doc) if nxt < 0 else nxt + 1
    ours = {line for line in text.splitlines() if line.startswith("### ")}
    kept, keep = [], False
    for line in doc[start:end].splitlines():
        if line.startswith("### "):
            keep = line not in ours
        if keep:
            kept.append(line)
    body = text.rstrip("\n") + "\n" + ("\n" + "\n".join(kept).rstrip("\n") + "\n" if kept else "")
    rest = doc[end:]
    path.write_text(doc[:start] + body + ("\n" + rest if rest else ""))


def print_and_write(text: str, path: Path, section: str, write: bool) -> bool:
    """What a benchmark does with its section: print it, and write it into `path` (write_section)
    unless told not to (`--no-write`); whether it was written."""
    print(text)
    if write:
        write_section(text, path, section)
    return write


def planner_version(sources: Path) -> str:
    """The planner a study ran: where its sources were imported from and their hash, the commit
    of the checkout they are in (dirty: with uncommitted changes) and the machine's load."""
    h = hashlib.sha256()
    for f in sorted(sources.glob("*.py")):
        h.update(f.read_bytes())
    try:
        commit = subprocess.run(["git", "-C", str(sources), "describe", "--always", "--dirty", "--abbrev=12"],
                                capture_output=True, text=True, timeout=10).stdout.strip() or "unknown"
    except OSError:
        commit = "unknown"
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    return (f"commit {commit}, planner sources {sources} (sha256 {h.hexdigest()[:12]}); "
            f"load average at the end {load}")
