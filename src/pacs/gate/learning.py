"""Learning the improvement ratio ``ρ`` from simulated planning cases (model §5).

A case is an open node before expansion with its observed ratio
``ρ = (T − g)/(T − LB)``, ``g`` its cost after one one-step search. Cases come
from planning runs on randomly drawn situations; :func:`learn_model` fits the
:class:`~pacs.core.estimators.LearnedModel` and reports its held-out error.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pacs.core.estimators import (
    Cases,
    Exhaustive,
    LearnedModel,
    ModelError,
    fit_learned,
)
from pacs.gate.features import FEATURES
from pacs.gate.planner import Planner
from pacs.gate.scenario import Scenario
from pacs.gate.search import SearchSpace
from pacs.sensing import Belief, Status, classify, posterior

#: Planning situations in a row without a single case after which learning gives up.
MAX_BARREN_SITUATIONS = 2000


def simulate_cases(
    scenario: Scenario, n_cases: int, rng: np.random.Generator, per_situation: int = 64
) -> Cases:
    """Observed improvement ratios of open nodes in randomly drawn planning situations.

    A situation draws ``p0 ~ U(0.05, 0.95)``, a root among the start and the
    observation points, and a belief: the prior of ``p0`` narrowed, with
    probability 1/2, by one simulated observation from a random observation
    point (kept only while undecided). The planner generates the candidates and
    runs one iteration; open nodes of both levels are sampled (at most
    ``per_situation``), each expanded once by a one-step search to give
    ``ρ = (T − g)/(T − LB)``.
    """
    xs: list[NDArray[np.float64]] = []
    rhos: list[NDArray[np.float64]] = []
    sits: list[NDArray[np.intp]] = []
    total = 0
    situation = 0
    barren = 0  # situations in a row that gave no case
    space = SearchSpace(scenario)  # the search space does not depend on p0
    while total < n_cases:
        if barren >= MAX_BARREN_SITUATIONS:
            raise ModelError(
                f"pacs learn: {barren} planning situations in a row of scenario {scenario.name} "
                f"gave no open node to learn from ({total} of {n_cases} cases so far): every "
                f"plan is decided at once (a perfect sensor, error_coefficient = 0, a tiny "
                f"reobserve_ratio or a coarse grid_spacing?)"
            )
        barren += 1
        p0 = float(rng.uniform(0.05, 0.95))
        scen = scenario.with_p0(round(p0, 6))
        a0, b0 = scen.prior()
        belief = Belief(a0, b0)
        roots = [scen.start] + [space.point(i) for i in range(space.n_points)]
        root = roots[int(rng.integers(len(roots)))]
        if rng.uniform() < 0.5:
            w = float(rng.uniform(a0, b0))
            y = space.point(int(rng.integers(space.n_points)))
            e = space.error_at(y)
            m = w + e * (2.0 * float(rng.uniform()) - 1.0)
            if e > 0 and classify(m, e, scen.robot.width) is Status.UNDECIDED:
                belief = posterior(belief, m, e)
        if belief.status(scen.robot.width) is not Status.UNDECIDED:
            continue
        planner = Planner(space, root, belief, Exhaustive(), share_searches=False)
        planner.generate()
        if not planner.has_open():
            continue
        if planner.open_nodes() < 4 * per_situation:
            planner.iterate()
        n = planner.nodes
        ids = np.flatnonzero(n.choice == -2)
        if len(ids) == 0:
            continue
        ids = rng.choice(ids, size=min(per_situation, len(ids)), replace=False)
        ids.sort()
        pt, a, b = n.pt[ids], n.a[ids], n.b[ids]
        lays = [space.layout(space.point(i)) for i in pt.tolist()]
        res = space.search(lays, a, b)
        pp = (b - space.w_r) / (b - a)
        gap = space.t_obs + (1.0 - pp) * space.gap_slope[pt]
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = (n.tent[ids] - res.cost) / gap
        feats = np.stack(
            [
                (b - a) / scen.gate_width.prior_range,
                pp,
                space.error[pt] / (b - a),
                space.d_gate[pt] / space.start_to_gate,
            ],
            axis=1,
        )
        # A zero gap (t_obs = 0 at a sure node) gives no ratio: such cases teach nothing.
        finite = np.isfinite(rho) & np.all(np.isfinite(feats), axis=1)
        if not finite.any():
            continue
        feats, rho = feats[finite], rho[finite]
        barren = 0
        xs.append(feats)
        rhos.append(rho)
        sits.append(np.full(len(rho), situation, dtype=np.intp))
        total += len(rho)
        situation += 1
    x = np.concatenate(xs)[:n_cases]
    return Cases(x, np.concatenate(rhos)[:n_cases], np.concatenate(sits)[:n_cases])


def learn_model(
    scenario: Scenario, n_cases: int = 20000, seed: int = 0, held_out: float = 0.2
) -> LearnedModel:
    """Fit the learned estimator from simulated cases; report held-out error.

    Deterministic for a seed (:func:`pacs.core.estimators.fit_learned`).
    """
    cases = simulate_cases(scenario, n_cases, np.random.default_rng(seed))
    return fit_learned(
        cases,
        FEATURES,
        scenario=scenario.name,
        seed=seed,
        command=f"pacs learn --scenario {scenario.name} --cases {n_cases} --seed {seed}",
        held_out=held_out,
    )
