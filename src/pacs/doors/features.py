"""Features of an open node for the learned improvement model (doors spec §5).

With ``U = U(B)`` of an open node ``(z, B)``, in :data:`DOORS_FEATURES` order:

1. ``mean_{k∈U} (b_k − a_k)/R_k``;
2. ``1 − Π_{k∈U}(1 − π_k)``;
3. ``mean_{k∈U} e_k(z)/(b_k − a_k)``;
4. ``min_{k∈U} |z G_k| / min_k |S G_k|``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.geometry import dist
from pacs.core.jit import AVAILABLE, njit
from pacs.doors.model import JointBelief, undecided
from pacs.doors.rules import S_BIN
from pacs.doors.scenario import DoorsScenario
from pacs.sensing import Belief

#: The doors world's definitions of the four feature slots.
DOORS_FEATURES: dict[str, str] = {
    "mean_width": "mean over undecided doors of (b_k - a_k) / R_k",
    "p_some_pass": "1 - prod over undecided doors of (1 - pi_k)",
    "mean_error_ratio": "mean over undecided doors of e_k(z) / (b_k - a_k)",
    "door_distance": "min over undecided doors of |z G_k| / min over doors of |S G_k|",
}


@dataclass(frozen=True, slots=True)
class DoorsNodeFeatures:
    """Features of a batch of open nodes: an ``(n, 4)`` array in :data:`DOORS_FEATURES` order."""

    x: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.x)

    def matrix(self) -> NDArray[np.float64]:
        return self.x


def feature_row(s: DoorsScenario, z: tuple[float, float], b: JointBelief) -> list[float]:
    """The four features of the open node ``(z, B)``."""
    u = undecided(b)
    widths, errs, dists = [], [], []
    miss = 1.0
    for k in u:
        x = b[k]
        assert isinstance(x, Belief)
        w = x.b - x.a
        widths.append(w / s.doors[k].prior_range)
        miss *= 1.0 - x.p_pass(s.robot_width)
        errs.append(s.error(k, z) / w)
        dists.append(dist(z, s.doors[k].position))
    base = min(dist(s.start, d.position) for d in s.doors)
    return [sum(widths) / len(u), 1.0 - miss, sum(errs) / len(u), min(dists) / base]


def outcome_features(
    s: DoorsScenario,
    z: tuple[float, float],
    u: list[int],
    state: NDArray[np.int64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
) -> DoorsNodeFeatures:
    """:func:`feature_row` of many open nodes at ``z`` at once, from merged-outcome arrays.

    Row ``g`` is the node whose belief has, for door ``u[i]``, the kernel's state
    ``state[g, i]`` and interval ``[a[g, i], b[g, i]]`` (doors outside ``u`` are
    decided). Every row has at least one undecided door. The floating-point
    operations are :func:`feature_row`'s, in its order (sums and products
    over the undecided doors in door order), so the features are equal to
    the last bit (tested).

    Args:
        s: the scenario.
        z: the nodes' position (cm).
        u: the doors of the kernel's columns, ascending.
        state: ``(n, |u|)`` kernel states (``S_OUT``, ``S_PASS``, ``S_BIN``).
        a: ``(n, |u|)`` interval lower bounds (cm).
        b: ``(n, |u|)`` interval upper bounds (cm).
    """
    dz = np.array([[dist(z, s.doors[k].position) for k in range(s.k)]])
    ez = np.array([[s.error(k, z) for k in range(s.k)]])
    at = np.zeros(len(state), dtype=np.intp)
    return features_at(s, at, u, state, a, b, dz, ez)


def features_at(
    s: DoorsScenario,
    z: NDArray[np.intp],
    u: Sequence[int],
    state: NDArray[np.int64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    dzg: NDArray[np.float64],
    ez: NDArray[np.float64],
) -> DoorsNodeFeatures:
    """:func:`outcome_features` of open nodes at points ``z`` (one per row, indices).

    Args:
        s: the scenario.
        z: per row, the node's point: a row of ``dzg`` and ``ez``.
        u: as in :func:`outcome_features`.
        state: as in :func:`outcome_features`.
        a: as in :func:`outcome_features`.
        b: as in :func:`outcome_features`.
        dzg: ``|z G_k|`` (cm) per point and door, as :func:`~pacs.core.geometry.dist` gives it.
        ez: ``e_k(z)`` (cm) per point and door, as :meth:`DoorsScenario.error` gives it.
    """
    w_r = s.robot_width
    base = min(dist(s.start, door.position) for door in s.doors)
    if AVAILABLE:
        x = features_loop(
            np.asarray(z, dtype=np.intp),
            np.asarray(u, dtype=np.int64),
            np.ascontiguousarray(state, dtype=np.int64),
            np.ascontiguousarray(a, dtype=np.float64),
            np.ascontiguousarray(b, dtype=np.float64),
            dzg,
            ez,
            np.array([d.prior_range for d in s.doors], dtype=np.float64),
            w_r,
            base,
        )
        return DoorsNodeFeatures(x)
    return _features_numpy(s, u, dzg[z][:, u].T, ez[z][:, u].T, state, a, b, base)


@njit(cache=True, nogil=True, error_model="numpy")
def features_loop(  # the compiled pass of features_at
    z: Any,
    u: Any,
    state: Any,
    a: Any,
    b: Any,
    dzg: Any,
    ez: Any,
    prior_range: Any,
    w_r: Any,
    base: Any,
) -> Any:
    n, nu = state.shape
    out = np.empty((n, 4))
    for g in range(n):
        width_sum = 0.0
        err_sum = 0.0
        miss = 1.0
        near = np.inf
        count = 0
        for i in range(nu):
            if state[g, i] != S_BIN:
                continue
            k = u[i]
            ai, bi = a[g, i], b[g, i]
            w = bi - ai
            if bi <= ai:
                pi = 1.0 if ai > w_r else 0.0
            else:  # np.minimum(1, np.maximum(0, x)), NaN kept
                x = (bi - w_r) / w
                pi = x if x != x else (1.0 if not 1.0 > x else (x if x > 0.0 else 0.0))
            width_sum = width_sum + w / prior_range[k]
            miss = miss * (1.0 - pi)
            err_sum = err_sum + ez[z[g], k] / w
            if dzg[z[g], k] < near:
                near = dzg[z[g], k]
            count += 1
        out[g, 0] = width_sum / count
        out[g, 1] = 1.0 - miss
        out[g, 2] = err_sum / count
        out[g, 3] = near / base
    return out


def _features_numpy(
    s: DoorsScenario,
    u: Sequence[int],
    dz: NDArray[np.float64],
    ez: NDArray[np.float64],
    state: NDArray[np.int64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    base: float,
) -> DoorsNodeFeatures:
    """:func:`features_at` in NumPy array passes (without Numba; tested equal).

    ``dz[i]``, ``ez[i]``: door ``u[i]``'s distance and error (cm) per row.
    """
    n = state.shape[0]
    w_r = s.robot_width
    width_sum = np.zeros(n)
    err_sum = np.zeros(n)
    miss = np.ones(n)
    near = np.full(n, np.inf)
    count = np.zeros(n, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i, k in enumerate(u):
            open_ = state[:, i] == S_BIN
            ai, bi = a[:, i], b[:, i]
            w = bi - ai
            pi = np.where(
                bi <= ai,
                np.where(ai > w_r, 1.0, 0.0),
                np.minimum(1.0, np.maximum(0.0, (bi - w_r) / w)),
            )
            d = dz[i]
            width_sum = np.where(open_, width_sum + w / s.doors[k].prior_range, width_sum)
            miss = np.where(open_, miss * (1.0 - pi), miss)
            err_sum = np.where(open_, err_sum + ez[i] / w, err_sum)
            near = np.where(open_ & (d < near), d, near)
            count += open_
    x = np.stack([width_sum / count, 1.0 - miss, err_sum / count, near / base], axis=1)
    return DoorsNodeFeatures(x.reshape(-1, len(DOORS_FEATURES)))
