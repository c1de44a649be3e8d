"""Sets of states as Python ints (bit q for state q): beliefs in the search, end states of
opening changes."""
from __future__ import annotations

from functools import lru_cache
from typing import Iterable

import numpy as np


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


def unpack_masks(masks: list[int], n: int) -> np.ndarray:
    """(len(masks), n) bool: row i holds the states of masks[i] (each below n), from one
    conversion of all of them instead of one array assignment per mask."""
    width = (n + 7) // 8
    raw = np.frombuffer(b"".join(m.to_bytes(width, "little") for m in masks), dtype=np.uint8)
    return np.unpackbits(raw.reshape(len(masks), width), axis=1, count=n, bitorder="little").astype(bool)


def bitset_words(rows: np.ndarray) -> np.ndarray:
    """(..., n) bool -> (..., W) little-endian uint64: each row as a bitset of W = ceil(n / 64)
    words, state q in bit q % 64 of word q // 64, so a row's bytes read little-endian are its
    mask (int.from_bytes(words.tobytes(), "little")) and sets are united word by word."""
    n = rows.shape[-1]
    packed = np.packbits(rows, axis=-1, bitorder="little")
    words = np.zeros(rows.shape[:-1] + (8 * ((n + 63) // 64),), dtype=np.uint8)
    words[..., :packed.shape[-1]] = packed
    return words.view("<u8")
