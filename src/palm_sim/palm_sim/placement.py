"""Putting the part into the world: in a given state (edge, palm) at a given pose, or dropped from
a random orientation and position above the V.

A placed part touches its palm along the edge and is pushed along that palm into the V until it
touches the other palm (or stops `gap` metres short of that, resting on its palm alone); it starts
motionless and without overlap, so if the state can rest at that pose nothing moves.
"""
from __future__ import annotations

import math

import numpy as np

from palm_planner.errors import PalmInputError
from palm_sim.world import PALMS, PalmWorld, check_pose, palm_angles, palm_vectors


def _rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def place(world: PalmWorld, edge: int, palm: str, phi_deg: float, beta_deg: float, gap: float = 0.0) -> None:
    """Palms at (phi, beta); hull edge `edge` flush on `palm`, `gap` metres (along the palm) away
    from touching the other palm. A large gap can put the part past the palm's free end."""
    part = world.part
    if palm not in PALMS:
        raise PalmInputError(f"palm must be 'left' or 'right', got {palm!r}")
    if not 0 <= edge < part.edge_count:
        raise PalmInputError(f"edge {edge} does not exist: the hull has {part.edge_count} edges")
    if gap < 0:
        raise PalmInputError(f"gap must be >= 0 (a negative gap would push the part into the other palm), got {gap}")
    check_pose(phi_deg, beta_deg)
    angles = dict(zip(PALMS, palm_angles(phi_deg, beta_deg)))
    other = PALMS[1 - PALMS.index(palm)]
    d, n = palm_vectors(palm, angles[palm])
    _, n_other = palm_vectors(other, angles[other])
    theta = math.atan2(-n[1], -n[0]) - float(part.normals[edge])
    w = part.hull_m @ _rotation(theta).T          # hull relative to the part frame's origin
    base = -float(np.dot(n, w[edge])) * n          # origin offset that puts the edge on the palm line
    reach = float(np.dot(d, n_other))              # sin(phi): how fast sliding out clears the other palm
    s_touch = -float(np.min((w + base) @ n_other)) / reach
    origin = base + (s_touch + gap) * d
    world.reset(phi_deg, beta_deg, (float(origin[0]), float(origin[1])), theta)


def drop(world: PalmWorld, rng: np.random.Generator, phi_deg: float, beta_deg: float) -> bool:
    """Release the part, motionless, at a random orientation and a random point of the V where it
    touches neither palm, then let it settle. Returns whether it settled (see PalmWorld.settle)."""
    check_pose(phi_deg, beta_deg)
    part = world.part
    theta = float(rng.uniform(-math.pi, math.pi))
    radius = float(np.max(np.linalg.norm(part.hull_m - part.com_m, axis=1)))   # any orientation
    half = math.radians(phi_deg) / 2
    bisector = np.array([-math.sin(math.radians(beta_deg)), math.cos(math.radians(beta_deg))])
    across = np.array([bisector[1], -bisector[0]])
    # at distance t along the bisector the palms are t*sin(half) away: keep 10 % clear of both
    t = 1.1 * radius / math.sin(half) + float(rng.uniform(0.0, 1.0)) * radius
    room = max(0.0, (t * math.sin(half) - 1.1 * radius) / math.cos(half))
    com = t * bisector + float(rng.uniform(-room, room)) * across
    origin = com - part.com_m @ _rotation(theta).T
    world.reset(phi_deg, beta_deg, (float(origin[0]), float(origin[1])), theta)
    return world.settle()
