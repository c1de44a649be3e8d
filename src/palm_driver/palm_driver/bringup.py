"""`palm-bringup`: the node suite as processes (the ros2 launch tool is not on PyPI).

    palm-bringup [--part PART.yaml] [--mu X] [--sim-time-scale K] [--no-sim] [--config DIR]

Starts the planner, driver and (unless --no-sim, for real hardware) simulator nodes, each with
its config file (--ros-args --params-file), prints their output prefixed with the node's name,
and runs until Ctrl-C or SIGTERM, which it forwards as SIGINT; then waits for them (killing one
that does not exit within 10 s) and exits 0. When a node exits by itself the others are stopped
and the status is 1; bad flags or files: 2, before anything starts.
"""
from __future__ import annotations

import argparse
import ctypes
import math
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import IO, cast

from palm_planner.config import find_config_dir
from palm_planner.errors import OneLineParser, PalmInputError
from palm_planner.part_io import load_part

STOP_TIMEOUT_S = 10.0


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="palm-bringup", description="Start the two-palm orienter's ROS 2 nodes.")
    p.add_argument("--part", help="the simulated part (default: config/parts/pentagon.yaml)")
    p.add_argument("--mu", type=float, help="friction in the simulator (default: config/sim.yaml)")
    p.add_argument("--sim-time-scale", type=float, help="simulated seconds per wall second (default: config/sim.yaml)")
    p.add_argument("--no-sim", action="store_true", help="no simulator: the hardware publishes /joint_states")
    p.add_argument("--config", help="directory of the config files (default: ./config or the repository's)")
    return p


def node_commands(args: argparse.Namespace) -> dict[str, list[str]]:
    """Each node's command line (python -m: the same in a venv and in a colcon install)."""
    config = Path(args.config) if args.config else find_config_dir()
    if config is None or not (config / "device.yaml").is_file():
        raise PalmInputError("no config directory with device.yaml (give --config DIR)")
    config = config.resolve()
    if args.mu is not None and not (math.isfinite(args.mu) and args.mu >= 0):
        raise PalmInputError(f"--mu must be a finite number >= 0, got {args.mu}")
    if args.sim_time_scale is not None and not (math.isfinite(args.sim_time_scale) and args.sim_time_scale > 0):
        raise PalmInputError(f"--sim-time-scale must be positive, got {args.sim_time_scale}")
    if args.no_sim and (args.part or args.mu is not None or args.sim_time_scale is not None):
        raise PalmInputError("--part, --mu and --sim-time-scale are simulator settings: not with --no-sim")

    def node(module: str, params: str, *extra: str) -> list[str]:
        return [sys.executable, "-m", module, "--ros-args", "--params-file", str(config / params),
                "-p", f"config_dir:={config}", *extra]

    cmds = {"planner": node("palm_planner.planner_node", "planner.yaml")}
    if args.no_sim:
        cmds["driver"] = node("palm_driver.driver_node", "driver.yaml")
        return cmds
    part = Path(args.part) if args.part else config / "parts" / "pentagon.yaml"
    load_part(part)   # bad part file: exit 2 here, not in the simulator
    sim = ["-p", f"part_file:={part.resolve()}"]
    if args.mu is not None:
        sim += ["-p", f"mu:={float(args.mu)!r}"]
    if args.sim_time_scale is not None:
        sim += ["-p", f"time_scale:={float(args.sim_time_scale)!r}"]
    cmds["driver"] = node("palm_driver.driver_node", "driver.yaml", "-p", "use_sim_time:=true")
    cmds["sim"] = node("palm_sim.sim_node", "sim.yaml", *sim)
    return cmds


def _relay(name: str, proc: subprocess.Popen, lock: threading.Lock) -> None:
    for line in cast(IO[str], proc.stdout):     # (started with stdout=PIPE, in text mode)
        with lock:
            sys.stdout.write(f"[{name}] {line}")
            sys.stdout.flush()


def _die_with_parent() -> None:
    """In the child: SIGTERM when palm-bringup dies, even by SIGKILL (Linux prctl
    PR_SET_PDEATHSIG), so no node outlives it and lingers in its ROS domain."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)   # 1: PR_SET_PDEATHSIG


def run(cmds: dict[str, list[str]]) -> int:
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    lock = threading.Lock()
    procs: dict[str, subprocess.Popen] = {}
    relays = []
    for name, cmd in cmds.items():   # all started before any relay thread: preexec_fn wants no threads
        # own session: a terminal's Ctrl-C reaches the nodes once, from here
        procs[name] = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                       stdin=subprocess.DEVNULL, start_new_session=True, bufsize=1,
                                       preexec_fn=_die_with_parent)
    for name, proc in procs.items():
        t = threading.Thread(target=_relay, args=(name, proc, lock), daemon=True)
        t.start()
        relays.append(t)
    died = None
    while not stop.wait(0.2):
        died = next((n for n, p in procs.items() if p.poll() is not None), None)
        if died:
            with lock:
                print(f"palm-bringup: {died} exited with status {procs[died].returncode}; stopping the others",
                      flush=True)
            break
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    status = 0
    for name, p in procs.items():
        try:
            rc = p.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            p.kill()
            rc = p.wait()
            with lock:
                print(f"palm-bringup: {name} did not stop within {STOP_TIMEOUT_S:g} s: killed", flush=True)
        if rc != 0 and name != died:
            status = 1
    for t in relays:
        t.join(timeout=2.0)
    return 1 if died else status


def main(argv: list[str] | None = None) -> int:
    try:
        cmds = node_commands(build_parser().parse_args(argv))
    except PalmInputError as e:
        print(f"palm-bringup: {e}", file=sys.stderr)
        return 2
    return run(cmds)


if __name__ == "__main__":
    sys.exit(main())
