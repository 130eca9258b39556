"""The tours of the undecided doors, as a table the compiled search reads (doors spec §4).

:func:`tour_table` lists every tour of the doors of ``U(B)`` by length, then
lexicographically (the order is the tie rule of ``T_tour``); :func:`tour_links`
gives each tour its prefix, so that a tour's cost extends its prefix's.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.jit import njit

__all__ = ["tour_links", "tour_table"]


def tour_table(u: list[int]) -> NDArray[np.int64]:
    """Every tour of the doors ``u``: by length, then lexicographically; ``−1`` pads."""
    rows = [t for n in range(1, len(u) + 1) for t in itertools.permutations(u, n)]
    out = np.full((len(rows), max(1, len(u))), -1, dtype=np.int64)
    for i, t in enumerate(rows):
        out[i, : len(t)] = t
    return out


@njit(cache=True, nogil=True)
def tour_links(tours: Any, pos: Any) -> Any:
    """Per tour of a :func:`tour_table`: its prefix, its last door and its doors' columns.

    Returns ``parent`` (the row of the tour without its last door, −1 for a
    one-door tour), ``last`` (its last door) and ``need`` (bit ``pos[k]`` set
    for each door ``k`` of it). The table lists the tours by length, then
    lexicographically, so one level's prefixes are the rows of the level
    before in order, and one forward scan per level finds them.
    """
    nt, width = tours.shape
    parent = np.full(nt, -1, dtype=np.int64)
    last = np.zeros(nt, dtype=np.int64)
    need = np.zeros(nt, dtype=np.int64)
    first = np.zeros(width + 1, dtype=np.int64)  # first row of each length
    p = -1
    for t in range(nt):
        n = 0
        while n < width and tours[t, n] >= 0:
            need[t] |= 1 << pos[tours[t, n]]
            n += 1
        last[t] = tours[t, n - 1]
        if t == 0 or tours[t - 1, n - 1] < 0 or (n < width and tours[t - 1, n] >= 0):
            first[n] = t  # a new length begins
            p = first[n - 1]
        if n > 1:
            while True:
                same = True
                for j in range(n - 1):
                    if tours[p, j] != tours[t, j]:
                        same = False
                        break
                if same:
                    break
                p += 1
            parent[t] = p
    return parent, last, need
