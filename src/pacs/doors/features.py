"""Features of an open node for the learned improvement model (doors spec §5).

With ``U = U(B)`` of an open node ``(z, B)``, in :data:`DOORS_FEATURES` order:

1. ``mean_{k∈U} (b_k − a_k)/R_k``;
2. ``1 − Π_{k∈U}(1 − π_k)``;
3. ``mean_{k∈U} e_k(z)/(b_k − a_k)``;
4. ``min_{k∈U} |z G_k| / min_k |S G_k|``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pacs.core.geometry import dist
from pacs.doors.model import JointBelief, undecided
from pacs.doors.scenario import DoorsScenario
from pacs.sensing import Belief

#: The doors world's definitions of the four feature slots.
DOORS_FEATURES: dict[str, str] = {
    "mean_width": "mean over undecided doors of (b_k - a_k) / R_k",
    "p_some_pass": "1 - prod over undecided doors of (1 - pi_k)",
    "mean_error_ratio": "mean over undecided doors of e_k(z) / (b_k - a_k)",
    "door_distance": "min over undecided doors of |z G_k| / min over doors of |S G_k|",
}


@dataclass(frozen=True, slots=True)
class DoorsNodeFeatures:
    """Features of a batch of open nodes: an ``(n, 4)`` array in :data:`DOORS_FEATURES` order."""

    x: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.x)

    def matrix(self) -> NDArray[np.float64]:
        return self.x


def feature_row(s: DoorsScenario, z: tuple[float, float], b: JointBelief) -> list[float]:
    """The four features of the open node ``(z, B)``."""
    u = undecided(b)
    widths, errs, dists = [], [], []
    miss = 1.0
    for k in u:
        x = b[k]
        assert isinstance(x, Belief)
        w = x.b - x.a
        widths.append(w / s.doors[k].prior_range)
        miss *= 1.0 - x.p_pass(s.robot_width)
        errs.append(s.error(k, z) / w)
        dists.append(dist(z, s.doors[k].position))
    base = min(dist(s.start, d.position) for d in s.doors)
    return [sum(widths) / len(u), 1.0 - miss, sum(errs) / len(u), min(dists) / base]


def node_features(
    s: DoorsScenario, searcher: object, z: int, beliefs: list[JointBelief]
) -> DoorsNodeFeatures:
    """:class:`DoorsNodeFeatures` of open nodes at point index ``z``."""
    pts = searcher.points  # type: ignore[attr-defined]
    x = np.array([feature_row(s, pts.point(z), b) for b in beliefs], dtype=np.float64)
    return DoorsNodeFeatures(x.reshape(-1, len(DOORS_FEATURES)))
