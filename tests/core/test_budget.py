"""The planning-step budget (pacs.core.budget): memory and time limits, before a step runs."""

from __future__ import annotations

import pytest

from pacs.core import budget
from pacs.core.budget import (
    DEFAULT_RATE,
    MIN_RATE_NODES,
    SearchRate,
    check_step,
    parse_seconds,
    resident_bytes,
    set_time_limit,
    time_limit,
)
from pacs.core.resources import ResourceLimitError, ScenarioError, set_memory_limit


@pytest.fixture(autouse=True)
def _limits():
    yield
    set_memory_limit(None)
    set_time_limit(None)


def test_a_step_within_both_limits_passes() -> None:
    set_memory_limit(resident_bytes() + 10_000 * 100 + (64 << 20))
    check_step("iteration 1", 10_000, 100.0, 1e6)


def test_a_step_beyond_the_memory_limit_is_refused_naming_its_size() -> None:
    set_memory_limit(resident_bytes() + 1000 * 100)  # the process itself fills the rest
    with pytest.raises(ResourceLimitError, match=r"iteration 1 would search 2,000 nodes.*memory"):
        check_step("iteration 1", 2000, 100.0, 1e6)


def test_a_step_beyond_the_time_limit_is_refused_at_the_given_rate() -> None:
    set_time_limit(10.0)
    check_step("iteration 2", 10_000, 1.0, 1000.0)  # exactly 10 s: fits
    with pytest.raises(ResourceLimitError, match=r"about 10 s at 1e\+03 nodes/s.*time limit 10"):
        check_step("iteration 2", 10_001, 1.0, 1000.0)


def test_time_limit_from_the_environment_and_bad_values(monkeypatch) -> None:
    assert time_limit() == budget.DEFAULT_TIME_LIMIT
    monkeypatch.setenv(budget.TIME_LIMIT_ENV, "12.5")
    assert time_limit() == 12.5
    monkeypatch.setenv(budget.TIME_LIMIT_ENV, "nan")
    with pytest.raises(ScenarioError, match="PACS_TIME_LIMIT"):
        time_limit()
    for bad in ("0", "-1", "inf", "nan", "x", "1e30"):
        with pytest.raises(ValueError):
            parse_seconds(bad)
    assert parse_seconds("3600") == 3600.0


def test_set_time_limit_reaches_worker_processes_through_the_environment(monkeypatch) -> None:
    monkeypatch.delenv(budget.TIME_LIMIT_ENV, raising=False)
    set_time_limit(7.0)
    assert budget.os.environ[budget.TIME_LIMIT_ENV] == "7.0"
    set_time_limit(None)
    assert budget.TIME_LIMIT_ENV not in budget.os.environ


def test_search_rate_ignores_short_searches() -> None:
    r = SearchRate()
    assert r.rate() == DEFAULT_RATE
    r.add(MIN_RATE_NODES - 1, 1.0)
    assert r.rate() == DEFAULT_RATE
    r.add(2 * MIN_RATE_NODES, 0.5)
    r.add(2 * MIN_RATE_NODES, 1.5)
    assert r.rate() == pytest.approx(2 * MIN_RATE_NODES)


def test_the_announcer_hears_only_steps_that_pass() -> None:
    heard: list[tuple[str, int]] = []
    budget.set_announcer(lambda step, nodes, seconds, rate: heard.append((step, nodes)))
    try:
        set_time_limit(1.0)
        check_step("iteration 1", 500, 1.0, 1000.0)
        with pytest.raises(ResourceLimitError):
            check_step("iteration 2", 5000, 1.0, 1000.0)
    finally:
        budget.set_announcer(None)
    assert heard == [("iteration 1", 500)]


def test_a_refused_step_is_told_from_a_planner_crash_by_its_reason() -> None:
    from pacs.core.resources import refused_step

    assert refused_step("ResourceLimitError: the planner's iteration 1 would ...") == (
        "the planner's iteration 1 would ..."
    )
    assert refused_step("RuntimeError: injected planner crash") is None
    assert refused_step("MemoryError") is None
