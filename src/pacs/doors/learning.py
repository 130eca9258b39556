"""Learning the doors world's improvement ratio ``ρ`` (doors spec §5, model §5).

A case is an open node ``n`` before expansion with its observed ratio
``ρ = (T(n) − g(n))/(T(n) − LB(n))``, ``g`` its cost after one one-step search,
and the four features of :mod:`pacs.doors.features`. Situations draw one
``p0 ~ U(0.05, 0.95)`` (rounded to 6 decimals) for all doors, a root among
``S`` and the observation points, and, with probability 1/2, narrow the prior
by one simulated observation from a random observation point that measures
every door (each door keeps its posterior only when that is undecided). The
exhaustive planner generates its candidates and, with fewer than 256 open
nodes, runs one iteration; at most 64 open nodes per situation are sampled and
expanded once. The model is the gate world's: the full quadratic polynomial
(15 terms) fitted by least squares, clipped to ``[0, 1]``, stored in the
:class:`pacs.core.estimators.LearnedModel` JSON format with the doors world's
feature definitions. Held-out cases come from the last 20 % of situations.
"""

from __future__ import annotations

import logging
from importlib import resources

import numpy as np

from pacs.core.estimators import (
    Cases,
    Estimator,
    Exhaustive,
    LearnedModel,
    ModelError,
    fit_learned,
)
from pacs.core.estimators import make_estimator as generic_estimator
from pacs.doors.codec import CODEC
from pacs.doors.features import DOORS_FEATURES, feature_row
from pacs.doors.model import JointBelief, normalise, prior_belief, undecided
from pacs.doors.planner import DoorsPlanner
from pacs.doors.scenario import DoorsScenario
from pacs.doors.search import Searcher
from pacs.sensing import Belief, Status, classify, posterior

log = logging.getLogger(__name__)

#: Situations in a row without a case after which learning gives up.
MAX_BARREN_SITUATIONS = 2000
#: The shipped models: built-in scenario → (file in ``pacs.doors.data``, cases, seed).
#: A scenario of another name uses ``building-small``'s (doors spec §12).
SHIPPED_MODELS: dict[str, tuple[str, int, int]] = {
    "building-small": ("learned-building-small.json", 3000, 0),
    "building": ("learned-building.json", 10000, 0),
}
#: The scenario whose model serves scenarios without one of their own.
DEFAULT_SCENARIO = "building-small"
#: Shipped model of ``building-small``.
DEFAULT_MODEL = SHIPPED_MODELS[DEFAULT_SCENARIO][0]


def _narrowed(
    s: DoorsScenario, searcher: Searcher, b: JointBelief, rng: np.random.Generator
) -> JointBelief:
    y = searcher.points.point(int(rng.integers(len(searcher.points.xy))))
    new = list(b)
    for k, x in enumerate(b):
        assert isinstance(x, Belief)
        w = float(rng.uniform(x.a, x.b))
        e = s.error(k, y)
        m = w + e * (2.0 * float(rng.uniform()) - 1.0)
        if e > 0 and classify(m, e, s.robot_width) is Status.UNDECIDED:
            new[k] = posterior(x, m, e)
    return tuple(new)


def simulate_cases(
    scenario: DoorsScenario, n_cases: int, rng: np.random.Generator, per_situation: int = 64
) -> Cases:
    """Observed improvement ratios of open nodes in random planning situations.

    Raises:
        ModelError: too many situations in a row gave no case.
    """
    xs: list[list[float]] = []
    rhos: list[float] = []
    sits: list[int] = []
    situation = barren = 0
    base = Searcher(scenario)
    while len(rhos) < n_cases:
        if barren >= MAX_BARREN_SITUATIONS:
            raise ModelError(
                f"doors learning: {barren} situations in a row of {scenario.name} gave no case"
            )
        barren += 1
        p0 = round(float(rng.uniform(0.05, 0.95)), 6)
        s = scenario.with_p0(p0)
        searcher = Searcher(s)
        pts = searcher.points
        roots = [s.start] + [pts.point(i) for i in range(len(pts.xy))]
        root = roots[int(rng.integers(len(roots)))]
        b = prior_belief(s)
        if rng.uniform() < 0.5:
            b = _narrowed(s, base, b, rng)
        b = normalise(s, root, b)
        if not undecided(b):
            continue
        planner = DoorsPlanner(s, root, b, Exhaustive(), searcher)
        planner.generate()
        opens = [n for c in planner.candidates for n in c.open]
        if not opens:
            continue
        if len(opens) < 4 * per_situation:
            planner.iterate()
            opens = [n for c in planner.candidates for n in c.open]
        if not opens:
            continue
        ids = np.sort(rng.choice(len(opens), size=min(per_situation, len(opens)), replace=False))
        got = 0
        for i in ids.tolist():
            n = opens[i]
            z = pts.point(n.point)
            g = searcher.search(z, n.belief).cost
            gap = n.tentative - n.lower
            if not gap > 0:
                continue
            row = feature_row(s, z, n.belief)
            xs.append(row)
            rhos.append((n.tentative - g) / gap)
            sits.append(situation)
            got += 1
        if got:
            barren = 0
            situation += 1
    return Cases(
        np.asarray(xs[:n_cases], dtype=np.float64),
        np.asarray(rhos[:n_cases], dtype=np.float64),
        np.asarray(sits[:n_cases], dtype=np.intp),
    )


def learn_model(
    scenario: DoorsScenario, n_cases: int = 20000, seed: int = 0, held_out: float = 0.2
) -> LearnedModel:
    """Fit the learned estimator from simulated cases (deterministic for a seed)."""
    cases = simulate_cases(scenario, n_cases, np.random.default_rng(seed))
    return fit_learned(
        cases,
        DOORS_FEATURES,
        scenario=scenario.name,
        seed=seed,
        command=f"pacs learn --scenario {scenario.name} --cases {n_cases} --seed {seed}",
        held_out=held_out,
        meta={"domain": "doors"},
    )


def model_json(model: LearnedModel) -> str:
    """The model file text, with the doors world's feature definitions."""
    return model.to_json()


def shipped_for(scenario: str) -> str:
    """The built-in scenario whose shipped model serves ``scenario`` (by name)."""
    return scenario if scenario in SHIPPED_MODELS else DEFAULT_SCENARIO


def load_default(scenario: str = DEFAULT_SCENARIO) -> LearnedModel:
    """The model shipped for ``scenario`` (``building-small``'s if it has none)."""
    name = SHIPPED_MODELS[shipped_for(scenario)][0]
    text = resources.files("pacs.doors.data").joinpath(name).read_text("utf-8")
    return LearnedModel.from_json(text, DOORS_FEATURES, name)


def shipped_model(scenario: str = DEFAULT_SCENARIO) -> str:
    """Refit the file text of ``scenario``'s shipped model with its cases and seed."""
    _, cases, seed = SHIPPED_MODELS[scenario]
    return model_json(learn_model(CODEC.builtin(scenario), cases, seed))


if __name__ == "__main__":  # python -m pacs.doors.learning rewrites the shipped models
    for _name, (_file, _, _) in SHIPPED_MODELS.items():
        out = resources.files("pacs.doors.data").joinpath(_file)
        with resources.as_file(out) as path:
            path.write_text(shipped_model(_name), encoding="utf-8")


def make_estimator(
    name: str, model: LearnedModel | None = None, scenario: str = DEFAULT_SCENARIO
) -> Estimator:
    """An estimator by name; ``learned`` uses ``model`` or the one shipped for ``scenario``."""
    if name == "learned" and model is None:
        model = load_default(scenario)
    return generic_estimator(name, model if name == "learned" else None)
