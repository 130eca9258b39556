"""Planning clocks: how long planning takes, modelled (``τ·nodes``) or measured (model §9).

``τ`` is a property of the computer that plans, not of the world: the runner
builds the clock from a planning configuration (:data:`CLOCKS`), and the AWP
decision asks the clock for its prediction. Every step a clock runs is watched
against the wall-clock time limit (:mod:`pacs.core.watchdog`), whatever the clock.
"""

from __future__ import annotations

import operator
import time
from collections.abc import Callable

from pacs.core.budget import time_limit
from pacs.core.scheduler import PlanningClock
from pacs.core.watchdog import watched


def node_count(nodes: object) -> int:
    """A step's returned node count, checked: a non-negative integer.

    Raises:
        ValueError: anything else (a negative count would make planning time run
            backwards; a float or ``None`` is no count).
    """
    try:
        n = operator.index(nodes)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"a planning step returned {nodes!r:.40} as its node count") from None
    if n < 0:
        raise ValueError(f"a planning step returned {n} nodes: a count is not negative")
    return n


class ModelledClock:
    """Planning takes ``τ`` seconds per node searched (model §9)."""

    def __init__(self, node_time: float) -> None:
        self.node_time = node_time

    def predict(self, nodes: int) -> float:
        return self.node_time * nodes

    def run(self, work: Callable[[], int]) -> tuple[int, float]:
        with watched("step", time_limit):
            nodes = node_count(work())
        return nodes, self.node_time * nodes


class MeasuredClock:
    """Planning takes the compute time it really takes.

    Durations are wall-clock seconds × ``scale`` (``scale`` robot seconds pass
    per wall second in a time-scaled live run; 1 otherwise). ``τ`` for
    predictions is the observed time per node so far (a running estimate),
    starting from the scenario's ``node_time``. ``timer`` is the wall clock
    (s; a test passes a deterministic fake).
    """

    def __init__(
        self,
        node_time: float,
        scale: float = 1.0,
        timer: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.node_time = node_time
        self.scale = scale
        self.timer = timer
        self.seconds = 0.0
        self.nodes = 0
        self.carried = 0.0

    @property
    def tau(self) -> float:
        """Current estimate of the planning time per node (s)."""
        return self.seconds / self.nodes if self.nodes else self.node_time

    def predict(self, nodes: int) -> float:
        return self.tau * nodes

    def carry(self, seconds: float) -> None:
        """Add ``seconds`` (wall) of work done earlier to the next :meth:`run`'s duration.

        The simulation carries the work a planner did to answer a size query
        into the step that uses it (:mod:`pacs.core.sim`).
        """
        self.carried += seconds

    def run(self, work: Callable[[], int]) -> tuple[int, float]:
        t0 = self.timer()
        with watched("step", time_limit):
            nodes = node_count(work())
        dt = (self.timer() - t0 + self.carried) * self.scale
        self.carried = 0.0
        self.seconds += dt
        self.nodes += nodes
        return nodes, dt


#: Planning clocks, feeding the CLI: name → factory(node_time).
CLOCKS: dict[str, Callable[[float], PlanningClock]] = {
    "modelled": ModelledClock,
    "measured": MeasuredClock,
}


class AgentWait:
    """The robot's time spent waiting for the agent between robot events (model §9).

    A section of the agent's work starts when a robot event ends (a planning
    step, an observation) and ends when the next begins; the robot stands
    meanwhile. Both timelines mark the same points, so the simulation charges
    what a live robot waits for.

    Args:
        now: the robot's clock (s).
    """

    __slots__ = ("mark", "now", "total")

    def __init__(self, now: Callable[[], float]) -> None:
        self.now = now
        self.mark = now()
        self.total = 0.0

    def section_starts(self) -> None:
        """A robot event ended: the agent's work from now on is waited for."""
        self.mark = self.now()

    def waited(self) -> float:
        """A robot event begins: the seconds waited since the mark (added to ``total``)."""
        now = self.now()
        waited, self.mark = max(now - self.mark, 0.0), now
        self.total += waited
        return waited
