"""The robots ``pacs live --robot NAME`` drives: the built-in ones and plug-ins.

A robot is a :class:`RobotSpec`, registered once under its name, as domains
are (:mod:`pacs.core.registry`): the built-in ``ideal`` (the paper's point
robot, :class:`~pacs.core.robot.SimulatedRobot`) and ``irsim`` (IR-SIM's
differential-drive robot, :mod:`pacs.robots.irsim`), and a third-party
package's through the entry-point group :data:`ENTRY_POINT_GROUP`::

    [project.entry-points."pacs.robots"]
    turtle = "my_robot:SPEC"

Every robot, built-in or not, is the same two pieces: :attr:`RobotSpec.make`,
a factory of a :class:`~pacs.core.robot.Robot` (its hooks say what differs:
a ROS 2 bridge, a simulator of its own), and optionally
:attr:`RobotSpec.observers`, the :class:`~pacs.core.robot.LiveObserver`
objects that check its run (the IR-SIM robot's stray and collision check).
:func:`drive` runs both on the core's one
:class:`~pacs.core.live.LiveExecutor`; no robot needs an executor of its own.
A plug-in's options come from ``pacs live --robot-option KEY=VALUE``. Plug-ins
are loaded the first time a name is not among the built-in robots, within the
bounds of :mod:`pacs.core.plugins`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib.metadata import EntryPoint
from typing import Any

import numpy as np

from pacs.core import plugins
from pacs.core.live import LiveExecutor
from pacs.core.motion import Dynamics
from pacs.core.resources import ScenarioError
from pacs.core.robot import LiveObserver, Robot, SimulatedRobot
from pacs.core.scheduler import Domain
from pacs.core.strict import strict as strict_domain
from pacs.core.trace import Trial
from pacs.robots import executor

#: The entry-point group third-party robots register under (an object: a RobotSpec).
ENTRY_POINT_GROUP = "pacs.robots"


@dataclass(frozen=True, slots=True)
class LiveRequest:
    """What ``pacs live`` asks of a robot: one live trial.

    Attributes:
        domain: the world, planned on the measured clock.
        scenario: its scenario (for a robot that builds a world of its own).
        mode: a key of :data:`pacs.core.modes.MODES`.
        seed: the trial's seed: the robot draws the truth from it first.
        time_scale: robot seconds per wall second.
        truth: the truth to fix (``--truth``), or ``None`` to draw it.
        cancel: set to stop the run (a signal); the robot is then stopped.
        options: the robot's own options (``--robot-option KEY=VALUE``).
        strict: whether the domain's rules are checked as it runs.
    """

    domain: Domain[Any, Any, Any]
    scenario: Any
    mode: str
    seed: int
    time_scale: float
    truth: Any
    cancel: threading.Event
    options: Mapping[str, Any]
    strict: bool = False


#: ``make(request, rng)`` → the robot, which draws the trial's truth from ``rng`` first
#: (``domain.draw_truth(rng, request.truth)``), as the ideal robot does, so that every
#: robot meets the same world for a seed.
RobotFactory = Callable[[LiveRequest, np.random.Generator], Robot]
#: ``observers(robot)`` → the observers to attach to the executor for the robot
#: ``make`` built (none by default).
ObserverFactory = Callable[[Any], Sequence[LiveObserver]]


#: ``limits(options, speed, given)`` → the limits a robot drives with (see RobotSpec).
RobotLimits = Callable[[Mapping[str, Any], float, Dynamics], Dynamics]


def no_observers(robot: Robot) -> Sequence[LiveObserver]:
    """A robot whose runs nothing observes: none."""
    return ()


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """A robot for ``pacs live --robot``.

    Attributes:
        name: the value of ``--robot``.
        summary: one line for the help.
        make: a factory of the robot, driven by the core's live executor.
        observers: the observers of a run of the robot ``make`` built (its
            checks); none by default.
        limits: ``limits(options, speed, given)``: the acceleration and turn
            limits the robot drives with, for a top ``speed`` (cm/s) and the
            scenario's limits ``given``; ``pacs live`` plans with them, so that
            the planner charges the robot that drives (model §6.4). ``None``
            (the default): the scenario's.
    """

    name: str
    summary: str
    make: RobotFactory
    observers: ObserverFactory = no_observers
    limits: RobotLimits | None = None


_ROBOTS: dict[str, RobotSpec] = {}
_plugins_loaded = False


def register_robot(spec: RobotSpec) -> None:
    """Register a robot (once per name)."""
    if spec.name in _ROBOTS and _ROBOTS[spec.name] != spec:
        raise ValueError(f"robot {spec.name!r} is already registered")
    _ROBOTS[spec.name] = spec


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True

    def register_spec(ep: EntryPoint, obj: object) -> str:
        if not isinstance(obj, RobotSpec):
            raise TypeError(f"{ep.value} is not a RobotSpec")
        register_robot(obj)
        return obj.name

    plugins.load_group(ENTRY_POINT_GROUP, "robot", register_spec)


def robot_names(with_plugins: bool = False) -> tuple[str, ...]:
    """The registered robots' names (the plug-ins' too with ``with_plugins``)."""
    if with_plugins:
        _load_plugins()
    return tuple(_ROBOTS)


def robot_spec(name: str) -> RobotSpec:
    """The robot ``name`` (plug-ins loaded if it is not a built-in one).

    Raises:
        ScenarioError: no such robot (one line naming those there are).
    """
    if name not in _ROBOTS:
        _load_plugins()
    if name not in _ROBOTS:
        raise ScenarioError(f"unknown robot {name!r} (choose from {', '.join(_ROBOTS)})")
    plugins.in_use("robot", name)
    return _ROBOTS[name]


def drive(spec: RobotSpec, request: LiveRequest) -> Trial:
    """One live trial on the robot ``spec``: its robot and observers on the live executor.

    The robot is built with ``default_rng(request.seed)`` (it draws the truth
    first); the executor plans with the domain, checked if ``request.strict``.
    """
    r = request
    robot = spec.make(r, np.random.default_rng(r.seed))
    agent = strict_domain(r.domain) if r.strict else r.domain
    observers = spec.observers(robot)
    trial = LiveExecutor(agent, robot, r.mode, r.time_scale, r.cancel, observers=observers).run()
    trial.seed = r.seed
    return trial


def _ideal(r: LiveRequest, rng: np.random.Generator) -> SimulatedRobot:
    return SimulatedRobot(r.domain, rng, r.time_scale, r.truth)


def _irsim(r: LiveRequest, rng: np.random.Generator) -> Robot:
    # Looked up in pacs.robots.executor when called (tests replace its scene builder).
    config = r.options["config"]
    return executor.irsim_robot(r.domain, r.scenario, rng, r.time_scale, r.truth, config, r.cancel)


def _irsim_checks(robot: Any) -> Sequence[LiveObserver]:
    return (executor.IrSimCheck(robot),)


def _irsim_limits(options: Mapping[str, Any], speed: float, given: Dynamics) -> Dynamics:
    return options["config"].dynamics(speed, given)


register_robot(
    RobotSpec("ideal", "a point that starts and stops at once (the paper's)", make=_ideal)
)
register_robot(
    RobotSpec(
        "irsim",
        "IR-SIM's differential-drive robot with acceleration limits, in a world with walls "
        "(needs the sim extra; docs/robots.md)",
        make=_irsim,
        observers=_irsim_checks,
        limits=_irsim_limits,
    )
)
