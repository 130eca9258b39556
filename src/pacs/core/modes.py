"""The scheduling modes (model §8): which parallelism of planning and action is on.

The paper's four — ``sequential`` (plan, then act), ``awp`` (acting while
planning), ``pwa`` (planning while acting), ``both`` — and ours, ``overlap``
(``both``, and acting during the initial FSS computations too, model §6.1).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Mode:
    """Which parallelism is on."""

    awp: bool  # acting while planning
    pwa: bool  # planning while acting
    overlap: bool = False  # acting during the initial FSS computations (model §6.1)


#: Modes of model §8, feeding the CLI: the paper's four, then ours.
MODES: dict[str, Mode] = {
    "sequential": Mode(awp=False, pwa=False),
    "awp": Mode(awp=True, pwa=False),
    "pwa": Mode(awp=False, pwa=True),
    "both": Mode(awp=True, pwa=True),
    "overlap": Mode(awp=True, pwa=True, overlap=True),
}
#: The paper's modes (model §8): what Table 1 reports by default.
PAPER_MODES: tuple[str, ...] = ("sequential", "awp", "pwa", "both")
