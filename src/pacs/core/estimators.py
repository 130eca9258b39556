"""Estimators of plan improvement ``ΔC_p`` (model §5), for any domain.

For a candidate ``p`` with open nodes ``n`` reached with probability ``P(n)``::

    ΔC_p = Σ_open P(n) · ρ(n) · (T(n) − LB(n))

with ``T`` the tentative cost and ``LB`` a lower bound. The estimators differ
only in ``ρ``, computed from a batch of node features (a domain's own,
e.g. :class:`pacs.gate.features.NodeFeatures`):

* ``exhaustive`` — never prune (``ρ`` unused);
* ``optimistic`` — ``ρ = 1``: the whole gap to the lower bound may be gained;
* ``learned`` — ``ρ̂`` predicted by a polynomial in the features fitted on
  past planning cases (the paper's method), stored as JSON with its feature
  definitions (:class:`LearnedModel`).
"""

from __future__ import annotations

import functools
import itertools
import json
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from pacs.core.resources import BOM, read_bounded

log = logging.getLogger(__name__)

MODEL_FORMAT = "pacs-learned-improvement/1"
#: Largest model file read (bytes), most terms and largest coefficient accepted.
MAX_MODEL_BYTES = 1 << 20
MAX_TERMS = 1000
MAX_DEGREE = 8
MAX_COEFFICIENT = 1e6


class ModelError(ValueError):
    """A learned-model file is invalid (one-line message)."""


class FeatureBatch(Protocol):
    """Features of a batch of open nodes, as a domain computes them."""

    def __len__(self) -> int:
        """Number of nodes."""
        ...

    def matrix(self) -> NDArray[np.float64]:
        """Features as an ``(n, k)`` array, in the domain's feature order."""
        ...


class Estimator(Protocol):
    """What the planner needs from an improvement estimator."""

    @property
    def name(self) -> str:
        """Registry name."""
        ...

    @property
    def prunes(self) -> bool:
        """Whether candidates are ever pruned."""
        ...

    def ratio(self, features: FeatureBatch) -> NDArray[np.float64]:
        """Fraction ``ρ ∈ [0, 1]`` of the gap ``T − LB`` one expansion gains.

        Row by row: a row's ``ρ`` depends on that row alone, not on the
        batch it comes in (the planners batch rows as they please).
        """
        ...


@dataclass(frozen=True, slots=True)
class Exhaustive:
    """Never prune any candidate, finished or not.

    ``ΔC_p`` — still needed by the scheduler's Case 2 rule — is the optimistic
    one (``ρ = 1``); only pruning is switched off (see ``docs/model.md``).
    """

    name: str = "exhaustive"
    prunes: bool = False

    def ratio(self, features: FeatureBatch) -> NDArray[np.float64]:
        return np.ones(len(features))


@dataclass(frozen=True, slots=True)
class Optimistic:
    """``ρ = 1``: every open node may reach its lower bound."""

    name: str = "optimistic"
    prunes: bool = True

    def ratio(self, features: FeatureBatch) -> NDArray[np.float64]:
        return np.ones(len(features))


#: Rows of a feature matrix whose design matrix is built at once (memory: rows × terms × 8 B).
PREDICT_ROWS = 8192


def poly_terms(n_features: int, degree: int) -> list[tuple[int, ...]]:
    """Monomials of degree at most ``degree`` as tuples of feature indices (``()`` first)."""
    terms: list[tuple[int, ...]] = []
    for d in range(degree + 1):
        terms.extend(itertools.combinations_with_replacement(range(n_features), d))
    return terms


def design_matrix(x: NDArray[np.float64], terms: Sequence[tuple[int, ...]]) -> NDArray[np.float64]:
    """The value of every monomial of ``terms`` at every row of ``x``.

    A term's value is the product of its factors taken left to right
    (``((x_i · x_j) · x_k)``, the constant term 1); a term shorter than the
    longest is padded with factors 1.0, which change no bit. One gather and
    one multiplication per degree, whatever the number of terms.
    """
    index = _term_index(tuple(terms), x.shape[1])
    if index.shape[1] == 0:
        return np.ones((len(x), len(terms)))
    padded = np.empty((len(x), x.shape[1] + 1))
    padded[:, :-1] = x
    padded[:, -1] = 1.0
    out = padded[:, index[:, 0]]
    for d in range(1, index.shape[1]):
        out *= padded[:, index[:, d]]
    return out


@functools.lru_cache(maxsize=64)
def _term_index(terms: tuple[tuple[int, ...], ...], n_features: int) -> NDArray[np.intp]:
    """Per term, its feature indices padded with ``n_features`` (the column of ones)."""
    width = max((len(t) for t in terms), default=0)
    index = np.full((len(terms), width), n_features, dtype=np.intp)
    for k, term in enumerate(terms):
        index[k, : len(term)] = term
    index.setflags(write=False)
    return index


