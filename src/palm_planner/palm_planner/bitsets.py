"""Sets of states as Python ints (bit q for state q): beliefs in the search, end states of
opening changes."""
from __future__ import annotations

from functools import lru_cache
from typing import Iterable


@lru_cache(maxsize=1 << 16)
def bits(mask: int) -> tuple[int, ...]:
    """The states of a set, in increasing order (kept: the search asks for the same sets
    hundreds of thousands of times)."""
    out = []
    while mask:
        low = mask & -mask
        out.append(low.bit_length() - 1)
        mask ^= low
    return tuple(out)


def mask_of(states: Iterable[int]) -> int:
    m = 0
    for q in states:
        m |= 1 << q
    return m
