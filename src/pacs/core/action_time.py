"""How much of the action planning while acting hides behind is left (model §7).

Planning while acting runs while the robot drives to ``y*`` and observes there,
``T_pwa = |x y*|/v + t_obs`` seconds. Two ways of counting those seconds:

* :class:`Countdown` (the modelled clock, the paper's rule): the budget is
  spent by the planning steps' durations only, ``remaining = T_pwa − Σ t_step``;
  everything else planning while acting does (counts, the knapsack, building
  planners) is free.
* :class:`ActionDeadline` (the measured clock, in simulation and live): the
  budget is the action's own time, read from a clock, so everything planning
  while acting does is on it; it stops when the action ends. A step still
  running then is *abandoned* — the robot does not wait for it, and its
  planner (changed half-way, live) is not kept; what finished before is kept.

A step that outlasts the action is asked to stop at its planner's next
checkpoint (:mod:`pacs.core.cancel`), so that it does not go on using a core.

Live, the executor's control thread calls :meth:`ActionDeadline.stop` when the
observation ends, while the worker thread may be inside a step; a lock makes
"is a step in flight?" and "stop" one atomic question, so a step either
finished before the stop (kept) or is abandoned (dropped), never both.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Hashable
from typing import Protocol, TypeVar

_T = TypeVar("_T")


class ActionTime(Protocol):
    """The time planning while acting has left of its action (s)."""

    #: The key whose step was running when the action ended (its planner is dropped).
    abandoned: Hashable | None

    def left(self) -> float:
        """Seconds left of the action now (``-inf`` once stopped)."""
        ...

    def elapsed(self) -> float:
        """Seconds of the action used so far."""
        ...

    def spend(self, duration: float) -> None:
        """A planning step of ``duration`` s ended (a countdown subtracts it)."""
        ...

    def expired(self) -> bool:
        """Whether the action has ended: start nothing more (a countdown never expires)."""
        ...

    def begin_step(self, key: Hashable) -> bool:
        """About to run a step of ``key``'s planner: ``False`` if the action has ended."""
        ...

    def end_step(self, keep: Callable[[], None] | None) -> bool:
        """The step begun last ended: run ``keep`` (its bookkeeping) unless it was abandoned.

        ``keep`` is ``None`` for a step cancelled part-way (it is abandoned).

        Returns:
            Whether the step was kept.
        """
        ...

    def cancelled(self) -> bool:
        """Whether the step running should stop at its next checkpoint (:mod:`pacs.core.cancel`)."""
        ...


class Countdown:
    """The paper's budget: ``T_pwa`` minus the planning steps' durations (model §7).

    Args:
        budget: ``T_pwa`` (s).
    """

    __slots__ = ("abandoned", "budget", "remaining")

    def __init__(self, budget: float) -> None:
        self.budget = budget
        self.remaining = budget
        self.abandoned: Hashable | None = None  # a countdown abandons nothing

    def left(self) -> float:
        return self.remaining

    def elapsed(self) -> float:
        return self.budget - self.remaining

    def spend(self, duration: float) -> None:
        self.remaining -= duration

    def expired(self) -> bool:
        return False

    def begin_step(self, key: Hashable) -> bool:
        return True

    def end_step(self, keep: Callable[[], None] | None) -> bool:
        if keep is None:
            return False
        keep()
        return True

    def cancelled(self) -> bool:
        return False


class ActionDeadline:
    """The action's own time, read from ``now`` (s); it ends at ``budget`` or at :meth:`stop`.

    Args:
        budget: ``T_pwa`` (s), counted from the construction.
        now: the clock, in the robot's seconds (the measured clock's wall timer
            times its scale in simulation, the robot's clock live).
    """

    def __init__(self, budget: float, now: Callable[[], float]) -> None:
        self.budget = budget
        self.now = now
        self.t0 = now()
        self._lock = threading.Lock()
        self._stopped = False
        self._in_flight: Hashable | None = None
        self._flying = False
        #: The key whose step was running when the action ended (its planner is dropped).
        self.abandoned: Hashable | None = None

    def elapsed(self) -> float:
        return self.now() - self.t0

    def left(self) -> float:
        if self._stopped:
            return -math.inf
        return self.budget - self.elapsed()

    def spend(self, duration: float) -> None:
        pass

    def expired(self) -> bool:
        return self._stopped or self.left() <= 0.0

    def begin_step(self, key: Hashable) -> bool:
        with self._lock:
            if self.expired():
                return False
            self._in_flight, self._flying = key, True
            return True

    def end_step(self, keep: Callable[[], None] | None) -> bool:
        with self._lock:
            key, self._flying = self._in_flight, False
            if self._stopped and self.abandoned is not None:
                return False  # stop() found this step in flight: it is not kept
            if keep is None or self.left() < 0.0:  # cancelled, or it outlasted the action
                self.abandoned = key
                return False
            keep()
            return True

    def cancelled(self) -> bool:
        return self._stopped or self.left() < 0.0

    def stop(self, snapshot: Callable[[], _T]) -> tuple[Hashable | None, _T]:
        """The action ended: start nothing more, and take ``snapshot()`` of what finished.

        Returns:
            The key of the step in flight, abandoned (``None`` if there is none),
            and the snapshot, taken while no step's bookkeeping is under way.
            Whatever else planning while acting is doing ends at its next check.
        """
        with self._lock:
            self._stopped = True
            if self._flying:
                self.abandoned = self._in_flight
            return self.abandoned, snapshot()
