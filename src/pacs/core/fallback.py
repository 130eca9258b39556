"""The live run's fallback: the domain's always-feasible tentative plan.

When the planner fails (it raised, overran its time limit, or ran out of
memory) the live executor gives up planning: the robot stops, the planners'
memory is collected (the loop holds no reference to them any more, see
:func:`~pacs.core.episode.run_episodes`), and the robot drives to the
domain's fallback target, observes there and takes the route the observation
decides, or the domain's fallback route.
"""

from __future__ import annotations

import gc
import logging
from typing import Any, Protocol

from pacs.core.protocols import Observation
from pacs.core.resources import refused_step
from pacs.core.robot import Robot
from pacs.core.scheduler import Case, Domain
from pacs.core.trace import Trial, point_list

#: The live run's logger: what it says is said as the live executor's.
log = logging.getLogger("pacs.core.live")

__all__ = ["Acting", "tentative_plan"]


class Acting(Protocol):
    """What the fallback needs of the executor: its robot and its acting verbs."""

    domain: Domain[Any, Any, Any]
    robot: Robot
    trial: Trial

    def emit(self, event: str, **fields: Any) -> Any:
        """Record an event now, here."""
        ...

    def observe_at(self, y: Any, state: Any) -> Observation:
        """Drive to ``y`` (cm), observe there; what the measurement means."""
        ...

    def finish(self, route: str) -> None:
        """Drive the decided ``route`` to the destination."""
        ...


def tentative_plan(ex: Acting, reason: str, state: Any) -> None:
    """The planner failed for ``reason``: go to the fallback target, observe, take the route.

    The robot stops first; the planners' memory is collected before anything is
    built, as a failure may have been memory running out.
    """
    ex.robot.stop()
    gc.collect()
    ex.trial.fallback = reason
    # A step refused by the limits, or a strict rule broken, is reported by the caller;
    # a crash is a warning.
    reported = refused_step(reason) is not None or reason.startswith("RuleBroken: ")
    log.log(
        logging.INFO if reported else logging.WARNING,
        "planner failed (%s): falling back to the tentative plan", reason,
    )  # fmt: skip
    d = ex.domain
    g = d.fallback_target()
    ex.emit("commit", action="observe", subgoal=point_list(g), case=Case.FALLBACK, reason=reason)
    obs = ex.observe_at(g, state)
    ex.finish(obs.route or d.fallback_route())
