"""The one trial recorder both timelines and the loop record into."""

from __future__ import annotations

import pytest

from pacs.core.record import TrialRecorder
from pacs.core.scheduler import Case, PwaResult
from pacs.core.trace import Trial


def test_an_episode_added_at_its_start_time_shifts_its_events_and_adds_its_tallies() -> None:
    trial = Trial("both", 1, {})
    whole = TrialRecorder(trial.events)
    whole.emit(0.0, "observe", (0.0, 0.0))
    whole.waited(0.5)
    episode = TrialRecorder()
    episode.emit(1.0, "plan", (0.0, 0.0), nodes=3)
    episode.move(1.0, (0.0, 0.0), (0.0, 4.0), 2.0, 2.0, planning=True)
    episode.planning_step(3, 3.0, 2.0)
    episode.count(Case.PLAN)
    episode.waited(0.25)
    whole.add(episode, 10.0)
    whole.resumed()
    whole.fill(trial)
    assert [e["t"] for e in trial.events] == [0.0, 11.0, 11.0]
    assert episode.events[0]["t"] == 1.0  # the episode itself is left as it was (replayable)
    assert (trial.nodes, trial.planning_time) == (3, 3.0)
    assert (trial.hidden_planning_time, trial.stopped_planning_time) == (2.0, 1.0)
    assert trial.scheduler_time == 0.75
    assert trial.cases[Case.PLAN] == 1 and trial.pwa["resumed"] == 1


def test_planning_while_acting_is_placed_from_the_action_and_counted() -> None:
    res = PwaResult(nodes=7, options_run=2, states_predicted=3)
    rec = TrialRecorder()
    rec.planned_while_acting(res, 5.0, (1.0, 2.0), 0.4, 0.4)
    assert rec.events == []  # no steps kept
    assert (rec.nodes, rec.planning_time, rec.hidden_planning_time) == (7, 0.4, 0.4)
    assert rec.stopped_planning_time == pytest.approx(0.0)
    assert rec.pwa == {"states_predicted": 3, "options_run": 2, "resumed": 0}
