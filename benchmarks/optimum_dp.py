"""The exact optimum of the gate world's planning model, and exact policy evaluation.

The planning model is the one of ``docs/model.md`` §2–4: an OR node is a robot
position ``x`` with an undecided belief ``[a, b]``; its options are *detour now*
(cost ``detour(x)``) and *observe at z* for every successor ``z`` of ``x``, whose
cost is ``|xz|/v + t_obs + P_imp·detour(z) + P_pass·gate(z) + Σ_j P_j·V(z, I_j)``.
:func:`optimum` solves this recursion exactly (memoised over
``(point, a, b)`` with exact floats; no tentative plans, no pruning, no anytime
cut-off). Every geometric and sensing quantity — the lattice, the successors,
``e(z)``, the outcomes and their bins, ``gate``/``detour`` times — comes from
pacs itself, so the optimum is over exactly the model pacs plans in.

:func:`policy_value` evaluates any policy (a function of position and belief)
exactly over all outcomes of the same model, and :class:`PacsSequentialPolicy`
is the policy that ``pacs run --mode sequential`` executes: at every undecided
state it plans from scratch with the modelled clock, refines while the §6 rule
(with ``D_a* = 0``) says so, then takes ``fp*``'s first action.
:func:`execute` runs a policy on the draws of ``pacs run`` (model §9).

Every import of pacs is here, so a move of pacs's modules is fixed in one place.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from pacs import Belief, GateDomain, Scenario, load_scenario, outcomes, parse_scenario, run_trial
from pacs.core.clocks import ModelledClock
from pacs.core.scheduler import decide

__all__ = [
    "Action",
    "Belief",
    "Execution",
    "GateDomain",
    "Optimum",
    "PacsChoice",
    "PacsSequentialPolicy",
    "Policy",
    "Scenario",
    "execute",
    "load_scenario",
    "optimum",
    "parse_scenario",
    "policy_value",
    "run_trial",
]

Point = tuple[float, float]
Key = tuple[float, float, float, float]  # (x, y, a, b): exact floats


@dataclass(frozen=True, slots=True)
class Action:
    """One option of an OR node (model §4).

    Attributes:
        kind: ``"detour"`` (*detour now*) or ``"observe"`` (*observe at target*).
        target: the observation point (cm); ``E`` for *detour now*.
    """

    kind: Literal["detour", "observe"]
    target: Point


#: A policy: the action taken at position ``x`` (cm) with undecided belief ``[a, b]``.
Policy = Callable[[Point, Belief], Action]


def _key(x: Point, belief: Belief) -> Key:
    return (float(x[0]), float(x[1]), float(belief.a), float(belief.b))


class _Model:
    """The model's quantities at a node, all taken from pacs (model §2–4)."""

    def __init__(self, domain: GateDomain) -> None:
        self.domain = domain
        s = domain.scenario
        self.space = domain.space
        self.v = s.robot.max_speed
        self.t_obs = s.sensor.observation_time
        self.w_r = s.robot.width
        self.delta = s.planner.granularity
        self.entrance = s.detour_entrance

    def detour(self, p: Point) -> float:
        """``detour(p) = (|pE| + L)/v`` (s)."""
        return self.domain.scenario.detour_time(p)

    def gate(self, p: Point) -> float:
        """``gate(p) = (|pG| + |GD|)/v`` (s)."""
        return self.domain.scenario.gate_time(p)

    def successors(self, x: Point) -> list[Point]:
        """Successors of ``x`` in (x, y) order (model §4)."""
        sp = self.space
        return [sp.point(int(i)) for i in sp.successors(x)]

    def observe_terms(
        self, x: Point, z: Point, belief: Belief
    ) -> tuple[float, list[tuple[float, Belief]]]:
        """Fixed part of *observe at z* (s) and its undecided outcomes ``(P_j, I_j)``."""
        out = outcomes(belief, self.space.error_at(z), self.w_r, self.delta)
        fixed = (
            math.dist(x, z) / self.v
            + self.t_obs
            + out.p_impassable * self.detour(z)
            + out.p_pass * self.gate(z)
        )
        kids = [
            (float(p), Belief(float(lo), float(hi)))
            for p, (lo, hi) in zip(out.p_bins.tolist(), out.beliefs.tolist(), strict=True)
        ]
        return fixed, kids


class Optimum:
    """Memoised Bellman recursion ``V*(x, I)`` over the §4 AND-OR model.

    Args:
        domain: the gate world (its search space supplies the lattice).
    """

    def __init__(self, domain: GateDomain) -> None:
        self.model = _Model(domain)
        self._v: dict[Key, tuple[float, Action]] = {}

    @property
    def states(self) -> int:
        """Distinct (point, belief) OR nodes solved so far."""
        return len(self._v)

    def q_values(self, x: Point, belief: Belief) -> list[tuple[Action, float]]:
        """``Q*(x, I, option)`` (s) for *detour now*, then each successor in (x, y) order."""
        m = self.model
        q: list[tuple[Action, float]] = [(Action("detour", m.entrance), m.detour(x))]
        for z in m.successors(x):
            fixed, kids = m.observe_terms(x, z, belief)
            q.append((Action("observe", z), fixed + sum(p * self.value(z, b) for p, b in kids)))
        return q

    def _solve(self, x: Point, belief: Belief) -> tuple[float, Action]:
        key = _key(x, belief)
        hit = self._v.get(key)
        if hit is None:
            best_a, best_c = Action("detour", self.model.entrance), math.inf
            for a, c in self.q_values(x, belief):
                if c < best_c:  # ties to the earliest option, as the planner's order
                    best_a, best_c = a, c
            if not math.isfinite(best_c):
                raise ArithmeticError(f"non-finite optimum at {key}")
            hit = (best_c, best_a)
            self._v[key] = hit
        return hit

    def value(self, x: Point, belief: Belief) -> float:
        """``V*(x, I)``: the expected time to ``D`` of the best policy (s)."""
        return self._solve(x, belief)[0]

    def action(self, x: Point, belief: Belief) -> Action:
        """An optimal action at ``(x, I)`` (the earliest on ties): a :data:`Policy`."""
        return self._solve(x, belief)[1]


