"""The gate world's planner tables, sized before they exist (model §2, bounded work).

Pure functions of a scenario's numbers: the scenario module refuses a file
whose tables would not fit (:func:`pacs.gate.scenario.check_memory`) before
anything of the planner is allocated.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from pacs.core.geometry import Point, dist, lattice_in_triangle

__all__ = [
    "EDGE_BYTES",
    "LATTICE_CELL_BYTES",
    "LAYOUT_BYTES",
    "NODE_BYTES",
    "MemoryEstimate",
    "lattice_cells",
    "table_sizes",
]

#: Bytes per cell of the lattice bounding box (index grids, points, cross products).
LATTICE_CELL_BYTES = 128
#: Bytes per element of the per-point bin-edge table (with its temporaries).
EDGE_BYTES = 128
#: Bytes per element of a registered one-step search layout (the layout, its
#: copy in the concatenated tables and the copy made when those are rebuilt).
LAYOUT_BYTES = 120
#: Bytes per AND-OR tree node of a planner (its columns and their regrowth copy).
NODE_BYTES = 208


@dataclass(frozen=True, slots=True)
class MemoryEstimate:
    """Upper bounds on the planner's static tables for a scenario.

    Attributes:
        lattice_cells: cells of the lattice bounding box examined.
        points: observation points.
        edge_elements: elements of the bin-edge table (``Σ_z n_z + 1``).
        layout_elements: elements of every layout the planner may build (one
            per position it may plan from: the start and every point), each
            bounded by the successors the re-observation rule allows.
        tree_nodes: nodes of the plan tree from the start after one iteration, if
            no candidate is pruned.
        min_error: smallest non-zero error ``e(z)`` at a point (cm; ``inf`` if none).
        max_error: largest error ``e(z)`` at a point (cm).
        total: bytes of all of these together.
    """

    lattice_cells: float
    points: int
    edge_elements: float
    layout_elements: float
    tree_nodes: float
    min_error: float
    max_error: float
    total: float


@functools.lru_cache(maxsize=64)
def table_sizes(
    start: Point, gate: Point, entrance: Point, k: float, h: float, delta: float, gamma: float
) -> tuple[int, float, float, float, float, float]:
    """Points, edge elements, layout elements, tree nodes, smallest non-zero and largest error."""
    pts = lattice_in_triangle(start, gate, entrance, h)
    pts = np.concatenate([pts, [gate, entrance]])
    d2 = np.sum(np.square(pts - np.asarray(gate)), axis=1)
    with np.errstate(over="ignore", invalid="ignore"):
        e = k * d2
        e[d2 <= 1e-18] = 0.0  # the gate itself (within 1e-9 cm)
        n_el = np.where(e > 0.0, np.maximum(1.0, np.ceil(2.0 * e / delta - 1e-9)) + 1.0, 1.0)
    positive = e[e > 0.0]
    min_error = float(positive.min()) if positive.size else math.inf
    max_error = float(positive.max()) if positive.size else 0.0
    # Successors z of a position x satisfy e(z) ≤ γ·e(x) + 1e-12 (or z = G).
    order = np.argsort(e, kind="stable")
    e_sorted = e[order]
    cum = np.cumsum(n_el[order])
    e_start = k * dist(start, gate) ** 2
    positions = np.append(e, e_start)
    with np.errstate(over="ignore", invalid="ignore"):
        reach = np.searchsorted(e_sorted, gamma * positions + 1e-12, side="right")
    per_position = np.where(reach > 0, cum[np.maximum(reach - 1, 0)], 0.0) + 1.0
    # The plan tree from the start after its first iteration: every successor z of the
    # start contributes its bins, and each of those at most the most bins of z's successors.
    bins = n_el - 1.0
    most = np.maximum.accumulate(bins[order])
    most_after = np.where(reach[:-1] > 0, most[np.maximum(reach[:-1] - 1, 0)], 0.0)
    first = e <= gamma * e_start + 1e-12
    with np.errstate(over="ignore", invalid="ignore"):
        tree = float(np.sum(bins[first]) + np.sum(bins[first] * most_after[first]))
    return (
        len(pts),
        float(n_el.sum()),
        float(per_position.sum()),
        tree,
        min_error,
        max_error,
    )


def lattice_cells(start: Point, gate: Point, entrance: Point, h: float) -> float:
    """Cells of the bounding box :func:`lattice_in_triangle` examines (no allocation)."""
    xs = (start[0], gate[0], entrance[0])
    ys = (start[1], gate[1], entrance[1])
    nx = math.ceil(max(xs) / h) - math.floor(min(xs) / h) + 3
    ny = math.ceil(max(ys) / h) - math.floor(min(ys) / h) + 3
    return float(nx) * float(ny)
