"""The gate world (``docs/model.md`` §2–3, §9) as a pomdp_py POMDP.

The peer a robotics researcher would reach for instead of pacs: the same
geometry, sensing, seeds and draws, solved by pomdp_py's general-purpose
PO-UCT and POMCP. Modelling choices (every difference from pacs's planning
model, model §3–4):

- **State** ``(x, W, M, route)``: the robot's position ``x`` (cm, observed), the
  true width ``W`` (cm, hidden), the last measurement ``M`` (cm) and the route
  once decided (``"gate"``/``"detour"``; then the state is absorbing). ``M`` is
  part of the state because pomdp_py samples the transition and the
  observation separately and the reward of an observation (whether it ends
  with the gate or the detour leg) depends on the noise draw.
- **Actions**: *detour now* and *observe at z* for every successor ``z`` of ``x``
  — pacs's lattice and successor rule (model §4), taken from pacs. A decided
  state has the single action *stop* (reward 0).
- **Transition**: *observe at z* moves to ``z`` and measures
  ``M = W + e(z)(2u − 1)``, ``u ~ U(0, 1)``; the route is decided by pacs's
  rule on ``M`` and ``e(z)`` (model §3). *Detour now* decides the detour.
- **Observation**: the outcome (``pass``, ``impassable``, ``undecided``) and,
  when undecided, the index of the ``δ``-bin of ``U`` that holds ``M`` — the
  discretisation pacs plans with. pomdp_py's trees need a discrete
  observation; the measured width itself would never repeat.
- **Reward**: minus the elapsed time (s): ``−(|xz|/v + t_obs)`` per
  observation, plus ``−gate(z)`` or ``−detour(z)`` when it decides; *detour
  now* costs ``−detour(x)``. Undiscounted (``γ = 1``).
- **Belief**: PO-UCT samples from the exact posterior given the real
  measurements — ``W`` uniform on ``[a0, b0] ∩ ⋂_k [M_k − e_k, M_k + e_k]`` — which
  is finer than pacs's, which continues from the bin's predicted interval
  ``I_j``. POMCP carries pomdp_py's particle set (the prior, then the tree's
  particles, reinvigorated by pomdp_py); on particle deprivation (a real
  observation never simulated) it restarts from particles of the exact
  posterior, and the run counts it.
- **Termination**: pomdp_py has no terminal states; a decided state is
  absorbing with reward 0, and the search depth is the longest chain of
  successors plus one, so every plan can end.
- **Randomness**: the world's draws are pacs's (``numpy.random.default_rng(seed)``:
  ``W`` first, then one ``u`` per real observation, model §9); the search uses
  Python's :mod:`random` (as pomdp_py does), seeded with the trial seed.

Every import of pacs is here, so a move of pacs's modules is fixed in one place.
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pomdp_py

from pacs import GateDomain, Status, classify, load_scenario, run_trial
from pacs.sensing import measurement_bin

__all__ = [
    "GateAction",
    "GateDomain",
    "GateModel",
    "GateObservation",
    "GateState",
    "PeerRun",
    "load_scenario",
    "replay",
    "run_peer",
    "run_trial",
]

Point = tuple[float, float]
Algorithm = Literal["pouct", "pomcp"]


@dataclass(frozen=True, slots=True)
class GateState(pomdp_py.State):
    """A world state.

    Attributes:
        x: robot position (cm).
        width: the true gate width ``W`` (cm).
        measurement: the last measurement ``M`` (cm), NaN before the first.
        route: ``"gate"`` or ``"detour"`` once decided, else ``""``.
    """

    x: Point
    width: float
    measurement: float = math.nan
    route: str = ""

    def __deepcopy__(self, memo: dict[int, object]) -> GateState:
        return self  # immutable


@dataclass(frozen=True, slots=True)
class GateAction(pomdp_py.Action):
    """*detour now*, *observe at target*, or *stop* (decided states only).

    Attributes:
        kind: ``"detour"``, ``"observe"`` or ``"stop"``.
        target: the observation point (cm); ``(0, 0)`` otherwise.
    """

    kind: Literal["detour", "observe", "stop"]
    target: Point = (0.0, 0.0)

    def __deepcopy__(self, memo: dict[int, object]) -> GateAction:
        return self  # immutable


@dataclass(frozen=True, slots=True)
class GateObservation(pomdp_py.Observation):
    """An observation's outcome and, when undecided, its bin index (model §3).

    Attributes:
        outcome: ``"pass"``, ``"impassable"``, ``"undecided"`` or ``"none"``
            (after *detour now* or *stop*).
        bin: the bin of ``U`` holding ``M`` when undecided, else -1.
    """

    outcome: str
    bin: int = -1

    def __deepcopy__(self, memo: dict[int, object]) -> GateObservation:
        return self  # immutable


STOP = GateAction("stop")
NONE = GateObservation("none")


class GateModel:
    """The world's quantities (all from pacs) and the pieces of the pomdp_py agent.

    Args:
        domain: the gate world.
    """

    def __init__(self, domain: GateDomain) -> None:
        self.domain = domain
        s = domain.scenario
        self.scenario = s
        self.v = s.robot.max_speed
        self.t_obs = s.sensor.observation_time
        self.w_r = s.robot.width
        self.delta = s.planner.granularity
        self._succ: dict[Point, tuple[GateAction, ...]] = {}
        self._err: dict[Point, float] = {}
        self.depth = self._longest_chain(s.start) + 1

    def error(self, z: Point) -> float:
        """``e(z)`` (cm), memoised."""
        e = self._err.get(z)
        if e is None:
            e = self._err[z] = self.domain.space.error_at(z)
        return e

    def actions(self, x: Point) -> tuple[GateAction, ...]:
        """*Detour now*, then *observe at z* for the successors of ``x`` in (x, y) order."""
        acts = self._succ.get(x)
        if acts is None:
            sp = self.domain.space
            pts = [sp.point(int(i)) for i in sp.successors(x)]
            acts = (GateAction("detour"), *(GateAction("observe", p) for p in pts))
            self._succ[x] = acts
        return acts

    def _longest_chain(self, x: Point) -> int:
        memo: dict[Point, int] = {}

        def longest(p: Point) -> int:
            if p not in memo:
                kids = [a.target for a in self.actions(p) if a.kind == "observe"]
                memo[p] = 1 + max((longest(z) for z in kids if z != p), default=0)
            return memo[p]

        return longest(x)

    def step(self, s: GateState, a: GateAction, u: float) -> tuple[GateState, float]:
        """Next state and reward (−s) of ``a`` in ``s`` with the noise draw ``u``."""
        if s.route or a.kind == "stop":
            return s, 0.0
        sc = self.scenario
        if a.kind == "detour":
            return GateState(s.x, s.width, s.measurement, "detour"), -sc.detour_time(s.x)
        z = a.target
        e = self.error(z)
        m = s.width + e * (2.0 * u - 1.0)
        cost = math.dist(s.x, z) / self.v + self.t_obs
        status = classify(m, e, self.w_r)
        if status is Status.PASSABLE:
            return GateState(z, s.width, m, "gate"), -(cost + sc.gate_time(z))
        if status is Status.IMPASSABLE:
            return GateState(z, s.width, m, "detour"), -(cost + sc.detour_time(z))
        return GateState(z, s.width, m, ""), -cost

    def observation(self, s_next: GateState, a: GateAction) -> GateObservation:
        """The (deterministic) observation of arriving in ``s_next`` by ``a``."""
        if a.kind != "observe":
            return NONE
        if s_next.route == "gate":
            return GateObservation("pass")
        if s_next.route == "detour":
            return GateObservation("impassable")
        j = measurement_bin(s_next.measurement, self.error(a.target), self.w_r, self.delta)
        return GateObservation("undecided", j)

    def agent(self, belief: pomdp_py.GenerativeDistribution) -> pomdp_py.Agent:
        """A pomdp_py agent on this model (black-box generative model, random rollouts)."""
        return pomdp_py.Agent(belief, _Policy(self), blackbox_model=_Blackbox(self))


class _Blackbox(pomdp_py.BlackboxModel):
    def __init__(self, model: GateModel) -> None:
        self.model = model

    def sample(
        self, state: GateState, action: GateAction
    ) -> tuple[GateState, GateObservation, float, int]:
        s2, r = self.model.step(state, action, random.random())
        return s2, self.model.observation(s2, action), r, 1  # one step (no macro actions)


class _Policy(pomdp_py.RolloutPolicy):
    """Valid actions from the history (the position is the last observation point)."""

    def __init__(self, model: GateModel) -> None:
        self.model = model

    def get_all_actions(
        self, state: GateState | None = None, history: tuple = ()
    ) -> Sequence[GateAction]:
        if history:
            a, o = history[-1]
            if o.outcome != "undecided":
                return (STOP,)
            return self.model.actions(a.target)
        if state is not None:
            return (STOP,) if state.route else self.model.actions(state.x)
        return self.model.actions(self.model.scenario.start)

    def rollout(self, state: GateState, history: tuple = ()) -> GateAction:
        if state.route:
            return STOP
        return random.choice(self.model.actions(state.x))


class IntervalBelief(pomdp_py.GenerativeDistribution):
    """The exact posterior: ``W`` uniform on ``[a, b]`` at a known position."""

    def __init__(self, x: Point, a: float, b: float) -> None:
        self.x, self.a, self.b = x, a, b

    def random(self) -> GateState:
        return GateState(self.x, random.uniform(self.a, self.b))

    def mpe(self) -> GateState:
        return GateState(self.x, (self.a + self.b) / 2.0)


@dataclass(frozen=True, slots=True)
class PeerRun:
    """One peer trial on pacs's draws.

    Attributes:
        seed: the trial seed.
        time: travel + observation time to ``D`` (s).
        route: ``"gate"`` or ``"detour"``.
        observations: the observation points (cm), in order.
        decisions: planner calls.
        cpu: CPU seconds spent planning (process time).
        deprivations: POMCP particle deprivations (restarts from the exact posterior).
    """

    seed: int
    time: float
    route: str
    observations: tuple[Point, ...]
    decisions: int
    cpu: float
    deprivations: int


def _particles(x: Point, a: float, b: float, n: int) -> pomdp_py.Particles:
    return pomdp_py.Particles([GateState(x, random.uniform(a, b)) for _ in range(n)])


def run_peer(
    model: GateModel, algorithm: Algorithm, sims: int, c: float, seed: int, particles: int = 1000
) -> PeerRun:
    """Run PO-UCT or POMCP on the draws of ``pacs run --seed seed`` (model §9).

    Args:
        model: the world.
        algorithm: ``"pouct"`` (exact interval belief) or ``"pomcp"`` (particles).
        sims: simulations per decision.
        c: UCB1 exploration constant (s).
        seed: trial seed (world draws and search randomness).
        particles: POMCP's particle count.
    """
    random.seed(seed)
    rng = np.random.default_rng(seed)
    width = model.domain.draw_truth(rng, None)
    a, b = model.scenario.prior()
    x = model.scenario.start
    belief = IntervalBelief(x, a, b) if algorithm == "pouct" else _particles(x, a, b, particles)
    agent = model.agent(belief)
    kw = {
        "max_depth": model.depth,
        "num_sims": sims,
        "planning_time": -1.0,
        "discount_factor": 1.0,
        "exploration_const": c,
        "rollout_policy": agent.policy_model,
    }
    planner = pomdp_py.POUCT(**kw) if algorithm == "pouct" else pomdp_py.POMCP(**kw)
    state = GateState(x, width)
    total, obs_pts, decisions, cpu, depr = 0.0, [], 0, 0.0, 0
    while not state.route:
        t0 = time.process_time()
        act = planner.plan(agent)
        cpu += time.process_time() - t0
        decisions += 1
        u = float(rng.uniform()) if act.kind == "observe" else 0.0
        state, r = model.step(state, act, u)
        total -= r
        if act.kind != "observe":
            break
        obs_pts.append(act.target)
        o = model.observation(state, act)
        if state.route:
            break
        e = model.error(act.target)
        a, b = max(a, state.measurement - e), min(b, state.measurement + e)
        agent.update_history(act, o)
        t0 = time.process_time()
        if algorithm == "pouct":
            planner.update(agent, act, o)
            agent.set_belief(IntervalBelief(state.x, a, b))
        else:
            try:
                planner.update(agent, act, o)
            except ValueError:  # "Particle deprivation": o never simulated
                depr += 1
                agent.set_belief(_particles(state.x, a, b, particles))
                agent.tree = None
        cpu += time.process_time() - t0
    if not math.isfinite(total):
        raise ArithmeticError(f"non-finite execution time on seed {seed}")
    return PeerRun(seed, total, state.route, tuple(obs_pts), decisions, cpu, depr)


def replay(model: GateModel, seed: int, points: Sequence[Point]) -> tuple[float, str]:
    """Feed a sequence of observation points through the peer's model on seed ``seed``'s draws.

    Observes at each point in turn (one ``u`` each, after ``W``), and takes
    *detour now* if the route is still undecided at the end.

    Returns:
        Total travel + observation time to ``D`` (s) and the route.
    """
    rng = np.random.default_rng(seed)
    state = GateState(model.scenario.start, model.domain.draw_truth(rng, None))
    total = 0.0
    for z in points:
        if state.route:
            raise ValueError(f"seed {seed}: observation at {z} after the route was decided")
        state, r = model.step(
            state, GateAction("observe", (float(z[0]), float(z[1]))), float(rng.uniform())
        )
        total -= r
    if not state.route:
        state, r = model.step(state, GateAction("detour"), 0.0)
        total -= r
    return total, state.route
