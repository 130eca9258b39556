"""The domain registry: a scenario file names its domain (like Gymnasium's ``make(id)``).

A domain registers a :class:`DomainSpec` once (in :mod:`pacs.domains`, above
the domains, so that the core imports none of them); a scenario file picks one
with a top-level ``domain = "..."`` key, :data:`DEFAULT_DOMAIN` when absent.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from pacs.core.estimators import LearnedModel
from pacs.core.resources import ScenarioError, parse_toml
from pacs.core.scheduler import Domain

#: The domain of a scenario file without a ``domain`` key.
DEFAULT_DOMAIN = "gate"


@dataclass(frozen=True, slots=True)
class DomainSpec:
    """How to read, write, vary and instantiate one domain's scenarios.

    Attributes:
        name: the value of a scenario file's ``domain`` key.
        scenario_type: the class of its scenario values.
        from_dict: parsed TOML (without the ``domain`` key) and a fallback name →
            a validated scenario (raises :class:`ScenarioError`).
        to_toml: scenario → TOML text that :func:`parse` reads back.
        make: ``make(scenario, estimator=None, model=None)`` → a :class:`Domain`.
        vary: ``vary(scenario, value)`` → the scenario with the parameter that
            tables and sweeps vary (the gate world: the prior ``p0``) set.
        node_time: the default planning configuration a scenario file carries
            (modelled seconds per node ``τ``), used when the runner is given none.
        override: ``override(scenario, **options)`` → the scenario with the CLI's
            options set (``p0``, ``improvement``, ``node_time``, ``share_searches``,
            ``speed``, ``prune_by_bound``; ``None`` or ``False`` leaves a value as it is).
        builtins: built-in scenario name → its TOML text loader.
        truth_keys: the JSON fields of the hidden truth in a trial's summary
            (``Domain.truth_fields``; the gate world's ``width``), each a finite
            number or a list of them; the experiments store checks records by them.
        learn: ``learn(scenario, n_cases, seed)`` → the fitted learned model of
            ``pacs learn`` (its ``meta`` has ``training`` and ``held_out``).
        n_points: ``n_points(domain)`` → the number of observation points (``pacs plan``).
        warm_up: compiles (or loads from the cache) the domain's compiled kernels,
            so that the first run timed on the measured clock does not pay for it.
    """

    name: str
    scenario_type: type
    from_dict: Callable[[dict[str, Any], str], Any]
    to_toml: Callable[[Any], str]
    make: Callable[..., Domain[Any, Any, Any]]
    vary: Callable[[Any, float], Any]
    node_time: Callable[[Any], float]
    override: Callable[..., Any]
    builtins: Mapping[str, Callable[[], str]] = field(default_factory=dict)
    truth_keys: tuple[str, ...] = ("width",)
    learn: Callable[[Any, int, int], LearnedModel] | None = None
    n_points: Callable[[Any], int] | None = None
    warm_up: Callable[[], None] | None = None


_REGISTRY: dict[str, DomainSpec] = {}


def register(spec: DomainSpec) -> None:
    """Register a domain (once per name)."""
    if spec.name in _REGISTRY and _REGISTRY[spec.name] != spec:
        raise ValueError(f"domain {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec


def registered() -> tuple[str, ...]:
    """Names of the registered domains, in registration order."""
    return tuple(_REGISTRY)


def spec(name: str) -> DomainSpec:
    """The registered domain ``name`` (one-line :class:`ScenarioError` if unknown)."""
    try:
        return _REGISTRY[name]
    except KeyError:
        names = ", ".join(_REGISTRY) or "none"
        raise ScenarioError(f"unknown domain {name!r} (registered: {names})") from None


def spec_of(scenario: Any) -> DomainSpec:
    """The registered domain whose scenarios ``scenario`` is one of."""
    for s in _REGISTRY.values():
        if isinstance(scenario, s.scenario_type):
            return s
    raise ScenarioError(f"no registered domain has scenarios of type {type(scenario).__name__}")


def parse(text: str, name: str = "custom") -> Any:
    """Parse a scenario TOML ``text`` of any registered domain."""
    data = parse_toml(text)
    domain = data.pop("domain", DEFAULT_DOMAIN)
    if not isinstance(domain, str):
        raise ScenarioError("domain must be a string naming a registered domain")
    return spec(domain).from_dict(data, name)
