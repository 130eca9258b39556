"""The registered domains: the one place that names them (above the domains, below the CLI).

The CLI, the experiments, the figures and the animation find domains here
only. The built-in ones are registered below; a third-party package registers
its own through the entry-point group ``pacs.domains``
(:func:`load_plugins`, run the first time a name is not found among those
registered, or to list them all), without touching
the library. A scenario file picks its domain with a top-level
``domain = "..."`` key (absent: the gate world, so every existing file loads
unchanged).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
from collections.abc import Mapping
from importlib.metadata import EntryPoint
from typing import Any

from pacs.core import plugins
from pacs.core.budget import fixed_work
from pacs.core.config import PlanningConfig
from pacs.core.estimators import LearnedModel
from pacs.core.motion import robot_dynamics
from pacs.core.registry import (
    DEFAULT_DOMAIN,
    ENTRY_POINT_GROUP,
    DomainSpec,
    Presentation,
    ScenarioCodec,
    SweptParameter,
    TruthSchema,
    on_unknown,
    register,
    registered,
    spec,
    spec_of,
)
from pacs.core.resources import ScenarioError, finite_number
from pacs.core.scenarios import (
    builtin_scenarios,
    builtin_text,
    load_scenario,
    parse_scenario,
    scenario_to_toml,
)
from pacs.core.scheduler import Domain
from pacs.doors import codec as doors_codec
from pacs.doors import domain as doors_domain
from pacs.doors import figure as doors_figure
from pacs.doors import learning as doors_learning
from pacs.doors import scenario as doors_scenario
from pacs.doors.domain import DoorsDomain
from pacs.gate import domain as gate_domain
from pacs.gate import figure as gate_figure
from pacs.gate import learning as gate_learning
from pacs.gate import scenario as gate_scenario
from pacs.gate.domain import GateDomain

#: The largest true width a run may be fixed to (cm), as the CLI's ``--width``.
MAX_TRUE_WIDTH = 1e6


def _width(value: Any, what: str) -> float:
    """A true width (cm): a number in ``(0, MAX_TRUE_WIDTH]``, or ``ValueError``."""
    w = finite_number(f"{what} (cm)", value)
    if not 0.0 < w <= MAX_TRUE_WIDTH:
        raise ValueError(f"{what} must be positive and at most {MAX_TRUE_WIDTH:g} cm, got {w!r}")
    return w


def _gate_truth(s: gate_scenario.Scenario, fields: Mapping[str, Any]) -> float:
    return _width(fields["width"], "width")


def _doors_truth(
    s: doors_scenario.DoorsScenario, fields: Mapping[str, Any]
) -> float | tuple[float, ...]:
    """One width for every door, or one per door (cm)."""
    v = fields["widths"]
    if not isinstance(v, list):
        return _width(v, "widths")
    if len(v) != s.k:
        raise ValueError(f"widths must be one width or {s.k} (one per door), got {len(v)}")
    return tuple(_width(w, f"widths[{k}]") for k, w in enumerate(v))


def _gate_vary(s: gate_scenario.Scenario, p0: float) -> gate_scenario.Scenario:
    return s.replace(gate_width={"p0": p0})


def _gate_override(
    s: gate_scenario.Scenario,
    p0: float | None = None,
    improvement: str | None = None,
    speed: float | None = None,
    robot: str | None = None,
) -> gate_scenario.Scenario:
    """The CLI's options about the world on a gate scenario (validated by ``replace``).

    ``robot``: ``"ideal"`` or ``"dynamic"`` (model §6.3), the robot simulated.
    """
    overrides: dict[str, dict[str, Any]] = {}
    if p0 is not None:
        overrides["gate_width"] = {"p0": p0}
    planner: dict[str, Any] = {}
    if improvement is not None:
        planner["improvement"] = improvement
    if planner:
        overrides["planner"] = planner
    if speed is not None:
        overrides["robot"] = {"max_speed": speed}
    if robot is not None:
        limits = robot_dynamics(robot, s.robot.dynamics, speed or s.robot.max_speed)
        overrides["robot"] = {**overrides.get("robot", {}), **dataclasses.asdict(limits)}
    return s.replace(**overrides) if overrides else s


register(
    DomainSpec(
        name="gate",
        scenario_type=gate_scenario.Scenario,
        codec=gate_scenario.CODEC,
        make=GateDomain,
        truth=TruthSchema(keys=("width",), unit="cm", parse=_gate_truth),
        swept=SweptParameter(set=_gate_vary, get=lambda s: float(s.gate_width.p0)),
        override=_gate_override,
        scene=gate_figure.scene,
        learn=lambda s, n, seed: gate_learning.learn_model(s, n_cases=n, seed=seed),
        n_points=lambda d: d.space.n_points,
        warm_up=gate_domain.warm_up,
        improvement=lambda s: s.planner.improvement,
        paper=True,
        presentation=Presentation(
            draw_map=gate_figure.draw_gate_world,
            run_title=gate_figure.run_title,
            sensors=gate_figure.sensors,
            corridor="detour",
        ),
    )
)


def _doors_override(
    s: doors_scenario.DoorsScenario,
    p0: float | None = None,
    improvement: str | None = None,
    speed: float | None = None,
    robot: str | None = None,
) -> doors_scenario.DoorsScenario:
    """The CLI's options about the world on a doors scenario (validated; ``p0``: every door's).

    ``robot``: ``"ideal"`` or ``"dynamic"`` (model §6.3), the robot simulated.
    """
    if p0 is not None:
        s = s.with_p0(p0)
    changes: dict[str, Any] = {}
    if improvement is not None:
        changes["improvement"] = improvement
    if speed is not None:
        changes["max_speed"] = speed
    if robot is not None:
        changes["dynamics"] = robot_dynamics(robot, s.dynamics, speed or s.max_speed)
    if not changes:
        return s
    out = dataclasses.replace(s, **changes)
    doors_scenario.validate(out)
    return out


register(
    DomainSpec(
        name=doors_scenario.DOMAIN,
        scenario_type=doors_scenario.DoorsScenario,
        codec=doors_codec.CODEC,
        make=DoorsDomain,
        truth=TruthSchema(keys=("widths",), unit="cm", parse=_doors_truth),
        swept=SweptParameter(
            set=doors_scenario.DoorsScenario.with_p0, get=lambda s: [d.p0 for d in s.doors]
        ),
        override=_doors_override,
        scene=doors_figure.scene,
        learn=lambda s, n, seed: doors_learning.learn_model(s, n, seed),
        n_points=lambda d: len(d.searcher.points.xy),
        warm_up=doors_domain.warm_up,
        improvement=lambda s: s.improvement,
        threads=True,
        presentation=Presentation(
            draw_map=doors_figure.draw_doors_world,
            run_title=doors_figure.run_title,
            sensors=doors_figure.sensors,
            corridor="fallback",
        ),
    )
)


def load_plugins() -> list[str]:
    """Register the domains of installed packages (entry-point group ``pacs.domains``).

    Each entry point's object is a :class:`DomainSpec`, or a callable returning one.
    A plug-in that fails to load — it raises, exits, writes to standard output or
    does not finish within :data:`pacs.core.plugins.LOAD_SECONDS` — is left out
    with one warning naming it, so that a broken third-party package cannot stop
    the built-in domains from working.

    Returns:
        The names of the domains registered by plug-ins.
    """

    def register_spec(ep: EntryPoint, obj: object) -> str:
        found = obj if isinstance(obj, DomainSpec) else obj()  # type: ignore[operator]
        if not isinstance(found, DomainSpec):
            raise TypeError(f"{ep.value} is not a DomainSpec")
        register(found, plugin=ep.name)
        return found.name

    return plugins.load_group(ENTRY_POINT_GROUP, "domain", register_spec)


_plugins_loaded = False


def _load_plugins_once() -> None:
    global _plugins_loaded
    if not _plugins_loaded:
        _plugins_loaded = True
        load_plugins()


# Scanning the installed distributions' entry points takes about 0.15 s, so it is
# done only when a name is not among the domains registered so far (or to list them).
on_unknown(_load_plugins_once)


def learn(scenario: Any, n_cases: int, seed: int) -> LearnedModel:
    """Fit the learned estimator of the scenario's domain (``pacs learn``)."""
    fit = spec_of(scenario).learn
    if fit is None:
        raise ScenarioError(f"domain {spec_of(scenario).name!r} has no learned estimator")
    return fit(scenario, n_cases, seed)


