"""A planner run at a fixed position, step by step (what ``pacs plan`` and the benchmarks run).

:func:`plan_steps` drives any :class:`~pacs.core.protocols.AnytimePlanner`: the
initial FSS computation, then refinement iterations, each followed by pruning
with the robot at ``x`` (model §5), as the scheduler would with a robot that
stands still. It yields each step as it ends, so a caller can print a row, stop
early, or time the whole run.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass

from pacs.core.geometry import Point
from pacs.core.scheduler import AnytimePlanner

__all__ = ["PlanStep", "plan_steps"]


@dataclass(frozen=True, slots=True)
class PlanStep:
    """One planning step at a fixed position.

    Attributes:
        iteration: 0 for the initial FSS computation, then ``1, 2, …``.
        nodes: nodes the step searched (model §5's count).
        seconds: wall time of the step and its pruning (s).
    """

    iteration: int
    nodes: int
    seconds: float


def plan_steps(planner: AnytimePlanner, x: Point, iterations: int) -> Iterator[PlanStep]:
    """The initial FSS computation and up to ``iterations`` iterations, each pruned at ``x``.

    Args:
        planner: a planner whose candidates are not generated yet.
        x: the robot's position (cm), where every pruning happens.
        iterations: most refinement iterations after the initial computation.

    Yields:
        Each step as it ends; none after the last open node is expanded.
    """
    t0 = time.perf_counter()
    nodes = planner.generate()
    planner.prune(x)
    yield PlanStep(0, nodes, time.perf_counter() - t0)
    for k in range(1, iterations + 1):
        if not planner.has_open():
            return
        t0 = time.perf_counter()
        nodes = planner.iterate()
        planner.prune(x)
        yield PlanStep(k, nodes, time.perf_counter() - t0)
