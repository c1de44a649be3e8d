"""Build src/palm_interfaces into the project's venv with plain CMake, so that the generated
Python modules import from .venv with no sourcing and no environment variables.

    .venv/bin/python tools/build_interfaces.py            (make setup runs it when needed)

How the ROS 2 wheels from PyPI build an interface package is in ../shared/notes/ros-from-pip.md:
the wheels' CMake exports name the include directories of the machine they were built on
(/opt/python/...), which are pointed here at this interpreter's and numpy's; AMENT_PREFIX_PATH
and CMAKE_PREFIX_PATH must name the venv while building. Each build starts from a clean build
directory (.venv/build/palm_interfaces); files the previous build installed and this one does not
are removed. Exit status 0 when the package is installed and imports, 1 with one clear line (and
the end of the build log) otherwise.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "src" / "palm_interfaces"
PREFIX = Path(sys.prefix)
BUILD = PREFIX / "build" / "palm_interfaces"
LOG = PREFIX / "build" / "palm_interfaces.log"
CHECK = ("from rclpy.type_support import check_for_type_support as check\n"
         "from palm_interfaces.msg import Belief, PalmState, PlanStep\n"
         "from palm_interfaces.srv import PlanHoming, ResetPart\n"
         "from palm_interfaces.action import ExecutePlan\n"
         "for t in (Belief, PalmState, PlanStep, PlanHoming, ResetPart, ExecutePlan):\n"
         "    check(t)\n")


class BuildError(Exception):
    """One line for the person running `make setup`."""


def check_tools() -> None:
    if PREFIX == Path(sys.base_prefix):
        raise BuildError("run this with the project venv's python (.venv/bin/python), not the system one")
    if not (PREFIX / "bin" / "cmake").exists():
        raise BuildError(f"no cmake in {PREFIX}/bin: install requirements-ros.txt first (make setup)")
    for names, what in ((("cc", "gcc"), "C compiler"), (("c++", "g++"), "C++ compiler")):
        if not any(shutil.which(n) for n in names):
            raise BuildError(f"no {what} ({'/'.join(names)}) on PATH: install one "
                             "(Debian: apt-get install build-essential)")
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        raise BuildError(f"no Python.h in {include}: install this Python's development headers "
                         "(Debian: apt-get install python3-dev)")


def fix_include_dirs() -> int:
    """Point the python and numpy include directories in the ROS wheels' generator_py exports
    at this interpreter's and numpy's; idempotent. Returns how many files changed."""
    import numpy

    python_inc = sysconfig.get_paths()["include"]
    numpy_inc = numpy.get_include()

    def fix(entry: str) -> str:
        if re.search(r"/include/python3\.\d+$", entry):
            return python_inc
        if re.search(r"/numpy/(_core/|core/)?include$", entry):
            return numpy_inc
        return entry

    def fix_line(m: re.Match) -> str:
        return m.group(1) + ";".join(fix(e) for e in m.group(2).split(";")) + '"'

    changed = 0
    for f in sorted((PREFIX / "share").glob("*/cmake/*__rosidl_generator_pyExport.cmake")):
        text = f.read_text()
        new = re.sub(r'(INTERFACE_INCLUDE_DIRECTORIES ")([^"]*)"', fix_line, text)
        if new != text:
            f.write_text(new)
            changed += 1
    return changed


def run(cmd: list[str], env: dict[str, str], what: str) -> None:
    with LOG.open("a") as log:
        log.write(f"$ {' '.join(cmd)}\n")
        log.flush()
        rc = subprocess.call(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    if rc != 0:
        tail = LOG.read_text().splitlines()[-25:]
        sys.stderr.write("\n".join(tail) + "\n")
        raise BuildError(f"{what} failed (exit {rc}); the full log is {LOG}")


def build_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "COLCON_PREFIX_PATH")}
    env.update(AMENT_PREFIX_PATH=str(PREFIX), CMAKE_PREFIX_PATH=str(PREFIX),
               PATH=f"{PREFIX / 'bin'}{os.pathsep}{env.get('PATH', '')}",
               CMAKE_BUILD_PARALLEL_LEVEL=str(os.cpu_count() or 1))
    return env


def installed(manifest: Path) -> set[Path]:
    return {Path(line) for line in manifest.read_text().splitlines() if line} if manifest.is_file() else set()


def build() -> None:
    check_tools()
    fixed = fix_include_dirs()
    if fixed:
        print(f"build_interfaces: include directories fixed in {fixed} CMake exports of the ROS wheels")
    previous = installed(BUILD / "install_manifest.txt")
    shutil.rmtree(BUILD, ignore_errors=True)
    BUILD.mkdir(parents=True)
    LOG.write_text("")
    env = build_env()
    cmake = str(PREFIX / "bin" / "cmake")
    run([cmake, "-S", str(SOURCE), "-B", str(BUILD), f"-DCMAKE_INSTALL_PREFIX={PREFIX}",
         f"-DCMAKE_PREFIX_PATH={PREFIX}", f"-DPython3_EXECUTABLE={PREFIX / 'bin' / 'python'}",
         "-DBUILD_TESTING=OFF"], env, "cmake configure")
    run([cmake, "--build", str(BUILD)], env, "cmake build")
    run([cmake, "--install", str(BUILD)], env, "cmake install")
    for stale in sorted(previous - installed(BUILD / "install_manifest.txt")):
        stale.unlink(missing_ok=True)
    # a fresh interpreter, as a user would start one (the ROS wheels' bootstrap sets its library path)
    fresh = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    check = subprocess.run([str(PREFIX / "bin" / "python"), "-c", CHECK], env=fresh, cwd="/",
                           capture_output=True, text=True)
    if check.returncode != 0:
        lines = check.stderr.strip().splitlines() or ["(no output)"]
        raise BuildError(f"palm_interfaces was installed but does not import: {lines[-1]}")


def main() -> int:
    try:
        build()
    except BuildError as e:
        print(f"build_interfaces: {e}", file=sys.stderr)
        return 1
    print(f"build_interfaces: palm_interfaces built and installed into {PREFIX}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