def n_points(domain: Any, scenario: Any) -> int:
    """Observation points of a domain made by :func:`make_domain` (0 if it does not say)."""
    count = spec_of(scenario).n_points
    return 0 if count is None else count(domain)


@functools.cache
def _warm_up(name: str) -> None:
    fn = spec(name).warm_up
    if fn is not None:
        with fixed_work():  # its own small steps, not the run's: no time limit applies
            fn()


def warm_up(scenario: Any) -> None:
    """Load the compiled kernels of the scenario's domain (once per process)."""
    _warm_up(spec_of(scenario).name)


def planning_defaults(scenario: Any) -> PlanningConfig:
    """The planning configuration a scenario's file carries (see :class:`DomainSpec`)."""
    return spec_of(scenario).codec.planning(scenario)


def make_domain(
    scenario: Any, planning: PlanningConfig | None = None, **options: Any
) -> Domain[Any, Any, Any]:
    """The :class:`~pacs.core.protocols.Domain` of a scenario (e.g. ``model=`` for gate).

    Args:
        scenario: the world.
        planning: how it is planned (default: :func:`planning_defaults`).
        options: the domain's own (``estimator=``, ``model=``).

    The domain's compiled kernels are loaded first, once per process, so that no
    run timed on the measured clock pays for loading them.
    """
    warm_up(scenario)
    s = spec_of(scenario)
    return s.make(scenario, planning or s.codec.planning(scenario), **options)