def _index(i: Any) -> int:
    if not isinstance(i, int) or isinstance(i, bool):
        raise TypeError("feature index must be an integer")
    return i


def _coefficient(c: Any) -> float:
    if not isinstance(c, int | float) or isinstance(c, bool):
        raise TypeError("coefficient must be a number")
    x = float(c)
    if not (math.isfinite(x) and abs(x) <= MAX_COEFFICIENT):
        raise ValueError("coefficient out of range")
    return x


@dataclass(frozen=True, slots=True)
class LearnedModel:
    """``ρ̂ = clip(Σ_k c_k Π_{i ∈ term_k} f_i, 0, 1)``, fitted on past planning cases.

    Attributes:
        terms: monomials as tuples of feature indices (``()`` is the constant).
        coefficients: one per term.
        meta: provenance and held-out quality, as stored in the file.
        features: feature name → definition, in model order (the domain's).
    """

    terms: tuple[tuple[int, ...], ...]
    coefficients: tuple[float, ...]
    meta: dict[str, Any]
    features: Mapping[str, str]

    def predict(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``ρ̂`` for an ``(n, k)`` feature matrix, row by row.

        The sum runs over the terms in order, ``((c_0 m_0 + c_1 m_1) + …)``,
        elementwise (not a BLAS product, whose rounding depends on the
        number of rows): a row's value does not depend on its batch.
        """
        y = np.zeros(len(x))
        for lo in range(0, len(x), PREDICT_ROWS):  # bounded memory: rows are independent
            part = y[lo : lo + PREDICT_ROWS]
            with np.errstate(all="ignore"):  # overflow gives inf, and inf is taken as 1 below
                m = design_matrix(x[lo : lo + PREDICT_ROWS], self.terms)
                for k, c in enumerate(self.coefficients):
                    part += c * m[:, k]
        # A value that is not finite must not make costs NaN: ρ̂ = 1 never prunes wrongly.
        y[~np.isfinite(y)] = 1.0
        return np.clip(y, 0.0, 1.0, out=y)

    def to_json(self) -> str:
        doc = {
            "format": MODEL_FORMAT,
            "features": [{"name": k, "definition": v} for k, v in self.features.items()],
            "model": "rho_hat = clip(sum_k coefficient_k * prod_{i in term_k} feature_i, 0, 1)",
            "terms": [list(t) for t in self.terms],
            "coefficients": list(self.coefficients),
            **self.meta,
        }
        return json.dumps(doc, indent=2, allow_nan=False) + "\n"

    @classmethod
    def from_json(
        cls, text: str, features: Mapping[str, str], source: str = "model"
    ) -> LearnedModel:
        """Parse a model file whose features must be ``features`` (names, in order)."""
        if len(text) > MAX_MODEL_BYTES:
            raise ModelError(f"{source}: larger than {MAX_MODEL_BYTES} bytes")
        try:
            doc = json.loads(text.removeprefix(BOM))
        except json.JSONDecodeError as exc:
            raise ModelError(f"{source}: not JSON ({exc})") from None
        except RecursionError:
            raise ModelError(f"{source}: not JSON (nested too deeply)") from None
        except ValueError as exc:  # e.g. an integer past Python's digit limit
            raise ModelError(f"{source}: not a model ({str(exc).splitlines()[0][:200]})") from None
        if not isinstance(doc, dict) or doc.get("format") != MODEL_FORMAT:
            raise ModelError(f"{source}: not a {MODEL_FORMAT} file")
        names = [f.get("name") for f in doc.get("features", []) if isinstance(f, dict)]
        if names != list(features):
            raise ModelError(f"{source}: features must be {list(features)}, got {names}")
        raw_terms, raw_coef = doc.get("terms"), doc.get("coefficients")
        if not (isinstance(raw_terms, list) and isinstance(raw_coef, list)):
            raise ModelError(f"{source}: needs 'terms' and 'coefficients' lists")
        if len(raw_terms) > MAX_TERMS or any(
            not isinstance(t, list) or len(t) > MAX_DEGREE for t in raw_terms
        ):
            raise ModelError(
                f"{source}: at most {MAX_TERMS} terms of at most {MAX_DEGREE} feature indices"
            )
        try:
            terms = tuple(tuple(_index(i) for i in t) for t in raw_terms)
            coef = tuple(_coefficient(c) for c in raw_coef)
        except (TypeError, ValueError, OverflowError):
            raise ModelError(
                f"{source}: terms must be lists of feature indices and coefficients finite "
                f"numbers of magnitude at most {MAX_COEFFICIENT:g}"
            ) from None
        if len(terms) != len(coef) or any(i < 0 or i >= len(features) for t in terms for i in t):
            raise ModelError(f"{source}: terms and coefficients do not match")
        meta = {
            k: v
            for k, v in doc.items()
            if k not in ("format", "features", "model", "terms", "coefficients")
        }
        return cls(terms, coef, meta, dict(features))

    @classmethod
    def load(cls, path: str | Path, features: Mapping[str, str]) -> LearnedModel:
        """Load a model file (at most :data:`MAX_MODEL_BYTES`) over ``features``."""
        return cls.from_json(
            read_bounded(Path(path), MAX_MODEL_BYTES, ModelError, "model "), features, str(path)
        )


@dataclass(frozen=True, slots=True)
class Learned:
    """``ρ̂`` from a :class:`LearnedModel` (the paper's method)."""

    model: LearnedModel
    name: str = "learned"
    prunes: bool = True

    def ratio(self, features: FeatureBatch) -> NDArray[np.float64]:
        return self.model.predict(features.matrix())


# -- fitting from planning cases ----------------------------------------------------


@dataclass(frozen=True, slots=True)
class Cases:
    """Planning cases: features ``x`` (n, k), observed ratios ``rho`` and situation ids."""

    x: NDArray[np.float64]
    rho: NDArray[np.float64]
    situation: NDArray[np.intp]


def fit_learned(
    cases: Cases,
    features: Mapping[str, str],
    *,
    scenario: str,
    seed: int,
    command: str,
    held_out: float = 0.2,
    degree: int = 2,
    meta: Mapping[str, Any] | None = None,
) -> LearnedModel:
    """Least-squares polynomial ``ρ̂`` of degree ``degree``, with its held-out quality.

    Situations are split (not cases): the last ``held_out`` share of situations
    is held out, so held-out cases come from planning problems the model never
    saw. The file records the training (``scenario``, ``seed``, the ``command``
    that rebuilds it) and the held-out mean absolute and RMS errors of the model,
    of the training mean and of ``ρ = 1`` (optimistic).
    """
    n_sit = int(cases.situation.max()) + 1 if len(cases.situation) else 0
    cut = round(n_sit * (1.0 - held_out))
    train = cases.situation < cut
    test = ~train
    terms = poly_terms(cases.x.shape[1], degree)
    coef, *_ = np.linalg.lstsq(design_matrix(cases.x[train], terms), cases.rho[train], rcond=None)
    model = LearnedModel(tuple(terms), tuple(float(c) for c in coef), {}, dict(features))
    y = cases.rho[test]
    mean = float(np.mean(cases.rho[train]))

    def errs(p: NDArray[np.float64]) -> dict[str, float | None]:
        if len(y) == 0:  # nothing held out: no error measured (not an error of 0)
            return {"mae": None, "rmse": None}
        return {
            "mae": round(float(np.mean(np.abs(p - y))), 6),
            "rmse": round(float(np.sqrt(np.mean((p - y) ** 2))), 6),
        }

    info = {
        **(meta or {}),
        "training": {
            "scenario": scenario,
            "cases": len(cases.rho),
            "train_cases": int(train.sum()),
            "held_out_cases": int(test.sum()),
            "situations": n_sit,
            "seed": seed,
            "command": command,
        },
        "held_out": {
            "model": errs(model.predict(cases.x[test])),
            "constant_mean": errs(np.full(len(y), mean)),
            "optimistic": errs(np.ones(len(y))),
            "mean_rho": round(float(np.mean(y)), 6) if len(y) else None,
        },
    }
    return LearnedModel(model.terms, model.coefficients, info, dict(features))


#: Names of the estimators, in registry order; a scenario's ``improvement`` is one of them.
ESTIMATOR_NAMES: tuple[str, ...] = ("exhaustive", "optimistic", "learned")


#: Estimator registry: name → factory(learned model or ``None``).
def _exhaustive(model: LearnedModel | None = None) -> Estimator:
    return Exhaustive()


def _optimistic(model: LearnedModel | None = None) -> Estimator:
    return Optimistic()


def _learned(model: LearnedModel | None = None) -> Estimator:
    if model is None:
        raise ValueError("the learned estimator needs a model")
    return Learned(model)


ESTIMATORS: dict[str, Callable[[LearnedModel | None], Estimator]] = {
    "exhaustive": _exhaustive,
    "optimistic": _optimistic,
    "learned": _learned,
}
assert tuple(ESTIMATORS) == ESTIMATOR_NAMES


def make_estimator(name: str, model: LearnedModel | None = None) -> Estimator:
    """Build an estimator by registry name; ``model`` is used by ``learned`` only."""
    try:
        factory = ESTIMATORS[name]
    except KeyError:
        raise ValueError(f"unknown improvement estimator {name!r}") from None
    return factory(model)
