"""Executing plan steps on the simulated device, as the driver does: each step's waypoints joined
by straight lines in (phi, beta), travelled with the slower joint at its speed limit, then a
settle dwell (the part at rest for settle_time_s, or a timeout) before the state is observed.

`run_trial` is a pure function of plain, picklable inputs with a picklable result, so many
(initial state, mu) cases can run in parallel processes.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from palm_planner.geometry import Part
from palm_sim.config import DeviceParams, SimParams
from palm_sim.observer import Observation, observe
from palm_sim.placement import drop, place
from palm_sim.world import PalmWorld

Waypoints = Sequence[Sequence[float]]   # [[phi_deg, beta_deg], ...]


@dataclass(frozen=True)
class StepOutcome:
    """What was seen after one step: the observation, the simulated time at its end, and whether
    the part settled (at rest for settle_time_s) before the timeout."""

    observed: Observation
    time_s: float
    settled: bool


@dataclass(frozen=True)
class Run:
    """A whole execution: the observation before the first step and one outcome per step run.
    A run stops at a fall, so `steps` can be shorter than the plan."""

    initial: Observation
    steps: tuple[StepOutcome, ...]
    sim_time_s: float

    @property
    def final(self) -> Observation:
        return self.steps[-1].observed if self.steps else self.initial


def run_step(world: PalmWorld, waypoints: Waypoints) -> StepOutcome:
    """Travel a step's waypoints (the first one is normally the current pose) and settle."""
    for phi, beta in waypoints:
        if not world.move_to(float(phi), float(beta)):
            return StepOutcome(Observation("fell"), world.time, False)
    settled = world.settle()
    return StepOutcome(observe(world), world.time, settled)


def execute(world: PalmWorld, steps: Sequence[Waypoints]) -> Run:
    """Run the steps from the world's present situation; stop after a fall."""
    initial = observe(world)
    outcomes: list[StepOutcome] = []
    start = world.time
    for waypoints in steps:
        outcomes.append(run_step(world, waypoints))
        if outcomes[-1].observed.kind == "fell":
            break
    return Run(initial, tuple(outcomes), world.time - start)


def run_trial(part: Part, mu: float, steps: Sequence[Waypoints], start_pose: tuple[float, float],
              initial: tuple[int, str] | None = None, seed: int = 0,
              device: DeviceParams | None = None, sim: SimParams | None = None) -> Run:
    """One trial in a fresh world: the part placed in state `initial` at the start pose (pushed into
    the V) and settled, or, for `initial=None`, dropped with numpy Generator `seed`; then the
    steps. Deterministic for equal inputs."""
    world = PalmWorld(part, mu, device, sim)
    phi, beta = start_pose
    if initial is None:
        drop(world, np.random.default_rng(seed), phi, beta)
    else:
        place(world, initial[0], initial[1], phi, beta)
        world.settle()
    return execute(world, steps)
