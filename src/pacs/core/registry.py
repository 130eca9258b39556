"""The domain registry: a scenario file names its domain (like Gymnasium's ``make(id)``).

A domain registers a :class:`DomainSpec` once (the built-in ones in
:mod:`pacs.domains`, above the domains, so that the core imports none of them;
third-party ones through the entry-point group :data:`ENTRY_POINT_GROUP`); a
scenario file picks one with a top-level ``domain = "..."`` key,
:data:`DEFAULT_DOMAIN` when absent. The commands, the figures, the animations
and the experiments reach a domain only through its spec.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from pacs.core import plugins
from pacs.core.config import PlanningConfig
from pacs.core.estimators import LearnedModel
from pacs.core.resources import ScenarioError, first_line, parse_toml, typed_line
from pacs.core.scene import Scene
from pacs.core.scheduler import Domain

#: The domain of a scenario file without a ``domain`` key.
DEFAULT_DOMAIN = "gate"
#: The entry-point group third-party domains register under: an entry point's object
#: is a :class:`DomainSpec` (or a callable returning one), e.g. in ``pyproject.toml``
#: ``[project.entry-points."pacs.domains"] door = "my_package:SPEC"``.
ENTRY_POINT_GROUP = "pacs.domains"

#: ``draw_map(ax, scenario, trial, drawn)``: draw the world on matplotlib axes,
#: adding legend handles to ``drawn``.
MapDrawer = Callable[[Any, Any, Any, dict[str, Any]], None]
#: ``sensors(scenario)`` → ``[(name, e(y))]``: each sensed quantity's error (cm) at ``y``.
Sensors = Callable[[Any], list[tuple[str, Callable[[tuple[float, float]], float]]]]


@dataclass(frozen=True, slots=True)
class Presentation:
    """How the figures and the animation show a domain (every hook optional).

    Attributes:
        draw_map: draws the world (without: the candidates seen in the trace).
        run_title: ``run_title(scenario, trial)`` → the run's parameters and hidden
            truth for a figure's title (without: mode and seed).
        sensors: the sensing errors the animation shows beside measurements.
        corridor: what the long way round is called in legends.
        scene: ``scene(scenario, truth)`` → the world as geometry
            (:class:`~pacs.core.scene.Scene`) for simulators and recordings; ``truth``
            is a trial's ``truth`` mapping, or ``None`` when not known.
        measurement: ``measurement(value)`` → a measurement as the figures and the
            animation print it (without: :func:`describe_measurement`).
    """

    draw_map: MapDrawer | None = None
    run_title: Callable[[Any, Any], str] | None = None
    sensors: Sensors | None = None
    corridor: str = "fallback"
    scene: Callable[[Any, Mapping[str, Any] | None], Scene] | None = None
    measurement: Callable[[Any], str] | None = None

    def describe(self, value: Any) -> str:
        """``value`` (a trace's measurement) as the figures and the animation print it."""
        if self.measurement is not None:
            return str(self.measurement(value))
        return describe_measurement(value)


def is_number(v: Any) -> bool:
    """Whether ``v`` is a real number (not a bool)."""
    return isinstance(v, int | float) and not isinstance(v, bool)


def describe_measurement(value: Any) -> str:
    """A measurement in words: numbers to 0.1 (``61.2, 55.0`` for a list), anything else by ``str``.

    The protocols allow any JSON value as a measurement, so nothing here assumes a number.
    """
    values = list(value) if isinstance(value, list | tuple) else [value]
    return ", ".join(f"{v:.1f}" if is_number(v) else str(v) for v in values)


@dataclass(frozen=True, slots=True)
class DomainSpec:
    """How to read, write, vary and instantiate one domain's scenarios.

    Attributes:
        name: the value of a scenario file's ``domain`` key.
        scenario_type: the class of its scenario values.
        from_dict: parsed TOML (without the ``domain`` key) and a fallback name →
            a validated scenario (raises :class:`ScenarioError`).
        to_toml: scenario → TOML text that :func:`parse` reads back.
        make: ``make(scenario, planning, estimator=None, model=None)`` → a
            :class:`Domain` whose planners search with ``planning`` (a
            :class:`~pacs.core.config.PlanningConfig`) and whose ``planning`` it is.
        vary: ``vary(scenario, value)`` → the scenario with the parameter that
            tables and sweeps vary (the gate world: the prior ``p0``) set.
        override: ``override(scenario, **options)`` → the scenario with the CLI's
            options about the world set (``p0``, ``improvement``, ``speed``; ``None``
            leaves a value as it is). Options about planning are not the scenario's:
            they go into the :class:`~pacs.core.config.PlanningConfig`.
        builtins: built-in scenario name → its TOML text loader.
        truth_keys: the JSON fields of the hidden truth in a trial's summary
            (``Domain.truth_fields``; the gate world's ``width``), each a finite
            number or a list of them; the experiments store checks records by them.
        truth_unit: the unit the CLI prints after them (``cm`` for a width).
        truth_from: ``truth_from(scenario, fields)`` → the domain's truth from fields
            of its trials' truth (``--truth KEY=VALUE``; raises ``ValueError`` for a
            bad one). Without it, a domain with one truth key takes that key's value
            as its truth.
        learn: ``learn(scenario, n_cases, seed)`` → the fitted learned model of
            ``pacs learn`` (its ``meta`` has ``training`` and ``held_out``).
        n_points: ``n_points(domain)`` → the number of observation points (``pacs plan``).
        warm_up: compiles (or loads from the cache) the domain's compiled kernels,
            so that the first run timed on the measured clock does not pay for it.
        improvement: ``improvement(scenario)`` → its improvement estimator's name.
        swept: ``swept(scenario)`` → the value ``vary`` sets, as printed (the gate
            world's ``p0``; the doors world's, one per door).
        planning: ``planning(scenario)`` → the planning defaults its file carries
            (its ``[planner]`` table's ``node_time``, ``share_searches``, ...), from
            which the runner builds the configuration with its own options.
        threads: whether its planner searches with ``PlanningConfig.workers`` threads.
        paper: whether the paper's Table 1 is the reference of its tables.
        presentation: the figures' and the animation's hooks.
    """

    name: str
    scenario_type: type
    from_dict: Callable[[dict[str, Any], str], Any]
    to_toml: Callable[[Any], str]
    make: Callable[..., Domain[Any, Any, Any]]
    vary: Callable[[Any, float], Any]
    override: Callable[..., Any]
    builtins: Mapping[str, Callable[[], str]] = field(default_factory=dict)
    truth_keys: tuple[str, ...] = ("width",)
    truth_unit: str = ""
    truth_from: Callable[[Any, Mapping[str, Any]], Any] | None = None
    learn: Callable[[Any, int, int], LearnedModel] | None = None
    n_points: Callable[[Any], int] | None = None
    warm_up: Callable[[], None] | None = None
    improvement: Callable[[Any], str] = lambda s: "?"
    swept: Callable[[Any], float | list[float]] = lambda s: math.nan
    planning: Callable[[Any], PlanningConfig] = lambda s: PlanningConfig()
    threads: bool = False
    paper: bool = False
    presentation: Presentation = field(default_factory=Presentation)


_REGISTRY: dict[str, DomainSpec] = {}
#: Domain name → the plug-in (entry point name) that registered it.
_PLUGIN_OF: dict[str, str] = {}
#: Called once, the first time a name is not registered (the plug-ins' loader).
_FALLBACK: list[Callable[[], object]] = []


def on_unknown(loader: Callable[[], object]) -> None:
    """Run ``loader`` once, the first time a domain name is not found (then look again)."""
    _FALLBACK.append(loader)


def _load_more() -> bool:
    """Run the pending loaders; whether any ran."""
    ran = bool(_FALLBACK)
    while _FALLBACK:
        _FALLBACK.pop(0)()
    return ran


def register(spec: DomainSpec, plugin: str | None = None) -> None:
    """Register a domain (once per name).

    Args:
        spec: the domain.
        plugin: the name of the plug-in (entry point) that provides it, if one does:
            its faults are then said as the plug-in's (:mod:`pacs.core.plugins`).
    """
    if spec.name in _REGISTRY and _REGISTRY[spec.name] != spec:
        raise ValueError(f"domain {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec
    if plugin is not None:
        _PLUGIN_OF[spec.name] = plugin


def registered() -> tuple[str, ...]:
    """Names of the registered domains, in registration order."""
    return tuple(_REGISTRY)


def spec(name: str) -> DomainSpec:
    """The registered domain ``name`` (one-line :class:`ScenarioError` if unknown)."""
    if name not in _REGISTRY and _load_more():
        return spec(name)
    try:
        found = _REGISTRY[name]
    except KeyError:
        names = ", ".join(_REGISTRY) or "none"
        raise ScenarioError(f"unknown domain {name!r} (registered: {names})") from None
    return found


def truth_from(scenario: Any, fields: Mapping[str, Any]) -> Any:
    """The truth of ``scenario``'s domain fixed by ``fields`` (``--truth KEY=VALUE``).

    Raises:
        ScenarioError: a key that is not one of the domain's truth keys, a missing
            one, or a value the domain refuses (one line).
    """
    found = spec_of(scenario)
    keys = found.truth_keys
    unknown = sorted(set(fields) - set(keys))
    if unknown or set(fields) != set(keys):
        raise ScenarioError(
            f"--truth of domain {found.name!r} takes {', '.join(k + '=...' for k in keys)}"
            + (f" (not {unknown[0]!r})" if unknown else "")
        )
    try:
        if found.truth_from is not None:
            return found.truth_from(scenario, fields)
        if len(keys) == 1:
            return fields[keys[0]]
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"--truth: {first_line(exc)}") from None
    raise ScenarioError(f"domain {found.name!r} cannot fix its truth from --truth")


def spec_of(scenario: Any) -> DomainSpec:
    """The registered domain whose scenarios ``scenario`` is one of."""
    for s in _REGISTRY.values():
        if isinstance(scenario, s.scenario_type):
            if s.name in _PLUGIN_OF:
                plugins.in_use("domain", _PLUGIN_OF[s.name])
            return s
    raise ScenarioError(f"no registered domain has scenarios of type {type(scenario).__name__}")


def presentation_of(scenario: Any) -> Presentation | None:
    """The figure and recording hooks of ``scenario``'s domain.

    ``None`` when there is no scenario, or it is one of no registered domain.
    """
    if scenario is None:
        return None
    try:
        return spec_of(scenario).presentation
    except ScenarioError:
        return None


def parse(text: str, name: str = "custom") -> Any:
    """Parse a scenario TOML ``text`` of any registered domain."""
    data = parse_toml(text)
    domain = data.pop("domain", DEFAULT_DOMAIN)
    if not isinstance(domain, str):
        raise ScenarioError("domain must be a string naming a registered domain")
    found = spec(domain)
    if domain in _PLUGIN_OF:
        plugins.in_use("domain", _PLUGIN_OF[domain])
    try:
        return found.from_dict(data, name)
    except ScenarioError:
        raise
    except Exception as exc:  # a plug-in's reader failing is a one-line error
        if domain not in _PLUGIN_OF:
            raise
        raise ScenarioError(
            f"plug-in domain {domain!r} could not read it: {typed_line(exc)}"
        ) from None
