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

import errno
import json
import logging
import os
import stat
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from pacs.core.files import atomic_write
from pacs.experiments.config import (
    EXPERIMENT_CLOCKS,
    KINDS,
    MAX_CONFIG_BYTES,
    MAX_TRIALS,
    PLANNING_OPTIONS,
    ExperimentConfig,
    ExperimentError,
    cell_digest,
    make_config,
)
from pacs.experiments.records import (
    MAX_LINE_BYTES,
    PWA_KEYS,
    Loaded,
    TrialKey,
    _exists,
    _open_regular,
    check_record,
    load_trials,
    read_no_follow,
    record_key,
)

__all__ = [
    "CONFIG_FILE",
    "EXPERIMENT_CLOCKS",
    "KINDS",
    "LOCK_FILE",
    "MAX_CONFIG_BYTES",
    "MAX_LINE_BYTES",
    "MAX_TRIALS",
    "PLANNING_OPTIONS",
    "PWA_KEYS",
    "REJECTED_FILE",
    "TRIALS_FILE",
    "ExperimentConfig",
    "ExperimentError",
    "Loaded",
    "Store",
    "TrialKey",
    "atomic_write",
    "cell_digest",
    "check_record",
    "load_trials",
    "make_config",
    "read_no_follow",
    "record_key",
]

log = logging.getLogger(__name__)

TRIALS_FILE = "trials.jsonl"
CONFIG_FILE = "config.json"
REJECTED_FILE = "trials.rejected"
LOCK_FILE = ".pacs.lock"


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
        text = read_no_follow(self.config_path, MAX_CONFIG_BYTES)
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
