"""The experiments store: one results directory, locked, validated, never lost (model §10).

Layout of a results directory::

    .pacs.lock    an exclusive lock held by the one run writing here (``filelock``)
    config.json   the experiment's arguments (a rerun must match them)
    trials.jsonl  one line per trial and mode, appended as each trial finishes
    trials.rejected  lines the repair dropped (invalid, duplicated, incomplete), kept
    table.csv, table.md, and a figure    written when every trial is done

Guarantees:

* one writer: a second run on the same directory is refused while the first
  holds the lock;
* every record of ``trials.jsonl`` is checked against the trial schema (types,
  finite numbers, the seed an int, the cell one of the configuration's); the
  first valid record of a trial and mode wins, so an appended stub, a
  duplicate or an altered copy never replaces a genuine record; what is dropped
  is reported and moved to ``trials.rejected``;
* files are never followed through symbolic links, temporary files are created
  exclusively in the directory and renamed into place;
* ``config.json`` is written only once the run has really started (a failed
  start leaves nothing that refuses the corrected rerun); a configuration
  without any trial is replaceable;
* a directory that is not writable is opened read-only: a finished experiment
  can still be summarised.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import json
import logging
import math
import os
import stat
import tempfile
from collections.abc import Collection, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from pacs.core.config import PlanningConfig
from pacs.core.resources import ScenarioError, parse_toml
from pacs.core.scheduler import CASES
from pacs.core.sim import MODES, PAPER_MODES
from pacs.domains import parse_scenario, planning_defaults, scenario_to_toml, spec_of, vary

log = logging.getLogger(__name__)

TRIALS_FILE = "trials.jsonl"
CONFIG_FILE = "config.json"
REJECTED_FILE = "trials.rejected"
LOCK_FILE = ".pacs.lock"
KINDS = ("table1", "sweep")
EXPERIMENT_CLOCKS = ("modelled", "measured")
#: Largest ``config.json`` read (bytes); a real one is a few kB.
MAX_CONFIG_BYTES = 1 << 20
#: Longest line of ``trials.jsonl`` parsed (bytes); a real record is under 1 kB.
MAX_LINE_BYTES = 1 << 16
#: Most trials (cells × trials per cell) in one experiment: its records are held in
#: memory (measured: about 11 kB per trial of four modes), so a run's records stay
#: under about 2.2 GB.
MAX_TRIALS = 200_000
#: Largest planning speed accepted (s/node); the paper's is 5e-4.
MAX_NODE_TIME = 1.0
PWA_KEYS = ("options_run", "resumed", "states_predicted")
_FLOAT_FIELDS = ("t_decide", "t_arrive", "planning_time", "hidden_planning_time")
_RECORD_KEYS = frozenset(
    {"node_time", "p0", "mode", "seed", "route", "nodes", "observations", "cases", "pwa"}
    | set(_FLOAT_FIELDS)
    | {"stopped_planning_time"}
)
#: Fields a record may lack: mode overlap's, and the measured clock's waiting (model §9).
_OPTIONAL_KEYS = frozenset({"overlap", "scheduler_time"})
#: The truth fields of the gate world (the default of :func:`check_record`).
GATE_TRUTH = ("width",)

TrialKey = tuple[float, float, int]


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
            :data:`~pacs.core.sim.MODES`, ``sequential`` first); absent from
            ``config.json`` when they are the paper's four.
        planning: the runner's planning options over the scenario file's defaults
            (e.g. ``(("prune_by_bound", True),)``), sorted by name; absent from
            ``config.json`` when there are none. With ``clock`` and each cell's
            ``τ`` they make the cell's :class:`~pacs.core.config.PlanningConfig`
            (:meth:`planning_config`).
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
        optional = {"model", "modes", "planning"}
        if not isinstance(doc, dict) or set(doc) - optional != set(cls.__slots__) - optional:
            raise bad
        model = doc.get("model")
        modes = doc.get("modes", list(PAPER_MODES))
        planning = doc.get("planning", {})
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
        ):
            raise bad
        p0s, taus = (tuple(float(x) for x in v) for v in lists)
        return cls(
            doc["kind"], doc["scenario"], p0s, taus, doc["trials"], doc["seed"], doc["clock"],
            model, tuple(modes), tuple(sorted(planning.items())),
        )  # fmt: skip

    def normalised(self) -> ExperimentConfig:
        """The same experiment with its p0 and ``τ`` values in ascending order."""
        return ExperimentConfig(
            self.kind, self.scenario, tuple(sorted(self.p0s)), tuple(sorted(self.node_times)),
            self.trials, self.seed, self.clock, self.model, self.modes, self.planning,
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

    def cells(self) -> list[tuple[float, float]]:
        return [(tau, p0) for tau in self.node_times for p0 in self.p0s]

    def truth_keys(self) -> tuple[str, ...]:
        """The truth fields of its records: its scenario's domain's (e.g. ``width``)."""
        return spec_of(parse_scenario(self.scenario)).truth_keys

    def seeds(self) -> range:
        return range(self.seed, self.seed + self.trials)

    @property
    def total(self) -> int:
        """Trials in the whole experiment (every cell)."""
        return len(self.p0s) * len(self.node_times) * self.trials


#: The planning options an experiment may set over its scenario's defaults, and their types.
PLANNING_OPTIONS: dict[str, type] = {"share_searches": bool, "prune_by_bound": bool, "workers": int}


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
) -> ExperimentConfig:
    """Validate arguments into an :class:`ExperimentConfig` (values sorted, bounded).

    ``planning`` holds the runner's planning options over the scenario's defaults
    (:data:`PLANNING_OPTIONS`; ``None`` values are left out).

    ``model`` is a learned model's JSON text, checked by the caller (the CLI loads it).
    ``modes`` are put in the order of :data:`~pacs.core.sim.MODES`.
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
        tuple(m for m in MODES if m in modes), tuple(sorted(options.items())),
    )  # fmt: skip


