"""The gate world's node features and its shipped learned model (model §5).

The features of an open node ``z`` with belief ``[a, b]``, in model order, are
:data:`FEATURES`; :func:`make_estimator` builds an estimator of
:mod:`pacs.core.estimators` with the gate world's default learned model.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pacs.core.estimators import Estimator, LearnedModel
from pacs.core.estimators import make_estimator as make_generic_estimator

#: Feature names, in model order, with their definitions.
FEATURES: dict[str, str] = {
    "width": "(b - a) / R: belief width over the prior range",
    "p_pass": "P_pass = (b - w_r) / (b - a)",
    "error_ratio": "e(z) / (b - a): sensing error at the node over the belief width",
    "gate_distance": "|zG| / |SG|: distance to the gate over the start's",
}
#: The model shipped for ``miura-shirai`` (package data).
DEFAULT_MODEL = "learned-miura-shirai.json"


@dataclass(frozen=True, slots=True)
class NodeFeatures:
    """Features of a batch of open nodes (arrays of equal length), see :data:`FEATURES`."""

    width: NDArray[np.float64]
    p_pass: NDArray[np.float64]
    error_ratio: NDArray[np.float64]
    gate_distance: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.width)

    def matrix(self) -> NDArray[np.float64]:
        """Features as an ``(n, 4)`` array in :data:`FEATURES` order."""
        return np.stack([self.width, self.p_pass, self.error_ratio, self.gate_distance], axis=1)


def load_model(path: str | Path | None = None) -> LearnedModel:
    """Load a gate-world model file; ``None`` loads the one shipped for ``miura-shirai``."""
    if path is None:
        text = resources.files("pacs.data").joinpath(DEFAULT_MODEL).read_text("utf-8")
        return LearnedModel.from_json(text, FEATURES, DEFAULT_MODEL)
    return LearnedModel.load(path, FEATURES)


def make_estimator(name: str, model: str | Path | None = None) -> Estimator:
    """Build an estimator by registry name; ``model`` (a file) is used by ``learned`` only."""
    return make_generic_estimator(name, load_model(model) if name == "learned" else None)
