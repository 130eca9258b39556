"""The watchdog stops a planning step that runs past the time limit."""

from __future__ import annotations

import threading
import time

import pytest

from pacs.core import watchdog
from pacs.core.watchdog import StepOverran, watched


def _spin() -> None:
    while True:
        pass


def test_a_step_that_never_returns_is_stopped_after_the_limit() -> None:
    t0 = time.monotonic()
    with pytest.raises(StepOverran, match=r"time limit 0\.05 s"), watched("step", lambda: 0.05):
        _spin()
    took = time.monotonic() - t0
    assert 0.05 + watchdog.SLACK <= took < 0.05 + watchdog.SLACK + 1.0


def test_a_step_within_the_limit_is_left_alone_and_its_errors_pass() -> None:
    with watched("step", lambda: 5.0):
        time.sleep(0.01)
    with pytest.raises(ZeroDivisionError), watched("step", lambda: 5.0):
        _ = 1 / 0
    time.sleep(0.2)  # no late StepOverran lands here
    assert not watchdog._due


def test_an_inner_section_keeps_the_outer_deadline() -> None:
    with pytest.raises(StepOverran, match=r"time limit 0\.05 s"), watched("step", lambda: 0.05):
        with watched("step", lambda: 100.0):
            _spin()


def test_a_step_in_another_thread_is_stopped_there() -> None:
    got: list[BaseException] = []

    def work() -> None:
        try:
            with watched("step", lambda: 0.05):
                _spin()
        except StepOverran as exc:
            got.append(exc)

    th = threading.Thread(target=work)
    th.start()
    th.join(5.0)
    assert not th.is_alive() and len(got) == 1