# -- the trial schema ------------------------------------------------------------------


def _is_int(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_finite(x: object) -> bool:
    return (isinstance(x, float) or _is_int(x)) and math.isfinite(x)  # type: ignore[arg-type]


def _counts(x: object, keys: Sequence[str]) -> bool:
    return (
        isinstance(x, dict)
        and sorted(x) == sorted(keys)
        and all(_is_int(v) and v >= 0 for v in x.values())
    )


def _is_truth(x: object) -> bool:
    """A truth field: a finite number, or a non-empty list of them (one per door)."""
    if isinstance(x, list):
        return bool(x) and all(_is_finite(v) for v in x)
    return _is_finite(x)


def check_record(
    rec: object,
    cells: Collection[tuple[float, float]],
    seeds: range,
    truth_keys: Sequence[str] = GATE_TRUTH,
) -> str | None:
    """Why ``rec`` is not a valid trial record (``None`` if it is one).

    Args:
        rec: a parsed line of ``trials.jsonl``.
        cells: the experiment's ``(node_time, p0)`` cells.
        seeds: the experiment's seeds.
        truth_keys: the domain's truth fields (``DomainSpec.truth_keys``).
    """
    if not isinstance(rec, dict):
        return "not an object"
    if set(rec) - _OPTIONAL_KEYS != _RECORD_KEYS | set(truth_keys):
        return "wrong fields"
    if not (_is_finite(rec["node_time"]) and _is_finite(rec["p0"])):
        return "cell not numeric"
    if (rec["node_time"], rec["p0"]) not in cells:
        return "cell not in the configuration"
    seed = rec["seed"]
    if not (_is_int(seed) and seed in seeds):
        return "seed not one of the experiment's"
    if not (isinstance(rec["mode"], str) and rec["mode"] in MODES):
        return "bad mode"
    if not isinstance(rec["route"], str):
        return "bad route"
    times = [rec[k] for k in (*_FLOAT_FIELDS, "stopped_planning_time")]
    times += [rec["scheduler_time"]] if "scheduler_time" in rec else []
    if not all(_is_finite(t) and t >= 0 for t in times) or not all(
        _is_truth(rec[k]) for k in truth_keys
    ):
        return "times not finite non-negative numbers"
    if not rec["t_decide"] > 0 or rec["t_arrive"] < rec["t_decide"]:
        return "inconsistent times"
    if not (_is_int(rec["nodes"]) and rec["nodes"] >= 0):
        return "bad node count"
    obs = rec["observations"]
    if not (
        isinstance(obs, list)
        and all(isinstance(o, list) and all(_is_finite(v) for v in o) for o in obs)
    ):
        return "bad observations"
    if not (_counts(rec["cases"], CASES) and _counts(rec["pwa"], PWA_KEYS)):
        return "bad case or PWA counts"
    if "overlap" in rec and not _overlap_ok(rec["overlap"]):
        return "bad overlap fields"
    return None


def _overlap_ok(f: Any) -> bool:
    """A record's ``overlap`` fields (:func:`pacs.core.trace.overlap_fields`) are well formed."""
    if not (isinstance(f, dict) and set(f) == {"initial", "hidden", "segment_limited", "detour"}):
        return False
    counts = f["initial"], f["segment_limited"]
    return (
        all(_is_int(n) and n >= 0 for n in counts)
        and f["segment_limited"] <= f["initial"]
        and all(_is_finite(f[k]) and f[k] >= -1e-9 for k in ("hidden", "detour"))
    )


def record_key(rec: dict[str, Any]) -> TrialKey:
    return (float(rec["node_time"]), float(rec["p0"]), int(rec["seed"]))


@dataclass(slots=True)
class Loaded:
    """What :func:`load_trials` found: complete trials in order, and what it dropped."""

    records: list[dict[str, Any]] = field(default_factory=list)
    dropped: dict[str, list[bytes]] = field(default_factory=dict)
    torn: bool = False

    @property
    def dirty(self) -> bool:
        """Whether the file holds anything besides the kept records."""
        return self.torn or any(self.dropped.values())

    def drop(self, why: str, line: bytes) -> None:
        self.dropped.setdefault(why, []).append(line)


def load_trials(path: Path, config: ExperimentConfig) -> Loaded:
    """Read ``trials.jsonl``, keeping the first valid complete trial of each key.

    A line longer than :data:`MAX_LINE_BYTES`, unparsable, failing
    :func:`check_record`, repeating a trial and mode already read, or belonging
    to a trial that lacks a mode or whose modes disagree on the true width is
    dropped (a torn last line too).
    """
    out = Loaded()
    cells, seeds, truth = set(config.cells()), config.seeds(), config.truth_keys()
    modes = config.modes
    groups: dict[TrialKey, dict[str, tuple[dict[str, Any], bytes]]] = {}
    with _open_regular(path, os.O_RDONLY) as fd, open(fd, "rb", closefd=False) as f:
        while line := f.readline(MAX_LINE_BYTES + 1):
            if not line.endswith(b"\n"):
                if len(line) > MAX_LINE_BYTES:
                    out.drop("too long", line[:200] + b"...")
                    while (rest := f.readline(MAX_LINE_BYTES)) and not rest.endswith(b"\n"):
                        pass
                    continue
                out.torn = True  # a killed writer's last line: not a record
                out.drop("torn", line)
                break
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except (ValueError, RecursionError):
                out.drop("unparsable", line)
                continue
            why = check_record(rec, cells, seeds, truth)
            if why is not None:
                out.drop(why, line)
                continue
            g = groups.setdefault(record_key(rec), {})
            if rec["mode"] in g:
                out.drop("duplicate", line)
                continue
            g[rec["mode"]] = (rec, line)
    for g in groups.values():
        lines = [line for _, line in g.values()]
        if set(g) != set(modes):
            for line in lines:
                out.drop("incomplete trial", line)
        elif len({json.dumps([g[m][0][k] for k in truth]) for m in modes}) != 1:
            for line in lines:
                out.drop("modes disagree on the width", line)
        else:
            out.records.extend(g[m][0] for m in modes)
    return out


# -- files: no links followed, temporary files exclusive -------------------------------


@contextlib.contextmanager
def _open_regular(path: Path, flags: int, mode: int = 0o644) -> Iterator[int]:
    """Open a regular file without following a link (a FIFO or device is refused)."""
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, mode)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ExperimentError(f"{path} is a symbolic link; refusing to follow it") from None
        raise
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ExperimentError(f"{path} is not a regular file")
        os.set_blocking(fd, True)
        yield fd
    finally:
        os.close(fd)


