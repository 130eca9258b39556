"""Kernels of the doors world's one-step search: joint outcomes and their merging.

For one successor ``z`` of an OR node ``(x, B)``, the joint outcomes are the
product of the per-door outcome tables of the doors of ``U(B)`` (spec §4),
enumerated in lexicographic order of their code tuples (each table sorted by
code). For each one the kernels compute

* its probability, the product of the per-door probabilities in door order;
* its normalised belief's signature: per door of ``U``, *ruled out* (impassable,
  or a bin no longer worth trying at ``z``: ``door_k(z) + t_obs ≥ S(z, B') −
  1e-9``), *passable*, or the bin's interval ``[a, b]`` (cm);

and merge equal signatures (exact float comparison): the first member gives
the key and the order, the probabilities are added in enumeration order.

:func:`merge_outcomes_numba` (compiled with Numba, ``nogil=True`` so that
threads can run searches in parallel) and :func:`merge_outcomes_numpy` (flat
array passes) give identical results; a test checks it. Without Numba,
:data:`AVAILABLE` is false and the compiled function is the plain Python one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pacs.kernels import AVAILABLE, njit

#: Slack (s) of "worth trying".
TIME_TOL = 1e-9
#: Signature states: ruled out, passable, undecided interval.
S_OUT, S_PASS, S_BIN = 0, 1, 2

__all__ = ["AVAILABLE", "merge_outcomes_numba", "merge_outcomes_numpy"]

Merged = tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]


@njit(cache=True, nogil=True)
def _merge_loop(
    u: NDArray[np.int64],
    codes: NDArray[np.int64],
    probs: NDArray[np.float64],
    ab: NDArray[np.float64],
    counts: NDArray[np.int64],
    status: NDArray[np.int64],
    door_times: NDArray[np.float64],
    fallback: float,
    t_obs: float,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
    nu = u.shape[0]
    base = np.zeros(nu, dtype=np.int64)
    total = 1
    for i in range(nu):
        if i > 0:
            base[i] = base[i - 1] + counts[i - 1]
        total *= counts[i]
    safe0 = fallback
    for k in range(status.shape[0]):
        if status[k] == 1 and door_times[k] < safe0:
            safe0 = door_times[k]
    sig_state = np.empty((total, nu), dtype=np.int64)
    sig_a = np.zeros((total, nu))
    sig_b = np.zeros((total, nu))
    group_first = np.empty(total, dtype=np.int64)
    group_prob = np.zeros(total)
    group_combo = np.empty((total, nu), dtype=np.int64)
    combo = np.zeros(nu, dtype=np.int64)
    n_groups = 0
    for c in range(total):
        # mixed-radix digits, the first door the slowest
        rem = c
        for i in range(nu - 1, -1, -1):
            combo[i] = rem % counts[i]
            rem //= counts[i]
        p = probs[base[0] + combo[0]]
        for i in range(1, nu):
            p = p * probs[base[i] + combo[i]]
        safe = safe0
        for i in range(nu):
            row = base[i] + combo[i]
            if codes[row] == -1 and door_times[u[i]] < safe:
                safe = door_times[u[i]]
        for i in range(nu):
            row = base[i] + combo[i]
            code = codes[row]
            if code == -2:
                sig_state[n_groups, i] = 0
                sig_a[n_groups, i] = 0.0
                sig_b[n_groups, i] = 0.0
            elif code == -1:
                sig_state[n_groups, i] = 1
                sig_a[n_groups, i] = 0.0
                sig_b[n_groups, i] = 0.0
            elif not door_times[u[i]] + t_obs < safe - 1e-9:
                sig_state[n_groups, i] = 0
                sig_a[n_groups, i] = 0.0
                sig_b[n_groups, i] = 0.0
            else:
                sig_state[n_groups, i] = 2
                sig_a[n_groups, i] = ab[row, 0]
                sig_b[n_groups, i] = ab[row, 1]
        found = -1
        for g in range(n_groups):
            same = True
            for i in range(nu):
                if (
                    sig_state[g, i] != sig_state[n_groups, i]
                    or sig_a[g, i] != sig_a[n_groups, i]
                    or sig_b[g, i] != sig_b[n_groups, i]
                ):
                    same = False
                    break
            if same:
                found = g
                break
        if found >= 0:
            group_prob[found] = group_prob[found] + p
        else:
            group_first[n_groups] = c
            group_prob[n_groups] = p
            for i in range(nu):
                group_combo[n_groups, i] = combo[i]
            n_groups += 1
    return (
        group_first[:n_groups].copy(),
        group_prob[:n_groups].copy(),
        group_combo[:n_groups].copy(),
    )


def merge_outcomes_numba(
    u: NDArray[np.int64],
    codes: NDArray[np.int64],
    probs: NDArray[np.float64],
    ab: NDArray[np.float64],
    counts: NDArray[np.int64],
    status: NDArray[np.int64],
    door_times: NDArray[np.float64],
    fallback: float,
    t_obs: float,
) -> Merged:
    """Merged joint outcomes, compiled.

    Args:
        u: the doors of ``U(B)`` (0-based, ascending).
        codes, probs, ab: the per-door outcome tables of ``u`` concatenated in
            door order: codes (−2, −1, bins), probabilities, bin intervals (cm).
        counts: outcomes per door of ``u``.
        status: per door of the scenario, 0 undecided, 1 passable, 2 ruled out.
        door_times: ``door_k(z)`` (s) for every door; fallback: ``fallback(z)`` (s).
        t_obs: observation time (s).

    Returns:
        Per merged outcome, in enumeration order of its first member: that
        member's enumeration index, the merged probability and the member's
        per-door indices into the tables (``(n, |U|)``).
    """
    return _merge_loop(u, codes, probs, ab, counts, status, door_times, fallback, t_obs)


def merge_outcomes_numpy(
    u: NDArray[np.int64],
    codes: NDArray[np.int64],
    probs: NDArray[np.float64],
    ab: NDArray[np.float64],
    counts: NDArray[np.int64],
    status: NDArray[np.int64],
    door_times: NDArray[np.float64],
    fallback: float,
    t_obs: float,
) -> Merged:
    """Merged joint outcomes in NumPy: the same results as :func:`merge_outcomes_numba`."""
    nu = len(u)
    base = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    grids = np.meshgrid(*(np.arange(c) for c in counts), indexing="ij")
    combo = np.stack([g.ravel() for g in grids], axis=1).astype(np.int64)  # lexicographic
    rows = combo + base[None, :]
    p = probs[rows[:, 0]].copy()
    for i in range(1, nu):
        p = p * probs[rows[:, i]]
    safe0 = float(fallback)
    for k in range(len(status)):
        if status[k] == 1 and door_times[k] < safe0:
            safe0 = float(door_times[k])
    c = codes[rows]
    dt = door_times[u][None, :]
    safe = np.full(len(combo), safe0)
    for i in range(nu):  # scanned as the loop does: strictly smaller replaces
        safe = np.where((c[:, i] == -1) & (dt[0, i] < safe), dt[0, i], safe)
    worth = dt + t_obs < safe[:, None] - TIME_TOL
    state = np.where(c == -2, S_OUT, np.where(c == -1, S_PASS, np.where(worth, S_BIN, S_OUT)))
    is_bin = state == S_BIN
    sa = np.where(is_bin, ab[rows, 0], 0.0)
    sb = np.where(is_bin, ab[rows, 1], 0.0)
    sig = np.concatenate([state.astype(np.float64), sa, sb], axis=1)
    _, first, inverse = np.unique(sig, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    group = rank[np.asarray(inverse).ravel()]
    prob = np.zeros(len(first))
    np.add.at(prob, group, p)  # unbuffered: added in enumeration order
    first_sorted = first[order].astype(np.int64)
    return first_sorted, prob, combo[first_sorted]
