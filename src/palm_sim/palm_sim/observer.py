"""What an observer of the device would report: the state (edge, palm) the part rests in, or
'moving', 'wedged' or 'fell'.

Read from the geometry of the pose rather than from pymunk's contact list, so the answer does not
depend on the solver's contact caching: a hull vertex touches a palm when it lies within
`contact_tol` of the palm's surface and within its length; edge i lies flush on a palm when its
outward normal, turned by the part's orientation, opposes the palm's inward normal within
`flush_tol_deg` and the edge touches that palm. A leaning part (standing on a vertex on one palm,
an edge flush on the other) is the state of the flush edge, as the contract says.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

from palm_sim.world import PALMS, PalmWorld

KINDS = ("state", "moving", "wedged", "fell")


@dataclass(frozen=True)
class Observation:
    """`kind` is 'state' (then edge, palm and normal_deg are set), 'moving', 'wedged' (at rest on
    two vertices, flush on no palm) or 'fell'."""

    kind: str
    edge: int | None = None
    palm: str | None = None
    normal_deg: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS or (self.kind == "state") != (self.edge is not None):
            raise ValueError(f"bad observation {self.kind!r} edge={self.edge}")

    @property
    def key(self) -> tuple[int, str] | None:
        """(edge, palm) for a state, else None."""
        # (a state has both: __post_init__ checks its edge, and `observe`, which makes the states, sets its palm)
        return cast("tuple[int, str]", (self.edge, self.palm)) if self.kind == "state" else None

    def as_state(self) -> dict | None:
        """The contract's state object {"edge", "palm", "normal_deg"}, or None."""
        if self.kind != "state":
            return None
        return {"edge": self.edge, "palm": self.palm, "normal_deg": self.normal_deg}

    def __str__(self) -> str:
        return f"{self.edge}:{self.palm}" if self.kind == "state" else self.kind


def flush_edges(world: PalmWorld) -> list[tuple[int, str]]:
    """Every (edge, palm) lying flush right now, whether or not the part is at rest."""
    part, sim = world.part, world.sim
    hull = world.hull_world() / world.unit
    length = world.device.palm_length / world.unit
    theta = world.part_pose[2]
    m = part.edge_count
    tol_angle = math.radians(sim.flush_tol_deg)
    out = []
    for palm in PALMS:
        d, n = world.palm_frame(palm)
        dist = hull @ n
        along = hull @ d
        palm_normal = math.atan2(-n[1], -n[0])
        for i in range(m):
            j = (i + 1) % m
            err = (part.normals[i] + theta - palm_normal + math.pi) % (2 * math.pi) - math.pi
            if abs(err) > tol_angle or min(dist[i], dist[j]) > sim.contact_tol:
                continue
            if max(along[i], along[j]) >= -sim.contact_tol and min(along[i], along[j]) <= length + sim.contact_tol:
                out.append((i, palm))
    return out


def observe(world: PalmWorld) -> Observation:
    """Classify the part's situation now. At rest means the instantaneous speeds are below the
    rest thresholds; the executor adds the dwell that makes it a settled rest."""
    if world.off_palms():
        return Observation("fell")
    if not world.at_rest():
        return Observation("moving")
    flush = flush_edges(world)
    if not flush:
        return Observation("wedged")
    elevation = dict(zip(PALMS, world.elevations))
    # flush on both palms (e.g. a rectangle nested in the V): the palm nearer horizontal, left on a tie
    edge, palm = min(flush, key=lambda s: (round(elevation[s[1]], 9), PALMS.index(s[1])))
    return Observation("state", edge, palm, float(world.part.normal_deg[edge]))
