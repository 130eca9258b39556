"""The two-passages world's :class:`pacs.DomainSpec`: what every ``pacs`` command needs of it.

The package's ``pyproject.toml`` registers :data:`SPEC` under the entry-point
group ``pacs.domains``; ``pacs`` loads it the first time it meets the domain
name ``passages`` or the scenario name ``two-passages``, or lists scenarios.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

from pacs import (
    DomainSpec,
    Dynamics,
    OpeningBelief,
    PlanningConfig,
    Point,
    Presentation,
    ScenarioCodec,
    ScenarioError,
    SweptParameter,
    TruthSchema,
    robot_dynamics,
)
from pacs.core.scene import Route, Scene, corridor, truth_value, wall_scene

from pacs_passages.domain import PassagesDomain
from pacs_passages.scenario import DOMAIN, PassagesScenario, builtin, from_dict, to_toml
from pacs_passages.world import (
    ENTRANCE,
    FALLBACK,
    FALLBACK_LENGTH,
    GOAL,
    PASSAGE_WIDTH,
    PASSAGES,
    POINTS,
    ROBOT_WIDTH,
    START,
    Belief,
    Truth,
    update,
)


def make(
    s: PassagesScenario, planning: PlanningConfig, estimator: Any = None, model: Any = None
) -> PassagesDomain:
    """The domain of scenario ``s``, planned with ``planning`` (no estimator or learned model)."""
    return PassagesDomain(s, planning)


def override(
    s: PassagesScenario,
    p0: float | None = None,
    speed: float | None = None,
    robot: str | Dynamics | None = None,
    **others: Any,
) -> PassagesScenario:
    """The CLI's ``--p0`` (every passage's prior), ``--speed`` (cm/s) and ``--robot``.

    ``robot``: ``"ideal"`` (no limits), ``"dynamic"`` (the scenario's limits,
    IR-SIM's robot's for those it lacks: :func:`pacs.robot_dynamics`) or the
    limits a live robot drives with (``pacs live --robot irsim``).

    Raises:
        ScenarioError: another option about the world (this world has no estimator).
    """
    given = sorted(k for k, v in others.items() if v is not None)
    if given:
        raise ScenarioError(f"domain {DOMAIN!r} has no option {given[0]!r}")
    if p0 is not None:
        s = dataclasses.replace(s, p_open=p0)
    if speed is not None:
        s = dataclasses.replace(s, speed=speed)
    if robot is not None:
        limits = robot_dynamics(robot, s.dynamics, s.speed)
        s = dataclasses.replace(s, **dataclasses.asdict(limits))
    return s


def parse_truth(s: PassagesScenario, fields: Mapping[str, Any]) -> Truth:
    """The truth from ``--truth open=[1,0]``: whether each passage is open.

    Raises:
        ValueError: not one 0/1 (or true/false) per passage.
    """
    v = fields["open"]
    if not (isinstance(v, list) and len(v) == len(PASSAGES) and all(x in (0, 1) for x in v)):
        raise ValueError(f"open must be one 0 or 1 per passage (left, right), got {v!r}")
    return tuple(bool(x) for x in v)


def scene(s: PassagesScenario, truth: Mapping[str, Any] | None = None) -> Scene:
    """The world as geometry (cm) for IR-SIM and recordings; a blocked passage is walled up.

    :func:`~pacs.core.scene.wall_scene` draws the wall half the robot's width and
    10 cm beyond each passage's point, where its route starts, so that the robot
    standing there clears every wall.

    Args:
        s: the scenario.
        truth: a trial's ``{"open": [1.0, 0.0]}``; ``None``: not known.
    """
    is_open = truth_value(truth, "open", [math.nan] * len(PASSAGES))
    points = (("start", START), ("destination", GOAL), ("fallback entrance", ENTRANCE), *POINTS)
    routes = [Route(name, (c, GOAL), math.dist(c, GOAL)) for name, c in PASSAGES]
    fallback = Route(FALLBACK, corridor(ENTRANCE, GOAL), FALLBACK_LENGTH)
    openings = [(name, c, PASSAGE_WIDTH) for name, c in PASSAGES]
    world = wall_scene(openings, ROBOT_WIDTH, points, routes, fallback)
    # Both passages are wide enough: whether the robot passes is whether one is open.
    known = [None if math.isnan(v) else bool(v) for v in is_open]
    shown = tuple(
        dataclasses.replace(o, passable=k) for o, k in zip(world.openings, known, strict=True)
    )
    blocked = tuple(o.edges() for o in shown if o.passable is False)
    return dataclasses.replace(world, openings=shown, walls=world.walls + blocked)


# -- presentation -------------------------------------------------------------------------


def belief(s: PassagesScenario, observed: Sequence[tuple[Point, Any]]) -> dict[str, OpeningBelief]:
    """Each passage's P(open) after the readings ``observed`` (the planner's own update).

    Args:
        s: the scenario (the prior and the sensor).
        observed: ``(position in cm, readings)`` of each observation so far.
    """
    b: Belief = (s.p_open,) * len(PASSAGES)
    for at, readings in observed:
        b = update(b, tuple(readings), s.false_reading_at(at))
    return {
        name: OpeningBelief(f"P(open) = {p:.2f}", _status(p), p)
        for (name, _), p in zip(PASSAGES, b, strict=True)
    }


def _status(p_open: float) -> str:
    """How a belief colours its passage: known open, known closed, or not yet."""
    return "pass" if p_open == 1.0 else "impassable" if p_open == 0.0 else "undecided"


def measurement(value: Any) -> str:
    """A reading in words: ``left open, right closed``."""
    return ", ".join(f"{name} {r}" for (name, _), r in zip(PASSAGES, value, strict=True))


def run_title(s: PassagesScenario, trial: Any) -> str:
    """``p_open = 0.5, mode both, seed 1: left open, right blocked`` for a figure."""
    is_open = trial.truth.get("open") or []
    truth = ", ".join(
        f"{name} {'open' if v else 'blocked'}"
        for (name, _), v in zip(PASSAGES, is_open, strict=False)
    )
    return f"p_open = {s.p_open:g}, mode {trial.mode}, seed {trial.seed}: {truth}"


def draw_map(ax: Any, s: PassagesScenario, trial: Any, drawn: dict[str, Any]) -> None:
    """The world on matplotlib axes (cm): walls, passages by truth, routes, points."""
    from matplotlib.lines import Line2D  # matplotlib only when a figure is drawn

    world = scene(s, trial.truth if trial is not None else None)
    for a, b in world.walls:
        ax.plot([a[0], b[0]], [a[1], b[1]], color="black", lw=3, zorder=2)
    colours = {True: "tab:green", False: "tab:red", None: "tab:orange"}
    for o in world.openings:
        (a, b) = o.edges()
        ax.plot([a[0], b[0]], [a[1], b[1]], color=colours[o.passable], lw=6, zorder=2)
        ax.annotate(o.name, o.centre, xytext=(0, 8), textcoords="offset points", ha="center")
    for route in world.routes:
        xs, ys = zip(*route.points, strict=True)
        ax.plot(xs, ys, ls="--", color="grey", lw=1, zorder=1)
    for name, p in world.points:
        ax.plot(*p, "o" if name in dict(POINTS) else "*", color="black", ms=5, zorder=5)
        ax.annotate(name, p, xytext=(5, -10), textcoords="offset points", fontsize=7)
    ax.set_aspect("equal")
    drawn["wall"] = Line2D([], [], color="black", lw=3, label="wall")
    drawn["open"] = Line2D([], [], color="tab:green", lw=6, label="passage open")
    drawn["blocked"] = Line2D([], [], color="tab:red", lw=6, label="passage blocked")
    drawn["routes"] = Line2D([], [], ls="--", color="grey", label="routes (fallback schematic)")


SPEC = DomainSpec(
    name=DOMAIN,
    scenario_type=PassagesScenario,
    codec=ScenarioCodec(
        from_dict=from_dict,
        to_toml=to_toml,
        builtins={"two-passages": lambda: builtin("two-passages")},
        planning=lambda s: PlanningConfig(node_time=s.node_time),
    ),
    make=make,
    truth=TruthSchema(keys=("open",), parse=parse_truth),
    swept=SweptParameter(
        set=lambda s, p0: dataclasses.replace(s, p_open=p0),
        get=lambda s: s.p_open,
        name="p_open",
    ),
    override=override,
    scene=scene,
    n_points=lambda domain: len(POINTS),
    improvement=lambda s: "none",
    presentation=Presentation(
        draw_map=draw_map,
        run_title=run_title,
        corridor=FALLBACK,
        measurement=measurement,
        belief=belief,
    ),
)
