"""Rules of the doors kernels that no planning run reaches by chance (scripts/mutate_kernels.py).

Each test asserts a rule a hand-made mutant broke while every other doors test
passed: the rule holds only at a boundary that simulated geometry never hits.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from pacs.domains import load_scenario
from pacs.doors import batch, rules
from pacs.doors.model import PASSABLE, TIME_TOL, best_tour, normalise, prior_belief, undecided
from pacs.doors.search import Searcher


@pytest.mark.parametrize("fn", [rules.worth_trying, rules.worth_trying.py_func])
def test_worth_trying_needs_the_slack_on_the_safe_side(fn) -> None:
    """``door_k(z) + t_obs < S − 1e-9`` (spec §3): a door that saves less than the
    slack is not worth trying (the model's ``normalise`` uses the same constant)."""
    assert rules.TIME_TOL == TIME_TOL == 1e-9
    door, t_obs = 10.0, 1.0
    for margin, worth in ((-1e-6, False), (0.0, False), (5e-10, False), (2e-9, True)):
        safe = door + t_obs + margin
        assert bool(fn(door, t_obs, safe)) is worth, margin


def test_compiled_tour_ends_on_the_passable_doors_safe_route() -> None:
    """``T_tour``'s last term is ``S(G_last, B)``: the fallback or ``door_k(G_last)`` of a
    door ``k`` known passable, the smallest if two are. Planning runs rarely leave
    doors passable and another worth a tour, so such nodes of the building (one or
    two doors passable) are built here; the compiled tour (``best_tour_numba``) must
    equal the model's."""
    s = load_scenario("building")
    numba = Searcher(s, "numba")
    rng = np.random.default_rng(3)
    prior = prior_belief(s)
    checked = 0
    for _ in range(40):
        z = numba.points.point(int(rng.integers(len(numba.points.xy))))
        passable = rng.choice(s.k, size=int(rng.integers(1, 3)), replace=False).tolist()
        b = normalise(s, z, tuple(PASSABLE if k in passable else e for k, e in enumerate(prior)))
        if not undecided(b):
            continue
        (got, seq), (want, want_seq) = numba.search(z, b).tour, best_tour(s, z, b)
        assert seq == want_seq and got == pytest.approx(want, rel=0, abs=1e-9)
        checked += 1
    assert checked >= 10


@pytest.mark.parametrize("fn", [batch._best_tour, batch._best_tour.py_func])
def test_tour_ends_on_the_fastest_passable_door_of_an_asymmetric_table(fn) -> None:
    """``S(G_j, B) = min(fallback(G_j), min over passable k of door_k(G_j))``, read from row
    ``j`` of ``dt_g`` (``door_k(G_j)`` is not ``door_j(G_k)``: the route lengths differ)."""
    v, t_obs, pi0 = 50.0, 2.0, 0.25
    dxg = np.array([100.0, 0.0, 0.0])
    pi = np.array([pi0, 0.0, 0.0])
    status = np.array([0, 1, 1])  # door 0 undecided, doors 1 and 2 passable
    tours = np.array([[0]])
    dgg = np.zeros((3, 3))
    length = np.array([400.0, 0.0, 0.0])
    fb_g = np.array([100.0, 100.0, 100.0])
    dt_g = np.array([[0.0, 10.0, 5.0], [1.0, 0.0, 0.0], [50.0, 0.0, 0.0]])
    best, which = fn(dxg, pi, status, tours, dgg, dt_g, fb_g, length, v, math.inf, t_obs)
    assert which == 0
    want = 100.0 / v + t_obs + pi0 * 400.0 / v + (1 - pi0) * 5.0
    assert best == pytest.approx(want, rel=0, abs=1e-12)


def test_every_hand_made_mutant_still_applies(monkeypatch) -> None:
    """Each mutant's fragment occurs exactly once in its file: the list cannot go stale."""

    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location(
        "mutate_kernels", root / "scripts/mutate_kernels.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "mutate_kernels", module)  # its dataclass looks itself up
    spec.loader.exec_module(module)
    stale = [
        m.name
        for m in module.MUTANTS
        if (root / "src" / m.file).read_text(encoding="utf-8").count(m.fragment) != 1
    ]
    assert not stale
