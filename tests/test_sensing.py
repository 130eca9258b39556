"""model §3: predictive distribution, outcomes, posteriors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pacs.sensing import (
    Belief,
    Status,
    bin_edges,
    classify,
    measurement_bin,
    n_bins,
    outcomes,
    posterior,
    predictive_cdf,
)
from reference import ref_cdf

W_R = 60.0

beliefs = st.tuples(st.floats(20.0, 59.9), st.floats(60.1, 100.0)).map(lambda t: Belief(*t))
errors = st.floats(0.01, 40.0)


@given(beliefs, errors, st.floats(0.0, 200.0))
def test_cdf_matches_exact_integration(bel: Belief, e: float, t: float) -> None:
    got = float(predictive_cdf(t, bel.a, bel.b, e))
    assert got == pytest.approx(ref_cdf(t, bel.a, bel.b, e), abs=1e-12)


def test_cdf_against_monte_carlo() -> None:
    rng = np.random.default_rng(3)
    a, b, e = 40.0, 75.0, 12.0
    m = rng.uniform(a, b, 400_000) + rng.uniform(-e, e, 400_000)
    for t in (30.0, 45.0, 60.0, 70.0, 85.0):
        assert float(predictive_cdf(t, a, b, e)) == pytest.approx(np.mean(m <= t), abs=3e-3)


@given(beliefs, errors, st.sampled_from([1.0, 2.0, 5.0, 10.0]))
def test_outcome_probabilities_sum_to_one(bel: Belief, e: float, delta: float) -> None:
    out = outcomes(bel, e, W_R, delta)
    dropped = n_bins(e, delta) - len(out.p_bins)
    total = out.p_impassable + out.p_pass + float(out.p_bins.sum())
    assert total == pytest.approx(1.0, abs=1e-9 + dropped * 1e-12)
    assert out.p_impassable > 0 and out.p_pass > 0
    assert np.all(out.p_bins > 1e-12)


@given(beliefs, errors, st.sampled_from([1.0, 2.0, 5.0]))
def test_every_bin_posterior_is_undecided_and_inside(bel: Belief, e: float, delta: float) -> None:
    out = outcomes(bel, e, W_R, delta)
    for lo, hi in out.beliefs:
        post = Belief(float(lo), float(hi))
        assert post.status(W_R) is Status.UNDECIDED
        assert bel.a <= lo < hi <= bel.b


def test_bins_depend_only_on_error() -> None:
    edges = bin_edges(11.25, W_R, 5.0)
    assert len(edges) == 5 + 1  # ceil(22.5 / 5) = 5 bins
    assert edges[0] == W_R - 11.25 and edges[-1] == W_R + 11.25
    assert np.allclose(np.diff(edges), 4.5)
    a = outcomes(Belief(44.0, 76.0), 11.25, W_R, 5.0)
    b = outcomes(Belief(59.0, 61.0), 11.25, W_R, 5.0)
    assert set(b.bins) <= set(a.bins)


def test_exact_multiple_of_granularity_has_no_extra_bin() -> None:
    # 2e/δ = 4 exactly (up to rounding): ceil(4 − 1e-9) = 4 bins.
    assert n_bins(10.0, 5.0) == 4
    assert n_bins(10.0 + 1e-12, 5.0) == 4
    assert n_bins(0.001, 5.0) == 1


def test_observation_at_gate_decides() -> None:
    out = outcomes(Belief(44.0, 84.0), 0.0, W_R, 5.0)
    assert out.p_pass == pytest.approx(0.6)
    assert out.p_impassable == pytest.approx(0.4)
    assert len(out.p_bins) == 0 and out.count == 2
    # No undecided outcome, in the same shapes and types as any other observation's.
    assert out.beliefs.shape == (0, 2) and out.bins.shape == (0,)
    assert out.bins.dtype == outcomes(Belief(44.0, 84.0), 10.0, W_R, 5.0).bins.dtype


def test_classify_and_posterior() -> None:
    e = 10.0
    assert classify(49.0, e, W_R) is Status.IMPASSABLE
    assert classify(50.0, e, W_R) is Status.IMPASSABLE
    assert classify(70.0, e, W_R) is Status.PASSABLE
    assert classify(55.0, e, W_R) is Status.UNDECIDED
    assert classify(60.0, 0.0, W_R) is Status.IMPASSABLE
    assert classify(60.5, 0.0, W_R) is Status.PASSABLE
    post = posterior(Belief(44.0, 84.0), 55.0, e)
    assert (post.a, post.b) == (45.0, 65.0)
    assert measurement_bin(55.0, e, W_R, 5.0) == 1
    assert measurement_bin(50.0 + 1e-9, e, W_R, 5.0) == 0


def test_p_pass() -> None:
    assert Belief(44.0, 84.0).p_pass(W_R) == pytest.approx(0.6)
    assert math.isclose(Belief(50.0, 70.0).p_pass(W_R), 0.5)
    # A probability, also for a decided belief (b − w_r > b − a).
    assert Belief(65.0, 70.0).p_pass(W_R) == 1.0
    # Degenerate beliefs: the width is known; passable iff W > w_r (strictly).
    assert Belief(65.0, 65.0).p_pass(W_R) == 1.0
    assert Belief(55.0, 55.0).p_pass(W_R) == 0.0
    assert Belief(W_R, W_R).p_pass(W_R) == 0.0


def test_status_boundaries_are_inclusive() -> None:
    """Passable if a ≥ w_r, impassable if b ≤ w_r (model §3), equality included."""
    assert Belief(W_R, 70.0).status(W_R) is Status.PASSABLE
    assert Belief(50.0, W_R).status(W_R) is Status.IMPASSABLE
    assert Belief(50.0, 70.0).status(W_R) is Status.UNDECIDED


def test_only_an_exact_observation_is_decided_by_the_width_itself() -> None:
    # e = 0.5 cm is small but not zero: a measurement inside (w_r − e, w_r + e) is undecided.
    assert classify(W_R + 0.2, 0.5, W_R) is Status.UNDECIDED
    assert classify(W_R - 0.2, 0.5, W_R) is Status.UNDECIDED


@settings(max_examples=50)
@given(beliefs, errors)
def test_bins_partition_undecided_mass(bel: Belief, e: float) -> None:
    out = outcomes(bel, e, W_R, 5.0)
    undecided = float(
        predictive_cdf(W_R + e, bel.a, bel.b, e) - predictive_cdf(W_R - e, bel.a, bel.b, e)
    )
    assert float(out.p_bins.sum()) == pytest.approx(undecided, abs=1e-9)