def optimum(scenario: Scenario, root: Point | None = None, belief: Belief | None = None) -> float:
    """The exact optimal expected time to ``D`` (s) from ``root`` with ``belief``.

    Pure: builds its own search space. Defaults: the scenario's start and prior.
    """
    solver = Optimum(GateDomain(scenario))
    x = scenario.start if root is None else root
    return solver.value(x, Belief(*scenario.prior()) if belief is None else belief)


def policy_value(domain: GateDomain, policy: Policy, x: Point, belief: Belief) -> float:
    """Exact expected time to ``D`` (s) of ``policy`` from ``(x, I)`` under the model.

    Recurses through every undecided outcome (memoised on the state).
    """
    m = _Model(domain)
    memo: dict[Key, float] = {}

    def value(x: Point, belief: Belief) -> float:
        key = _key(x, belief)
        if key not in memo:
            act = policy(x, belief)
            if act.kind == "detour":
                memo[key] = m.detour(x)
            else:
                fixed, kids = m.observe_terms(x, act.target, belief)
                memo[key] = fixed + sum(p * value(act.target, b) for p, b in kids)
        return memo[key]

    return value(x, belief)


@dataclass(frozen=True, slots=True)
class PacsChoice:
    """What pacs's sequential planner commits to at one state.

    Attributes:
        action: ``fp*``'s first action.
        plan_cost: ``C_fp*`` after the stopping rule (s).
        nodes: nodes searched.
    """

    action: Action
    plan_cost: float
    nodes: int


class PacsSequentialPolicy:
    """The policy of ``pacs run --mode sequential`` (modelled clock), memoised.

    At each state it builds a planner, runs the initial FSS computation, then
    prunes and iterates while :func:`pacs.scheduler.decide` (``awp=False``)
    refines — the loop of the simulator with ``D_a* = 0`` — and takes ``fp*``.

    Args:
        domain: the gate world with the estimator to use.
    """

    def __init__(self, domain: GateDomain) -> None:
        self.domain = domain
        self.clock = ModelledClock(domain.planning.node_time)
        self.choices: dict[Key, PacsChoice] = {}

    def choice(self, x: Point, belief: Belief) -> PacsChoice:
        """The committed plan at ``(x, I)``."""
        key = _key(x, belief)
        hit = self.choices.get(key)
        if hit is None:
            d = self.domain
            planner = d.planner(x, belief)
            nodes = planner.generate()
            while True:
                planner.prune(x)
                dec = decide(
                    planner, x, self.clock, awp=False, speed=d.speed, r_min=d.min_turning_radius
                )
                if not dec.refines:
                    break
                nodes += planner.iterate()
            act = d.action(planner, x)
            kind: Literal["detour", "observe"] = "detour" if act.kind == "commit" else "observe"
            hit = PacsChoice(Action(kind, act.target), dec.best_cost, nodes)
            self.choices[key] = hit
        return hit

    def __call__(self, x: Point, belief: Belief) -> Action:
        return self.choice(x, belief).action


@dataclass(frozen=True, slots=True)
class Execution:
    """One policy run on a trial's draws: travel + observation time to ``D`` (s)."""

    time: float
    route: str
    observations: int


def execute(domain: GateDomain, policy: Policy, seed: int) -> Execution:
    """Run ``policy`` on the draws of ``pacs run --seed seed`` (model §9), no planning time.

    ``W = rng.uniform(a0, b0)`` first, then one ``rng.uniform()`` per observation;
    measurements are interpreted by pacs (decided, or the bin's ``I_j``).
    """
    m = _Model(domain)
    rng = np.random.default_rng(seed)
    truth = domain.draw_truth(rng, None)
    x, belief = domain.start(), domain.initial_state()
    t, n_obs = 0.0, 0
    while True:
        act = policy(x, belief)
        if act.kind == "detour":
            return Execution(t + m.detour(x), "detour", n_obs)
        z = act.target
        t += math.dist(x, z) / m.v + m.t_obs
        n_obs += 1
        obs = domain.observe(z, belief, truth, rng)
        if obs.route == "gate":
            return Execution(t + m.gate(z), "gate", n_obs)
        if obs.route == "detour":
            return Execution(t + m.detour(z), "detour", n_obs)
        assert isinstance(obs.state, Belief)
        x, belief = z, obs.state
