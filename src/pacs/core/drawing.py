"""Map pieces every domain's figure draws alike, on matplotlib axes passed in.

Nothing here imports matplotlib: the functions only call the axes' own
methods, so a domain's figure module (``gate/figure.py``, ``doors/figure.py``)
can share them without the core depending on the ``plotting`` extra.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pacs.core.geometry import Point

__all__ = ["draw_corridor", "mark_points"]


def draw_corridor(ax: Any, entrance: Point, destination: Point, text: str) -> None:
    """The long way round from ``entrance`` to ``destination``, schematic, labelled ``text``."""
    ex, ey = entrance
    dx, dy = destination
    ax.plot([ex, ex + 60, ex + 60, dx + 60, dx], [ey, ey, dy + 40, dy + 40, dy], ":", color="#444")
    ax.annotate(text, (ex + 60, (ey + dy) / 2), fontsize=8, rotation=90, ha="left", va="center")


def mark_points(ax: Any, named: Sequence[tuple[str, Point, str]]) -> None:
    """Each ``(name, point, marker)`` as a black marker with its name beside it."""
    for name, p, mk in named:
        ax.plot(*p, mk, color="black", ms=8, zorder=5)
        ax.annotate(name, p, textcoords="offset points", xytext=(6, -12), fontsize=8)
