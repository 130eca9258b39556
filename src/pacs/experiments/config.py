"""What an experiment runs: its configuration, as ``config.json`` stores it (model §10).

An :class:`ExperimentConfig` names the scenario, the cells (``τ`` × ``p0``), the
trials per cell, the clock, the modes, the planning options and whether a
driving robot keeps moving (model §6.3); a rerun must
match it (:meth:`ExperimentConfig.same_experiment`). :func:`cell_digest` is what
makes one cell's trials what they are, carried by each of its records.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from pacs.core.config import MAX_NODE_TIME, PlanningConfig
from pacs.core.modes import MODES, PAPER_MODES
from pacs.core.resources import ScenarioError, parse_toml
from pacs.domains import parse_scenario, planning_defaults, scenario_to_toml, spec_of, vary

KINDS = ("table1", "sweep")
EXPERIMENT_CLOCKS = ("modelled", "measured")
#: Largest ``config.json`` read (bytes); a real one is a few kB.
MAX_CONFIG_BYTES = 1 << 20
#: Most trials (cells × trials per cell) in one experiment: its records are held in
#: memory (measured: about 11 kB per trial of four modes), so a run's records stay
#: under about 2.2 GB.
MAX_TRIALS = 200_000
#: Hex digits of a record's ``experiment`` digest (:func:`cell_digest`).
DIGEST_DIGITS = 16
#: Why ``keep_moving`` is refused for a robot without limits (``pacs run``, ``table1``, ``sweep``).
KEEP_MOVING_NEEDS_LIMITS = "--keep-moving: the robot has no limits to brake by (--robot dynamic)"


def _is_int(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_finite(x: object) -> bool:
    return (isinstance(x, float) or _is_int(x)) and math.isfinite(x)  # type: ignore[arg-type]


class ExperimentError(ValueError):
    """An experiment cannot run as asked (one-line message)."""


@dataclass(frozen=True, slots=True)
class ExperimentConfig:
    """What an experiment runs; stored as ``config.json`` in its directory.

    Attributes:
        kind: ``"table1"`` or ``"sweep"``.
        scenario: the scenario as TOML (so the directory is self-describing).
        p0s: initial probabilities, ascending.
        node_times: planning speeds ``τ`` (s/node), ascending.
        trials: trials per cell.
        seed: base seed.
        clock: ``"modelled"`` or ``"measured"``.
        model: the learned model's JSON text (``pacs learn``), or ``None`` for the
            scenario's default; absent from ``config.json`` when ``None``.
        modes: the modes every trial runs, in report order (keys of
            :data:`~pacs.core.modes.MODES`, ``sequential`` first); absent from
            ``config.json`` when they are the paper's four.
        planning: the runner's planning options over the scenario file's defaults
            (e.g. ``(("prune_by_bound", True),)``), sorted by name; absent from
            ``config.json`` when there are none. With ``clock`` and each cell's
            ``τ`` they make the cell's :class:`~pacs.core.config.PlanningConfig`
            (:meth:`planning_config`).
        keep_moving: a driving robot is not braked between refinement iterations
            (``--keep-moving``, model §6.3; :func:`~pacs.core.sim.run_trial`'s
            ``keep_moving``); absent from ``config.json`` when off, so the file and
            the records' digests of every other experiment are unchanged.
    """

    kind: str
    scenario: str
    p0s: tuple[float, ...]
    node_times: tuple[float, ...]
    trials: int
    seed: int
    clock: str = "modelled"
    model: str | None = None
    modes: tuple[str, ...] = PAPER_MODES
    planning: tuple[tuple[str, bool | int], ...] = ()
    keep_moving: bool = False

    def planning_config(self, node_time: float) -> PlanningConfig:
        """The planning configuration of its cells at ``τ = node_time`` (s/node)."""
        defaults = planning_defaults(parse_scenario(self.scenario))
        return defaults.with_options(clock=self.clock, node_time=node_time, **dict(self.planning))

    def to_json(self) -> str:
        doc = asdict(self)
        if self.model is None:  # the file of an experiment without a model is unchanged
            del doc["model"]
        if self.modes == PAPER_MODES:  # nor is one of the paper's modes
            del doc["modes"]
        else:
            doc["modes"] = list(self.modes)
        if self.planning:
            doc["planning"] = dict(self.planning)
        else:
            del doc["planning"]
        if not self.keep_moving:  # nor is one whose robot brakes after every step
            del doc["keep_moving"]
        doc["p0s"] = list(self.p0s)
        doc["node_times"] = list(self.node_times)
        return json.dumps(doc, indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_json(cls, text: str) -> ExperimentConfig:
        """Parse and check a ``config.json``; :class:`ExperimentError` if it is not one."""
        bad = ExperimentError("not an experiment configuration")
        try:
            doc = json.loads(text)
        except (ValueError, RecursionError):
            raise bad from None
        optional = {"model", "modes", "planning", "keep_moving"}
        if not isinstance(doc, dict) or set(doc) - optional != set(cls.__slots__) - optional:
            raise bad
        model = doc.get("model")
        modes = doc.get("modes", list(PAPER_MODES))
        planning = doc.get("planning", {})
        keep_moving = doc.get("keep_moving", False)
        lists = doc["p0s"], doc["node_times"]
        if not (
            doc["kind"] in KINDS
            and doc["clock"] in EXPERIMENT_CLOCKS
            and isinstance(doc["scenario"], str)
            and all(_is_int(doc[k]) for k in ("trials", "seed"))
            and all(isinstance(v, list) and all(_is_finite(x) for x in v) for v in lists)
            and (model is None or isinstance(model, str))
            and isinstance(modes, list)
            and _valid_modes(modes)
            and _valid_planning(planning)
            and isinstance(keep_moving, bool)
        ):
            raise bad
        p0s, taus = (tuple(float(x) for x in v) for v in lists)
        return cls(
            doc["kind"], doc["scenario"], p0s, taus, doc["trials"], doc["seed"], doc["clock"],
            model, tuple(modes), tuple(sorted(planning.items())), keep_moving,
        )  # fmt: skip

    def normalised(self) -> ExperimentConfig:
        """The same experiment with its p0 and ``τ`` values in ascending order."""
        return ExperimentConfig(
            self.kind, self.scenario, tuple(sorted(self.p0s)), tuple(sorted(self.node_times)),
            self.trials, self.seed, self.clock, self.model, self.modes, self.planning,
            self.keep_moving,
        )  # fmt: skip

    def same_experiment(self, other: ExperimentConfig) -> bool:
        """Whether ``other`` runs the same trials, planned the same way.

        Equal but for where the planning options are written: in ``planning``, or
        (directories written before there was a planning configuration) as the
        scenario's own ``[planner]`` defaults. Each cell's
        :meth:`planning_config` must be equal, and the scenarios equal once
        those defaults are left out.
        """
        mine, theirs = (
            dataclasses.replace(self, scenario="", planning=()),
            dataclasses.replace(other, scenario="", planning=()),
        )
        if mine != theirs or _without_planning(self.scenario) != _without_planning(other.scenario):
            return False
        try:
            return all(self.planning_config(t) == other.planning_config(t) for t in self.node_times)
        except ScenarioError:
            return False

    def digest(self, node_time: float) -> str:
        """The :func:`cell_digest` of its cells at ``τ = node_time`` (records' ``experiment``)."""
        return cell_digest(
            self.scenario, self.planning_config(node_time), self.model, self.keep_moving
        )

    def robot(self) -> str:
        """The robot its trials simulate, as the reports name it (model §6.3).

        Returns:
            ``"ideal"`` (the paper's robot: its scenario gives no limits),
            ``"dynamic"`` (braked to rest after every planning step) or
            ``"dynamic, keeping moving"``.
        """
        if not _drives(parse_scenario(self.scenario)):
            return "ideal"
        return "dynamic, keeping moving" if self.keep_moving else "dynamic"

    def cells(self) -> list[tuple[float, float]]:
        return [(tau, p0) for tau in self.node_times for p0 in self.p0s]

    def truth_keys(self) -> tuple[str, ...]:
        """The truth fields of its records: its scenario's domain's (e.g. ``width``)."""
        return spec_of(parse_scenario(self.scenario)).truth.keys

    def seeds(self) -> range:
        return range(self.seed, self.seed + self.trials)

    @property
    def total(self) -> int:
        """Trials in the whole experiment (every cell)."""
        return len(self.p0s) * len(self.node_times) * self.trials


#: The planning options an experiment may set over its scenario's defaults, and their types.
PLANNING_OPTIONS: dict[str, type] = {"share_searches": bool, "prune_by_bound": bool, "workers": int}


def cell_digest(
    scenario: str, planning: PlanningConfig, model: str | None, keep_moving: bool = False
) -> str:
    """What makes a cell's trials what they are, as a short digest (a record's ``experiment``).

    The scenario (without the planning defaults of its ``[planner]`` table, which
    ``planning`` holds; a driving robot's limits are in its ``[robot]`` table), the
    cell's planning configuration (clock, ``τ``, options), the learned model and
    ``keep_moving``: two records of one ``(τ, p0, seed, mode)`` with the same
    digest are the same trial; a record of another experiment (another speed, say)
    has another digest, and the store refuses it. ``keep_moving`` enters the digest
    only when on, so every digest written before it existed is unchanged.
    """
    doc: dict[str, Any] = {
        "scenario": _without_planning(scenario),
        "planning": asdict(planning),
        "model": model,
    }
    if keep_moving:
        doc["keep_moving"] = True
    text = json.dumps(doc, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:DIGEST_DIGITS]


def _without_planning(scenario: str) -> dict[str, Any] | None:
    """A scenario's TOML without the planning defaults of its ``[planner]`` table."""
    try:
        data = parse_toml(scenario)
    except ScenarioError:
        return None
    planner = data.get("planner")
    if isinstance(planner, dict):
        for key in PLANNING_OPTIONS:
            planner.pop(key, None)
    return data


def _drives(scenario: Any) -> bool:
    """Whether the scenario's robot has limits (model §6.3), as its domain's body says.

    The domain is made without loading its compiled kernels (nothing is planned).
    """
    found = spec_of(scenario)
    return not found.make(scenario, planning_defaults(scenario)).body.dynamics.ideal


def _valid_planning(planning: Any) -> bool:
    """A mapping of known planning options to values a configuration accepts."""
    if not isinstance(planning, dict) or not set(planning) <= set(PLANNING_OPTIONS):
        return False
    if not all(type(v) is PLANNING_OPTIONS[k] for k, v in planning.items()):
        return False
    try:
        PlanningConfig(**planning)
    except ScenarioError:
        return False
    return True


def _valid_modes(modes: list[Any]) -> bool:
    """Distinct known modes, sequential among them (every reduction is against it)."""
    return (
        all(isinstance(m, str) and m in MODES for m in modes)
        and len(set(modes)) == len(modes)
        and "sequential" in modes
    )


def make_config(
    kind: str,
    scenario: Any,
    p0s: Sequence[float],
    trials: int,
    seed: int,
    node_times: Sequence[float] | None = None,
    clock: str = "modelled",
    model: str | None = None,
    modes: Sequence[str] = tuple(MODES),
    planning: dict[str, bool | int | None] | None = None,
    keep_moving: bool = False,
) -> ExperimentConfig:
    """Validate arguments into an :class:`ExperimentConfig` (values sorted, bounded).

    ``planning`` holds the runner's planning options over the scenario's defaults
    (:data:`PLANNING_OPTIONS`; ``None`` values are left out).

    ``model`` is a learned model's JSON text, checked by the caller (the CLI loads it).
    ``modes`` are put in the order of :data:`~pacs.core.modes.MODES`.
    ``keep_moving`` needs a robot that drives (the scenario's ``[robot]`` limits,
    e.g. ``override(scenario, robot="dynamic")``): :data:`KEEP_MOVING_NEEDS_LIMITS`
    otherwise.
    """
    if not _valid_modes(list(modes)):
        raise ExperimentError(
            f"--modes must be distinct modes including sequential, of: {', '.join(MODES)}"
        )
    if kind not in KINDS:
        raise ExperimentError(f"unknown experiment kind {kind!r}")
    if trials < 1:
        raise ExperimentError("--trials must be at least 1")
    if seed < 0:
        raise ExperimentError(f"--seed must be non-negative, got {seed}")
    if not p0s:
        raise ExperimentError("--p0 needs at least one value")
    for p0 in p0s:
        if not 0.0 < p0 < 1.0:
            raise ExperimentError(f"p0 must be in (0, 1), got {p0:g}")
    options = {k: v for k, v in (planning or {}).items() if v is not None}
    if not _valid_planning(options):
        raise ExperimentError(f"not planning options of an experiment: {options!r:.80}")
    taus = tuple(node_times) if node_times else (planning_defaults(scenario).node_time,)
    for tau in taus:
        if not 0.0 <= tau <= MAX_NODE_TIME:
            raise ExperimentError(
                f"node time must be non-negative and at most {MAX_NODE_TIME:g} s/node, got {tau:g}"
            )
    for p0 in p0s:  # each cell must be a valid scenario (ScenarioError otherwise)
        vary(scenario, p0)
    if clock not in EXPERIMENT_CLOCKS:
        raise ExperimentError(f"unknown clock {clock!r}")
    if keep_moving and not _drives(scenario):
        raise ExperimentError(KEEP_MOVING_NEEDS_LIMITS)
    if len(set(p0s)) != len(p0s) or len(set(taus)) != len(taus):
        raise ExperimentError("p0 and node-time values must be distinct")
    total = len(p0s) * len(taus) * trials
    if total > MAX_TRIALS:
        raise ExperimentError(
            f"{total} trials ({len(taus) * len(p0s)} cells × {trials}) exceed the limit of "
            f"{MAX_TRIALS} per experiment; split it over several --out directories"
        )
    return ExperimentConfig(
        kind, scenario_to_toml(scenario), tuple(sorted(float(p) for p in p0s)),
        tuple(sorted(float(t) for t in taus)), trials, seed, clock, model,
        tuple(m for m in MODES if m in modes), tuple(sorted(options.items())), bool(keep_moving),
    )  # fmt: skip
