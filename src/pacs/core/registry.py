"""The domain registry: a scenario file names its domain (like Gymnasium's ``make(id)``).

A domain registers a :class:`DomainSpec` once (the built-in ones in
:mod:`pacs.domains`, above the domains, so that the core imports none of them;
third-party ones through the entry-point group :data:`ENTRY_POINT_GROUP`); a
scenario file picks one with a top-level ``domain = "..."`` key,
:data:`DEFAULT_DOMAIN` when absent. The commands, the figures, the animations
and the experiments reach a domain only through its spec.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from pacs.core import plugins
from pacs.core.config import PlanningConfig
from pacs.core.estimators import LearnedModel
from pacs.core.geometry import Point
from pacs.core.resources import ScenarioError, first_line, is_number, parse_toml
from pacs.core.scene import Scene
from pacs.core.scheduler import Domain

#: A domain's scenario type.
Sc = TypeVar("Sc")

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
#: ``belief(scenario, observed)`` → opening name → what is believed of it after the
#: observations ``observed`` (``(position in cm, measurement)`` pairs, oldest first;
#: none: the prior), an :class:`OpeningBelief` or any value (shown by ``str()``).
Beliefs = Callable[[Any, Sequence[tuple[Point, Any]]], Mapping[str, Any]]

#: What an opening's belief may say of it (the colours of recordings and figures).
BELIEF_STATUSES = ("pass", "impassable", "undecided")


@dataclass(frozen=True, slots=True)
class OpeningBelief:
    """What is believed of one opening (a gate, a door, a passage), as recordings show it.

    Attributes:
        text: the belief in words, e.g. ``"P(open) = 0.82"``.
        status: ``"pass"`` (known passable), ``"impassable"`` or ``"undecided"``: the
            opening's colour (green, red, amber).
        value: a number a plot follows over the run (e.g. ``P(open)``), or ``None``.
    """

    text: str
    status: str = "undecided"
    value: float | None = None

    def __post_init__(self) -> None:
        """Refuse a status no recording can colour.

        Raises:
            ValueError: ``status`` not one of :data:`BELIEF_STATUSES`.
        """
        if self.status not in BELIEF_STATUSES:
            raise ValueError(
                f"OpeningBelief.status must be one of {', '.join(BELIEF_STATUSES)}, "
                f"got {self.status!r}"
            )


def opening_belief(value: Any) -> OpeningBelief:
    """``value`` (what a ``belief`` hook said of an opening) as an :class:`OpeningBelief`.

    An :class:`OpeningBelief` is kept; anything else is shown by ``str()``, undecided,
    and followed as a number when it is one (a hook may return ``P(open)`` alone).
    """
    if isinstance(value, OpeningBelief):
        return value
    return OpeningBelief(str(value), value=float(value) if is_number(value) else None)


@dataclass(frozen=True, slots=True)
class Presentation:
    """How the figures and the animation show a domain (every hook optional).

    Attributes:
        draw_map: draws the world (without: the candidates seen in the trace).
        run_title: ``run_title(scenario, trial)`` → the run's parameters and hidden
            truth for a figure's title (without: mode and seed).
        sensors: the sensing errors the animation shows beside measurements.
        corridor: what the long way round is called in legends.
        measurement: ``measurement(value)`` → a measurement as the figures and the
            animation print it (without: :func:`describe_measurement`).
        belief: ``belief(scenario, observed)`` → each opening's belief after the
            observations ``observed`` (:data:`Beliefs`), for the recordings'
            ``/openings`` and ``/belief/NAME`` and the animation's observations;
            for a belief that is not an interval of widths (e.g. ``P(open)`` of a
            categorical sensor). Without it, the belief is the scene's prior interval
            narrowed by ``sensors``.
    """

    draw_map: MapDrawer | None = None
    run_title: Callable[[Any, Any], str] | None = None
    sensors: Sensors | None = None
    corridor: str = "fallback"
    measurement: Callable[[Any], str] | None = None
    belief: Beliefs | None = None

    def describe(self, value: Any) -> str:
        """``value`` (a trace's measurement) as the figures and the animation print it."""
        if self.measurement is not None:
            return str(self.measurement(value))
        return describe_measurement(value)

    def beliefs(
        self, scenario: Any, observed: Sequence[tuple[Point, Any]]
    ) -> dict[str, OpeningBelief] | None:
        """Each opening's belief after ``observed`` by the ``belief`` hook (``None`` without it).

        Args:
            scenario: the run's scenario.
            observed: ``(position in cm, measurement)`` of each observation so far.
        """
        if self.belief is None:
            return None
        said = self.belief(scenario, list(observed))
        return {str(name): opening_belief(v) for name, v in said.items()}


def _default_planning(scenario: Any) -> PlanningConfig:
    """A scenario file that carries no planning defaults: the configuration's own."""
    return PlanningConfig()


def _unknown_improvement(scenario: Any) -> str:
    """A domain that does not name its improvement estimator."""
    return "?"


def describe_measurement(value: Any) -> str:
    """A measurement in words: numbers to 0.1 (``61.2, 55.0`` for a list), anything else by ``str``.

    The protocols allow any JSON value as a measurement, so nothing here assumes a number.
    """
    values = list(value) if isinstance(value, list | tuple) else [value]
    return ", ".join(f"{v:.1f}" if is_number(v) else str(v) for v in values)


@dataclass(frozen=True, slots=True)
class ScenarioCodec(Generic[Sc]):
    """How a domain's scenarios are read from and written to TOML.

    Attributes:
        from_dict: ``from_dict(data, name)``: the parsed TOML (without its ``domain``
            key) and a fallback name (the file's stem) → a validated scenario. Any
            exception it raises becomes one line naming the file
            (:class:`~pacs.core.resources.ScenarioError` is said as it is).
        to_toml: scenario → TOML text that ``from_dict`` reads back equal. It may
            leave out the ``domain`` key (the registry then writes it) or write it
            with the domain's own name; any other ``domain`` is refused.
        builtins: built-in scenario name → a loader of its TOML text.
        planning: ``planning(scenario)`` → the planning defaults its file carries
            (e.g. a ``[planner]`` table's ``node_time``), from which the runner builds
            the configuration with its own options (default: ``PlanningConfig()``).
    """

    from_dict: Callable[[dict[str, Any], str], Sc]
    to_toml: Callable[[Sc], str]
    builtins: Mapping[str, Callable[[], str]] = field(default_factory=dict)
    planning: Callable[[Sc], PlanningConfig] = _default_planning

    def parse(self, text: str, name: str = "custom") -> Sc:
        """A scenario of this domain from TOML ``text`` (its ``domain`` key, if any, ignored).

        Raises:
            ScenarioError: malformed TOML, or what ``from_dict`` raises.
        """
        data = parse_toml(text)
        data.pop("domain", None)
        return self.from_dict(data, name)

    def builtin(self, name: str) -> Sc:
        """The built-in scenario ``name`` of this domain (``KeyError`` if it has none)."""
        return self.parse(self.builtins[name](), name)


@dataclass(frozen=True, slots=True)
class SweptParameter(Generic[Sc]):
    """The one parameter of a scenario that tables and sweeps vary (``--p0``).

    Attributes:
        set: ``set(scenario, value)`` → the scenario with it set to ``value``
            (the gate world's prior ``p0``; the doors world's, every door's).
        get: ``get(scenario)`` → its value as printed (a number, or one per part of
            the world, e.g. one per door).
        name: what it is called in tables and sweeps.
    """

    set: Callable[[Sc, float], Sc]
    get: Callable[[Sc], float | list[float]]
    name: str = "p0"


@dataclass(frozen=True, slots=True)
class TruthSchema(Generic[Sc]):
    """What a trial's hidden truth is made of, in its summary and on the CLI.

    Attributes:
        keys: the JSON fields of the truth in a trial's summary (the values of
            ``Domain.truth_fields``), each a finite number or a list of them; the
            experiments store checks records by them.
        unit: the unit the CLI prints after them (``cm`` for a width).
        parse: ``parse(scenario, fields)`` → the domain's truth from ``--truth
            KEY=VALUE`` fields (raises ``ValueError`` for a bad one). Without it, a
            truth of one key is that key's value, and ``--truth`` is refused otherwise.
    """

    keys: tuple[str, ...]
    unit: str = ""
    parse: Callable[[Sc, Mapping[str, Any]], Any] | None = None


@dataclass(frozen=True, slots=True)
class DomainSpec(Generic[Sc]):
    """Everything pacs needs of one domain: how to read, vary, show and instantiate it.

    Attributes:
        name: the value of a scenario file's ``domain`` key.
        scenario_type: the class of its scenario values.
        codec: how its scenarios are read and written (:class:`ScenarioCodec`).
        make: ``make(scenario, planning, estimator=None, model=None)`` → a
            :class:`Domain` whose planners search with ``planning`` (a
            :class:`~pacs.core.config.PlanningConfig`) and whose ``planning`` it is.
        truth: what a trial's hidden truth is made of (:class:`TruthSchema`).
        swept: the parameter tables and sweeps vary (:class:`SweptParameter`);
            without it, ``table1`` and ``sweep`` refuse the domain.
        override: ``override(scenario, **options)`` → the scenario with the CLI's
            options about the world set (``p0``, ``improvement``, ``speed``; ``None``
            leaves a value as it is). Options about planning are not the scenario's:
            they go into the :class:`~pacs.core.config.PlanningConfig`. Without it:
            ``p0`` through ``swept``, the others refused when given.
        scene: ``scene(scenario, truth)`` → the world as geometry
            (:class:`~pacs.core.scene.Scene`) for simulated robots and recordings;
            ``truth`` is a trial's ``truth`` mapping, or ``None`` when not known.
            Without it, ``--robot irsim`` refuses the domain and recordings show no
            map.
        learn: ``learn(scenario, n_cases, seed)`` → the fitted learned model of
            ``pacs learn`` (its ``meta`` has ``training`` and ``held_out``).
        n_points: ``n_points(domain)`` → the number of observation points (``pacs plan``).
        warm_up: compiles (or loads from the cache) the domain's compiled kernels,
            once per process, so that no run timed on the measured clock pays for it.
        improvement: ``improvement(scenario)`` → its improvement estimator's name.
        threads: whether its planner searches with ``PlanningConfig.workers`` threads.
        paper: whether the paper's Table 1 is the reference of its tables.
        presentation: the figures' and the animation's hooks.
    """

    name: str
    scenario_type: type[Sc]
    codec: ScenarioCodec[Sc]
    make: Callable[..., Domain[Any, Any, Any]]
    truth: TruthSchema[Sc]
    swept: SweptParameter[Sc] | None = None
    override: Callable[..., Sc] | None = None
    scene: Callable[[Sc, Mapping[str, Any] | None], Scene] | None = None
    learn: Callable[[Sc, int, int], LearnedModel] | None = None
    n_points: Callable[[Any], int] | None = None
    warm_up: Callable[[], None] | None = None
    improvement: Callable[[Sc], str] = _unknown_improvement
    threads: bool = False
    paper: bool = False
    presentation: Presentation = field(default_factory=Presentation)

    def __post_init__(self) -> None:
        """Refuse a spec whose parts are of the wrong kind (one line naming the field).

        Raises:
            TypeError: ``name`` not a non-empty string, ``scenario_type`` not a class,
                ``codec``/``truth``/``swept``/``presentation`` not of their types.
        """
        if not (isinstance(self.name, str) and self.name):
            raise TypeError(f"DomainSpec.name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.scenario_type, type):
            raise TypeError(f"DomainSpec.scenario_type must be a class, got {self.scenario_type!r}")
        for attr, kind in (
            ("codec", ScenarioCodec),
            ("truth", TruthSchema),
            ("presentation", Presentation),
        ):
            if not isinstance(getattr(self, attr), kind):
                raise TypeError(f"DomainSpec.{attr} must be a {kind.__name__}")
        if self.swept is not None and not isinstance(self.swept, SweptParameter):
            raise TypeError("DomainSpec.swept must be a SweptParameter or None")
        keys = self.truth.keys
        if not (isinstance(keys, tuple) and keys and all(isinstance(k, str) and k for k in keys)):
            raise TypeError(f"TruthSchema.keys must be a non-empty tuple of names, got {keys!r}")


_REGISTRY: dict[str, DomainSpec] = {}
#: Domain name → the plug-in (entry point name) that registered it.
_PLUGIN_OF: dict[str, str] = {}
#: Called once, the first time a name is not registered (the plug-ins' loader).
_FALLBACK: list[Callable[[], object]] = []


def on_unknown(loader: Callable[[], object]) -> None:
    """Run ``loader`` once, the first time a domain name is not found (then look again)."""
    _FALLBACK.append(loader)


def load_pending() -> bool:
    """Run the pending loaders (the plug-ins' scan); whether any ran."""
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


def plugin_of(name: str) -> str | None:
    """The plug-in (entry point) that registered domain ``name``; ``None`` if built in."""
    return _PLUGIN_OF.get(name)


def registered() -> tuple[str, ...]:
    """Names of the registered domains, in registration order."""
    return tuple(_REGISTRY)


def spec(name: str) -> DomainSpec:
    """The registered domain ``name`` (one-line :class:`ScenarioError` if unknown)."""
    if name not in _REGISTRY and load_pending():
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
    keys = found.truth.keys
    unknown = sorted(set(fields) - set(keys))
    if unknown or set(fields) != set(keys):
        raise ScenarioError(
            f"--truth of domain {found.name!r} takes {', '.join(k + '=...' for k in keys)}"
            + (f" (not {unknown[0]!r})" if unknown else "")
        )
    try:
        if found.truth.parse is not None:
            return found.truth.parse(scenario, fields)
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


def scene_of(scenario: Any, truth: Mapping[str, Any] | None = None) -> Scene | None:
    """``scenario``'s world as geometry (its domain's ``scene`` hook) for a trial's truth.

    ``None`` when there is no scenario, it is one of no registered domain, or its
    domain has no ``scene``.
    """
    if scenario is None:
        return None
    try:
        make = spec_of(scenario).scene
    except ScenarioError:
        return None
    return None if make is None else make(scenario, truth)
