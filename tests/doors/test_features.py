"""The learned estimator's features: the batched path equals the per-node reference bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from golden_traces import doors_building
from pacs.doors.features import feature_row, outcome_features
from pacs.doors.model import normalise, prior_belief, undecided
from pacs.doors.search import Searcher


@pytest.mark.parametrize("p0", [0.2, 0.5, 0.9])
def test_outcome_features_equal_feature_row_exactly(p0):
    s = doors_building().with_p0(p0)
    searcher = Searcher(s)
    b = normalise(s, s.start, prior_belief(s))
    r = searcher.search(s.start, b)
    checked = 0
    for opt in r.observe:
        z = searcher.points.point(opt.point)
        outs = opt.open_outcomes()
        if not outs:
            continue
        m = opt.merged
        rows = ~m.decided
        got = outcome_features(s, z, undecided(b), m.state[rows], m.a[rows], m.b[rows]).matrix()
        want = np.array([feature_row(s, z, o.belief) for o in outs])
        assert got.shape == want.shape
        assert np.array_equal(got, want)  # equal to the last bit, not approximately
        checked += len(outs)
    assert checked > 100


def test_outcome_features_of_no_rows():
    s = doors_building()
    empty = np.zeros((0, s.k))
    got = outcome_features(s, s.start, list(range(s.k)), empty.astype(np.int64), empty, empty)
    assert got.matrix().shape == (0, 4)
