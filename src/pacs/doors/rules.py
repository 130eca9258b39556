"""Rules every compiled kernel of the doors world applies alike (doors spec §3–4).

The safe time ``S(z, B)`` of a node (:func:`safe_time`), whether an undecided
door is worth trying there (:func:`worth_trying`), and the entry classes of a
per-door outcome table (:func:`bin_classes`), by which joint outcomes merge:
a door's normalised entry is *ruled out*, *passable* or one of the table's
distinct bin intervals, the signature states :data:`S_OUT`, :data:`S_PASS`,
:data:`S_BIN`. The one-step search (:mod:`pacs.doors.merging`,
:mod:`pacs.doors.batch`), the node count (:mod:`pacs.doors.counting`) and the
bounds (:mod:`pacs.doors.bounds`) call them from their own kernels.
"""

from __future__ import annotations

from typing import Any

from pacs.core.jit import njit
from pacs.doors.scenario import TIME_TOL

#: Signature states: ruled out, passable, undecided interval.
S_OUT, S_PASS, S_BIN = 0, 1, 2

__all__ = ["S_BIN", "S_OUT", "S_PASS", "bin_classes", "safe_time", "worth_trying"]


@njit(cache=True, nogil=True)
def safe_time(fb_z: Any, dt_z: Any, status: Any) -> Any:
    """``S(z, B)`` (s) from ``fallback(z)``, ``door_k(z)`` and the doors' states (1 passable).

    The fallback first, then the passable doors by index, switching only to a
    strictly smaller time (spec §3).
    """
    safe = fb_z
    for k in range(status.shape[0]):
        if status[k] == 1 and dt_z[k] < safe:
            safe = dt_z[k]
    return safe


@njit(cache=True, nogil=True)
def worth_trying(door_time: Any, t_obs: Any, safe: Any) -> Any:
    """Whether an undecided door is worth trying: ``door_k(z) + t_obs < S − 1e-9`` (spec §3)."""
    return door_time + t_obs < safe - TIME_TOL


@njit(cache=True, nogil=True)
def bin_classes(codes: Any, ab: Any, first: Any, n: Any, out: Any) -> Any:
    """Entry classes of one per-door table's rows ``first … first + n − 1``, into ``out``.

    Class 0 is *impassable*, 1 *pass*, ``2 + c`` the ``c``-th distinct bin
    interval ``(a, b)`` of the table (exact comparison), in row order. Returns
    the number of classes, ``2 +`` the distinct intervals.
    """
    nc = 2
    for ri in range(n):
        row = first + ri
        code = codes[row]
        if code == -2:
            out[ri] = 0
        elif code == -1:
            out[ri] = 1
        else:
            ci = -1
            for qi in range(ri):
                qrow = first + qi
                if codes[qrow] >= 0 and ab[qrow, 0] == ab[row, 0] and ab[qrow, 1] == ab[row, 1]:
                    ci = out[qi]
                    break
            if ci < 0:
                ci = nc
                nc += 1
            out[ri] = ci
    return nc
