"""Sets of states as Python ints (bit q for state q): beliefs in the search, end states of
opening changes."""
from __future__ import annotations

from typing import Iterable


def bits(mask: int) -> list[int]:
    """The states of a set, in increasing order."""
    out = []
    while mask:
        low = mask & -mask
        out.append(low.bit_length() - 1)
        mask ^= low
    return out


def mask_of(states: Iterable[int]) -> int:
    m = 0
    for q in states:
        m |= 1 << q
    return m
