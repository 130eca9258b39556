"""The trial records of ``trials.jsonl``: their schema, and reading them back (model §10).

A record is one trial and mode: its cell (``τ``, ``p0``), seed, mode, the
trial's summary, the truth, and the digest of its cell's experiment. Every
line read is checked (:func:`check_record`); the first valid complete trial of
each key is kept (:func:`load_trials`), a record of another experiment is
refused. Files are opened without following links (:func:`read_no_follow`).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import stat
from collections.abc import Collection, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pacs.core.modes import MODES
from pacs.core.scheduler import CASES
from pacs.experiments.config import (
    DIGEST_DIGITS,
    ExperimentConfig,
    ExperimentError,
    _is_finite,
    _is_int,
)

#: Longest line of ``trials.jsonl`` parsed (bytes); a real record is under 1 kB.
MAX_LINE_BYTES = 1 << 16
PWA_KEYS = ("options_run", "resumed", "states_predicted")
_FLOAT_FIELDS = ("t_decide", "t_arrive", "planning_time", "hidden_planning_time")
_RECORD_KEYS = frozenset(
    {"node_time", "p0", "mode", "seed", "route", "nodes", "observations", "cases", "pwa"}
    | set(_FLOAT_FIELDS)
    | {"stopped_planning_time"}
)
#: Fields a record may lack: mode overlap's, the measured clock's waiting (model §9), and
#: the digest of the cell it belongs to (records written before there was one lack it).
_OPTIONAL_KEYS = frozenset({"overlap", "scheduler_time", "experiment"})
_HEX = re.compile("[0-9a-f]+")

TrialKey = tuple[float, float, int]


# -- the trial schema ------------------------------------------------------------------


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
    truth_keys: Sequence[str],
) -> str | None:
    """Why ``rec`` is not a valid trial record (``None`` if it is one).

    Args:
        rec: a parsed line of ``trials.jsonl``.
        cells: the experiment's ``(node_time, p0)`` cells.
        seeds: the experiment's seeds.
        truth_keys: the domain's truth fields (``DomainSpec.truth.keys``).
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
    tag = rec.get("experiment", "0" * DIGEST_DIGITS)
    if not (isinstance(tag, str) and len(tag) == DIGEST_DIGITS and _HEX.fullmatch(tag)):
        return "bad experiment digest"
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
    digests = {tau: config.digest(tau) for tau in config.node_times}
    groups: dict[TrialKey, dict[str, tuple[dict[str, Any], bytes]]] = {}
    number = 0
    with _open_regular(path, os.O_RDONLY) as fd, open(fd, "rb", closefd=False) as f:
        while line := f.readline(MAX_LINE_BYTES + 1):
            number += 1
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
            tag = rec.get("experiment")
            if tag is not None and tag != digests[rec["node_time"]]:
                raise ExperimentError(
                    f"{path}: line {number} is a record of another experiment (digest {tag}, "
                    f"this experiment's {digests[rec['node_time']]}: another scenario, clock, "
                    "planning, model or --keep-moving); move the file away or choose another --out"
                )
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


def read_no_follow(path: Path, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes, opened without following links.

    Not :func:`pacs.core.resources.read_bounded` (text, through links): a results
    directory's files are never read through a link another writer may have planted.
    """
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
