"""A minimal example domain through the public API only: is the door ahead open?

From (0, 0) to (400, 0) through a door at (200, 0) if open (p = 0.5), else by a
detour (entrance (0, 150), 700 cm). Seen from distance d, the door is unsure
with probability min(1, d / 250), else seen as it is. The anytime planner ranks
observation points on the way to the door, one more per iteration.
Run: ``python examples/door.py`` (every mode, then ``check_domain``).
"""

import math

import numpy as np

from pacs import (
    MODES,
    Action,
    ActionKind,
    Body,
    Observation,
    PlanningConfig,
    Point,
    Prediction,
    PreFss,
    Segment,
    check_domain,
    run_trial,
)

DOOR, GOAL, DETOUR = (200.0, 0.0), (400.0, 0.0), (0.0, 150.0)
DETOUR_LEN, SPEED, T_OBS = 700.0, 20.0, 1.0  # cm, cm/s, s
_ROUTE = {True: "door", False: "detour"}


def unsure(at: Point) -> float:
    return min(1.0, math.dist(at, DOOR) / 250.0)


class DoorPlanner:
    def __init__(self, x: Point, p_open: float) -> None:
        self.p = p_open
        self.points = [
            (x[0] + f * (DOOR[0] - x[0]), x[1] + f * (DOOR[1] - x[1]))
            for f in (0, 0.25, 0.5, 0.75, 1)
        ]
        self.done = 0  # candidates evaluated so far

    def _decided(self, y: Point) -> float:  # expected time to the goal once the door is known
        return (
            self.p * (math.dist(y, DOOR) + 200.0) / SPEED
            + (1 - self.p) * (math.dist(y, DETOUR) + DETOUR_LEN) / SPEED
        )

    def cost(self, y: Point, x: Point) -> float:
        q = unsure(y)
        again = math.dist(y, DOOR) / SPEED + T_OBS + self._decided(DOOR)
        return math.dist(x, y) / SPEED + T_OBS + (1 - q) * self._decided(y) + q * again

    def detour_cost(self, x: Point) -> float:
        return (math.dist(x, DETOUR) + DETOUR_LEN) / SPEED

    def initial_nodes(self) -> int:
        return 2

    def generate(self, near: Segment | None = None) -> int:
        self.done = 2
        return 2

    def iterate(self) -> int:
        self.done += 1
        return 1

    def prune(self, x: Point) -> int:
        return 0

    def has_open(self) -> bool:
        return self.done < len(self.points)

    def min_next_nodes(self) -> int:
        return self.next_nodes()

    def next_nodes(self) -> int:
        return 1 if self.has_open() else 0

    def fss(self) -> np.ndarray:
        return np.array([*self.points[: self.done], DETOUR], dtype=float)

    def pre_fss(self) -> PreFss:  # before generate(): its candidates' subgoals and costs
        x = self.points[0]
        pts = [*self.points[:2], DETOUR]
        costs = [self.cost(y, x) for y in self.points[:2]] + [self.detour_cost(x)]
        return PreFss(np.array(pts, dtype=float), np.array(costs))

    def best_target(self, x: Point) -> Point:
        options = self.points[: self.done]
        y = min(options, key=lambda p: self.cost(p, x))
        return DETOUR if self.detour_cost(x) < self.cost(y, x) else y

    def best_cost(self, x: Point) -> float:
        return min([self.detour_cost(x)] + [self.cost(y, x) for y in self.points[: self.done]])

    def costs(self, x: Point) -> np.ndarray:  # optional: each candidate's cost, in fss() order
        return np.array([*(self.cost(y, x) for y in self.points[: self.done]), self.detour_cost(x)])

    def min_new_cost(self, x: Point) -> float:
        rest = [self.cost(y, x) for y in self.points[self.done :]]
        return min(rest) if rest else math.inf


class DoorDomain:
    """A ``Domain[float, bool, DoorPlanner]``: state P(open), truth open."""

    body = Body(speed=SPEED, min_turning_radius=50.0, observation_time=T_OBS)

    def __init__(self, p_open: float = 0.5, planning: PlanningConfig | None = None) -> None:
        self.p_open = p_open
        # How it is planned: here only the clock and τ (s/node) matter.
        self.planning = planning or PlanningConfig(node_time=0.05)

    def start(self) -> Point:
        return (0.0, 0.0)

    def initial_state(self) -> float:
        return self.p_open

    def draw_truth(self, rng: np.random.Generator, fixed: bool | None) -> bool:
        is_open = bool(rng.uniform() < self.p_open)
        return is_open if fixed is None else fixed

    def truth_fields(self, truth: bool | None) -> dict[str, object]:
        return {"door_open": math.nan if truth is None else float(truth)}

    def planner(self, position: Point, state: float) -> DoorPlanner:
        return DoorPlanner(position, state)

    def action(self, planner: DoorPlanner, x: Point) -> Action:
        y = planner.best_target(x)
        return (
            Action(ActionKind.COMMIT, y, "detour") if y == DETOUR else Action(ActionKind.OBSERVE, y)
        )

    def predictions(self, planner: DoorPlanner, x: Point) -> list[Prediction]:
        return [Prediction(0, unsure(planner.best_target(x)), planner.p)]

    def measure(self, at: Point, truth: bool, rng: np.random.Generator) -> float:
        return 0.5 if rng.uniform() < unsure(at) else float(truth)

    def interpret(self, at: Point, state: float, measurement: float) -> Observation:
        if measurement == 0.5:
            return Observation(measurement, "unsure", key=0, state=state)
        is_open = measurement == 1.0
        return Observation(measurement, "open" if is_open else "closed", route=_ROUTE[is_open])

    def fallback_target(self) -> Point:
        return DOOR

    def fallback_route(self) -> str:
        return "detour"

    def route_legs(self, at: Point, route: str) -> list[tuple[Point, float]]:
        legs = (
            [(DOOR, math.dist(at, DOOR)), (GOAL, 200.0)]
            if route == "door"
            else [(DETOUR, math.dist(at, DETOUR)), (GOAL, DETOUR_LEN)]
        )
        return [leg for leg in legs if leg[1] > 0.0]


if __name__ == "__main__":
    domain = DoorDomain()
    for mode in MODES:
        t = run_trial(domain, mode, seed=1)
        print(f"{mode:10s} {t.truth}  route {t.route}  arrived {t.t_arrive:.2f} s")
    check_domain(domain)
    print("check_domain: passed")