def override(scenario: Any, **options: Any) -> Any:
    """The scenario with the CLI's options about the world set (see :class:`DomainSpec`).

    A domain without its own ``override`` takes ``p0`` through its swept parameter
    and refuses the others (one line).
    """
    found = spec_of(scenario)
    given = sorted(k for k, v in options.items() if v is not None)
    if found.override is not None:  # only the options given: a plug-in may know fewer
        try:
            return found.override(scenario, **{k: options[k] for k in given})
        except TypeError as exc:
            if "unexpected keyword argument" not in str(exc):
                raise
            raise ScenarioError(
                f"domain {found.name!r} has no option among {', '.join(given)}"
            ) from None
    refused = [k for k in given if k != "p0"]
    if refused:
        raise ScenarioError(f"domain {found.name!r} has no option {refused[0]!r}")
    return vary(scenario, options["p0"]) if "p0" in given else scenario


def override_options(scenario: Any) -> frozenset[str]:
    """The options :func:`override` takes for this scenario's domain (``p0`` at least)."""
    found = spec_of(scenario)
    if found.override is None:
        return frozenset({"p0"})
    params = list(inspect.signature(found.override).parameters)[1:]  # after the scenario
    return frozenset(params) | {"p0"}


def _swept(scenario: Any) -> SweptParameter[Any]:
    found = spec_of(scenario)
    if found.swept is None:
        raise ScenarioError(f"domain {found.name!r} has no parameter that tables vary")
    return found.swept


def vary(scenario: Any, value: float) -> Any:
    """The scenario with its domain's swept parameter (the gate world: ``p0``) set.

    Raises:
        ScenarioError: the domain has no swept parameter.
    """
    return _swept(scenario).set(scenario, value)


def swept_value(scenario: Any) -> float | list[float]:
    """The value of the scenario's swept parameter, as printed (``nan`` without one)."""
    found = spec_of(scenario)
    return math.nan if found.swept is None else found.swept.get(scenario)


__all__ = [
    "DEFAULT_DOMAIN",
    "ENTRY_POINT_GROUP",
    "DomainSpec",
    "Presentation",
    "ScenarioCodec",
    "SweptParameter",
    "TruthSchema",
    "builtin_scenarios",
    "builtin_text",
    "learn",
    "load_plugins",
    "load_scenario",
    "make_domain",
    "n_points",
    "override",
    "override_options",
    "parse_scenario",
    "planning_defaults",
    "register",
    "registered",
    "scenario_to_toml",
    "spec",
    "spec_of",
    "swept_value",
    "vary",
    "warm_up",
]