def read_bounded(path: Path, limit: int) -> bytes:
    """The contents of a regular file of at most ``limit`` bytes (not through a link)."""
    with _open_regular(path, os.O_RDONLY) as fd:
        if os.fstat(fd).st_size > limit:
            raise ExperimentError(f"{path} is larger than {limit} bytes")
        with open(fd, "rb", closefd=False) as f:
            data = f.read(limit + 1)
    if len(data) > limit:
        raise ExperimentError(f"{path} is larger than {limit} bytes")
    return data


def _exists(path: Path) -> bool:
    return os.path.lexists(path)


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through an exclusive temporary file and a rename.

    The rename replaces a symbolic link planted at ``path`` rather than its target.
    """
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A fresh temporary file beside ``path`` (``O_EXCL``), renamed onto it on success."""
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.fchmod(fd, 0o644)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


# -- the store ------------------------------------------------------------------------


class Store:
    """An experiment directory opened for one run (use as a context manager).

    Args:
        out: the results directory (created if missing).
        config: the experiment to run or summarise there.
    """

    def __init__(self, out: Path, config: ExperimentConfig) -> None:
        self.out = out
        self.config = config.normalised()
        self.trials_path = out / TRIALS_FILE
        self.config_path = out / CONFIG_FILE
        self.read_only = False
        self.records: list[dict[str, Any]] = []
        self._loaded = Loaded()
        self._lock: FileLock | None = None
        self._fd: int | None = None
        self._config_ok = False
        self._cells = set(self.config.cells())
        self._truth_keys = self.config.truth_keys()

    def __enter__(self) -> Store:
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _open(self) -> None:
        out = self.out
        if _exists(out) and not out.is_dir():
            raise ExperimentError(f"--out {out} exists and is not a directory")
        out.mkdir(parents=True, exist_ok=True)
        self.read_only = not os.access(out, os.W_OK)
        if not self.read_only:
            lock = FileLock(out / LOCK_FILE, timeout=0)
            try:
                lock.acquire()
            except Timeout:
                raise ExperimentError(
                    f"{out} is in use by another run (locked); wait for it or use another --out"
                ) from None
            except OSError as exc:
                if exc.errno not in (errno.EACCES, errno.EPERM, errno.EROFS):
                    raise
                self.read_only = True
            else:
                self._lock = lock
        self._check_config()
        if _exists(self.trials_path):
            self._loaded = load_trials(self.trials_path, self.config)
        self.records = list(self._loaded.records)
        if self._loaded.dirty:
            counts = ", ".join(f"{len(v)} {k}" for k, v in self._loaded.dropped.items())
            log.warning(
                "%s: dropped %d lines (%s)%s; kept %d complete trials",
                self.trials_path, sum(map(len, self._loaded.dropped.values())), counts,
                "" if self.read_only else f", moved to {REJECTED_FILE}",
                len(self.records) // len(self.config.modes),
            )  # fmt: skip

    def _check_config(self) -> None:
        if not _exists(self.config_path):
            return
        text = read_bounded(self.config_path, MAX_CONFIG_BYTES)
        try:
            old = ExperimentConfig.from_json(text.decode("utf-8")).normalised()
        except (ExperimentError, UnicodeDecodeError):
            raise ExperimentError(
                f"{self.config_path} is not an experiment configuration"
            ) from None
        if old == self.config or old.same_experiment(self.config):
            # (The same experiment may be written two ways: a directory from before
            # the planning configuration kept its planning options in its scenario's
            # ``[planner]`` table; its ``config.json`` is kept as it is.)
            self._config_ok = True
            return
        if not self.read_only and not self._has_trials(old):
            log.info("%s: replacing a configuration without trials", self.config_path)
            return
        diff = [k for k in ExperimentConfig.__slots__ if getattr(old, k) != getattr(self.config, k)]
        raise ExperimentError(
            f"{self.out} holds an experiment with other arguments ({', '.join(diff)} differ); "
            "use another --out or the same arguments"
        )

    def _has_trials(self, old: ExperimentConfig) -> bool:
        return _exists(self.trials_path) and bool(load_trials(self.trials_path, old).records)

    @property
    def done(self) -> set[TrialKey]:
        return {record_key(r) for r in self.records}

    @property
    def complete(self) -> bool:
        return len(self.records) == self.config.total * len(self.config.modes)

    def start(self) -> None:
        """The run really starts: write the configuration, repair and open the trials file."""
        if self.read_only:
            raise ExperimentError(
                f"{self.out} is not writable and holds "
                f"{len(self.records) // len(self.config.modes)} of "
                f"{self.config.total} trials; make it writable or use another --out"
            )
        if not self._config_ok:
            atomic_write(self.config_path, self.config.to_json().encode())
            self._config_ok = True
        if self._loaded.dirty:
            self._set_aside()
            data = b"".join(_line(r) for r in self.records)
            atomic_write(self.trials_path, data)
            self._loaded = Loaded(records=self._loaded.records)
        if self._fd is None:
            flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
            try:
                self._fd = os.open(self.trials_path, flags, 0o644)
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise ExperimentError(
                        f"{self.trials_path} is a symbolic link; refusing to follow it"
                    ) from None
                raise
            if not stat.S_ISREG(os.fstat(self._fd).st_mode):
                raise ExperimentError(f"{self.trials_path} is not a regular file")

    def _set_aside(self) -> None:
        lines = [
            x if x.endswith(b"\n") else x + b"\n" for v in self._loaded.dropped.values() for x in v
        ]
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT
        with _open_regular(self.out / REJECTED_FILE, flags) as fd:
            os.write(fd, b"".join(lines))

    def append(self, block: bytes) -> list[dict[str, Any]]:
        """Append one trial (one line per mode) with one ``write``; return its records."""
        recs = [json.loads(line) for line in block.decode().splitlines()]
        cells, seeds = self._cells, self.config.seeds()
        truth = self._truth_keys
        bad = [why for r in recs if (why := check_record(r, cells, seeds, truth)) is not None]
        if bad or sorted(r["mode"] for r in recs) != sorted(self.config.modes):
            raise ExperimentError(f"a worker returned an invalid trial ({', '.join(bad)})")
        assert self._fd is not None, "start() the store before appending"
        os.write(self._fd, block)
        self.records.extend(recs)
        return recs

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None


def _line(rec: dict[str, Any]) -> bytes:
    return (json.dumps(rec, sort_keys=True) + "\n").encode()
