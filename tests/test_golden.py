"""Golden traces: the simulator's output, byte for byte, as recorded (see golden_traces.py).

A failure here means a change of behaviour. If it is intended, regenerate with
``.venv/bin/python tests/golden_traces.py --update`` and say why in the commit.
"""

from __future__ import annotations

import pytest

from golden_traces import (
    PRESSURE_SEEDS,
    SETTINGS,
    Coverage,
    first_difference,
    load,
    pressure_runs,
)


@pytest.mark.parametrize("setting", list(SETTINGS))
def test_runs_match_the_golden_traces_byte_for_byte(setting: str) -> None:
    want = load(setting)
    got = dict(SETTINGS[setting]())
    assert sorted(got) == sorted(want), "the golden set's runs changed"
    bad = [k for k in want if got[k] != want[k]]
    assert not bad, f"{len(bad)} runs differ; first {bad[0]}: " + first_difference(
        want[bad[0]], got[bad[0]]
    )


def test_the_time_pressure_set_keeps_its_coverage() -> None:
    """The set must go on exercising the knapsack and every AWP case it was made for."""
    cov = Coverage()
    for _ in pressure_runs(cov):
        pass
    assert cov.seeds_with_strict_subset == set(PRESSURE_SEEDS), (
        "in every seed the knapsack chooses a strict, non-empty subset of the options "
        f"({cov.knapsack_calls} calls seen; if the knapsack moved out of pacs.core.scheduler, "
        "point golden_traces.KnapsackSpy at its new home)"
    )
    assert cov.cases["2a"] > 0 and cov.cases["2b"] > 0 and cov.cases["stop"] > 0, cov.cases
    assert cov.cases["1"] > 0, cov.cases
