"""What the commands print and write: output paths checked first, trial reports, figures."""

from __future__ import annotations

import argparse
import logging
import math
import os
from pathlib import Path
from typing import Any

from pacs.cli.common import MAX_SEED, UsageError, _fmt_point
from pacs.core.config import PlanningConfig
from pacs.core.files import atomic_path
from pacs.core.trace import Trial
from pacs.domains import (
    MAX_TRUE_WIDTH,
    spec_of,
    swept_value,
)

log = logging.getLogger("pacs")


_SYSTEM_DIRS = (Path("/dev"), Path("/proc"), Path("/sys"))


def _check_outputs(*paths: str | None) -> None:
    """Refuse unwritable output paths before computing anything.

    An output is a regular file (written whole through a temporary file renamed
    onto it): an existing path that is not one (``/dev/full``, a FIFO) is refused,
    and so is a file in a device or kernel directory.
    """
    given = [p for p in paths if p is not None]
    seen: dict[Path, str] = {}
    for p in given:
        key = Path(p).resolve()
        if key in seen:
            raise UsageError(
                f"{seen[key]} and {p} name the same file: one output would replace the other"
            )
        seen[key] = p
    for p in given:
        path = Path(p)
        parent = path.resolve().parent
        if path.is_dir():
            raise UsageError(f"cannot write {p}: it is a directory")
        if path.exists() and not path.is_file():
            raise UsageError(f"cannot write {p}: not a regular file")
        shm = Path("/dev/shm")
        if any(parent == d or d in parent.parents for d in _SYSTEM_DIRS) and not (
            parent == shm or shm in parent.parents
        ):
            raise UsageError(f"cannot write {p}: {parent} is a device or system directory")
        if not parent.is_dir():
            raise UsageError(f"cannot write {p}: no directory {parent}")
        if not os.access(parent, os.W_OK):
            raise UsageError(f"cannot write {p}: {parent} is not writable")


def _check_trial_args(args: argparse.Namespace) -> None:
    """Seed, fixed width and output paths of ``run`` / ``live``, before computing."""
    if args.width is not None and not (
        math.isfinite(args.width) and 0 < args.width <= MAX_TRUE_WIDTH
    ):
        raise UsageError(f"--width must be a positive number of cm (at most {MAX_TRUE_WIDTH:g})")
    if args.width is not None and args.truth:
        raise UsageError("--width and --truth fix the same truth: give one")
    _check_seed(args.seed)
    _check_outputs(args.trace, args.plot, args.timing, args.animate, args.record)


def _check_seed(seed: int) -> None:
    if seed < 0:
        raise UsageError(f"--seed must be non-negative, got {seed}")
    if seed > MAX_SEED:
        raise UsageError(f"--seed must be at most {MAX_SEED}")


def _plotting_module(args: argparse.Namespace) -> Any:
    """The plotting module if a figure was asked for; formats checked before computing."""
    if not (args.plot or args.timing):
        return None
    try:
        # Optional extra: imported only when a figure is asked for.
        from pacs import plotting
    except ImportError:
        raise UsageError(
            "--plot/--timing need matplotlib (pip install matplotlib, or install the "
            "checkout with its plotting extra: pip install -e '.[plotting]')"
        ) from None
    for option, path in (("--plot", args.plot), ("--timing", args.timing)):
        if path:
            try:
                plotting.check_image_path(path)
            except ValueError as exc:
                raise UsageError(f"{option} {exc}") from None
    return plotting


#: Default and bounds of ``--fps`` (as :mod:`pacs.animation`'s, which needs matplotlib).
DEFAULT_FPS, MAX_FPS = 10, 30


def _animation_module(args: argparse.Namespace) -> Any:
    """The animation module if ``--animate`` was given; path and ``--fps`` checked first."""
    if not 1 <= args.fps <= MAX_FPS:
        raise UsageError(f"--fps must be an integer in [1, {MAX_FPS}]")
    if not args.animate:
        return None
    try:
        # Optional extra: imported only when an animation is asked for.
        from pacs import animation
    except ImportError:
        raise UsageError(
            "--animate needs matplotlib (pip install matplotlib, or install the checkout "
            "with its plotting extra: pip install -e '.[plotting]')"
        ) from None
    try:
        animation.check_animation_path(args.animate)
    except ValueError as exc:
        raise UsageError(f"--animate {exc}") from None
    return animation


def _recording_module(args: argparse.Namespace) -> Any:
    """The recording package if ``--record`` was given; its path checked first."""
    if not args.record:
        return None
    try:
        # Optional extra: imported only when a recording is asked for.
        from pacs import recording
    except ImportError as exc:
        top = (exc.name or "foxglove").split(".")[0]  # the distribution of the module missing
        missing = {"foxglove": "foxglove-sdk", "mcap_protobuf": "mcap-protobuf-support"}
        raise UsageError(
            f"--record needs {missing.get(top, top)} (install the checkout with its record "
            "extra: pip install -e '.[record]')"
        ) from None
    try:
        recording.check_record_path(args.record)
    except ValueError as exc:
        raise UsageError(f"--record {exc}") from None
    return recording


def _write_outputs(
    args: argparse.Namespace,
    s: Any,
    trial: Trial,
    plotting: Any,
    animation: Any = None,
    planning: PlanningConfig | None = None,
    recording: Any = None,
) -> None:
    """The trace, recording, figures and animation asked for; ``planning`` is the run's."""
    if args.trace:  # each output whole or not at all (a temporary file renamed onto it)
        with atomic_path(Path(args.trace)) as tmp:
            trial.write_trace(tmp)
    if recording is not None:  # after the trace: a recording that fails leaves it written
        try:
            recording.record_run(trial, args.record, s, planning)
        except ValueError as exc:
            raise UsageError(f"--record {exc}") from None
        except OSError as exc:  # e.g. a full disk: nothing is left at the path
            raise UsageError(f"--record {args.record}: {exc.strerror or exc}") from None
    if plotting is not None:
        if args.plot:
            with atomic_path(Path(args.plot)) as tmp:
                plotting.plot_run(s, trial, tmp, planning)
        if args.timing:
            with atomic_path(Path(args.timing)) as tmp:
                plotting.plot_timing(trial, tmp, scenario=s, planning=planning)
    if animation is not None:
        try:
            animation.animate_run(
                trial, args.animate, s, fps=args.fps, planning=planning,
                time_scale=getattr(args, "time_scale", None),
            )  # fmt: skip
        except ValueError as exc:
            raise UsageError(f"--animate {exc}") from None


def _p0(s: Any) -> float | list[float]:
    """The scenario's swept value (``p0``: the gate's, or one per door)."""
    return swept_value(s)


def _fmt_p0(s: Any) -> str:
    p0 = _p0(s)
    return ",".join(f"{p:g}" for p in p0) if isinstance(p0, list) else f"{p0:g}"


def _fmt_truth(truth: dict[str, Any], unit: str = "") -> str:
    """The truth fields of a trial: ``width 61.500 cm`` or ``widths 55.000, 70.000 cm``."""
    parts = []
    for key, v in truth.items():
        vals = v if isinstance(v, list) else [v]
        parts.append(f"{key} {', '.join(f'{x:.3f}' for x in vals)}" + (f" {unit}" if unit else ""))
    return "  ".join(parts)


def _header(s: Any, seed: int, truth: dict[str, Any], clock: str, extra: str = "") -> str:
    """``scenario NAME  p0 P  seed N  width W cm  clock C``: what a trial ran."""
    return (
        f"scenario {s.name}  p0 {_fmt_p0(s)}  seed {seed}  "
        f"{_fmt_truth(truth, spec_of(s).truth.unit)}  "
        f"clock {clock}{extra}"
    )


def _fmt_cases(cases: dict[str, int]) -> str:
    """``1:4 2a:0 2b:0 stop:0``: the AWP case counts under the trace's names (model §6)."""
    return " ".join(f"{key}:{n}" for key, n in cases.items())  # a Case's str is its value


def _fmt_pwa(pwa: dict[str, int]) -> str:
    """``states predicted 4, options run 11, resumed 1``: the PWA counters."""
    return ", ".join(f"{key.replace('_', ' ')} {n}" for key, n in pwa.items())


def _fmt_waited(t: Trial) -> str:
    """The robot's wait for the scheduler's own work (measured clock, live), or nothing."""
    if not t.scheduler_time:
        return ""
    return f"  waited {t.scheduler_time:.3f} s for the scheduler (decisions, counts, ...)\n"


def _print_trial(t: Trial, header: str) -> None:
    print(
        f"{header}\n"
        f"mode {t.mode}  route {t.route}\n"
        f"  decided at {t.t_decide:.3f} s, arrived at {t.t_arrive:.3f} s\n"
        f"  planning {t.planning_time:.3f} s ({t.nodes} nodes): hidden "
        f"{t.hidden_planning_time:.3f} s, stopped {t.stopped_planning_time:.3f} s\n"
        f"{_fmt_waited(t)}"
        f"  observations at {', '.join(_fmt_point((o[0], o[1])) for o in t.observations) or '-'}\n"
        f"  AWP cases {_fmt_cases(t.cases)}  PWA {_fmt_pwa(t.pwa)}"
    )


def within_noise(seq: Trial, t: Trial) -> bool:
    """Whether ``t``'s reduction over ``seq``, timed on the measured clock, is noise.

    Only a mode that did the same work as sequential is judged: the same nodes
    searched, the same observation points, the same route. Its planning time
    and its wait for the scheduler's work then differ from sequential's by the
    clock's noise alone, ``J = (P_seq + W_seq) − (P + W)``,
    and what remains of the ``t_decide`` difference once ``J`` is taken out
    (``Δ − J``, the time hidden behind motion and any change of motion: what the
    modelled clock would show) is the gain of acting while planning. The
    reduction is noise when that gain is no larger than ``|J|``, e.g. always
    when nothing was hidden and the robot moved as in sequential.
    """
    if t is seq:
        return False
    if (t.nodes, t.route, t.observations) != (seq.nodes, seq.route, seq.observations):
        return False
    jitter = (seq.planning_time + seq.scheduler_time) - (t.planning_time + t.scheduler_time)
    gain = (seq.t_decide - t.t_decide) - jitter
    return abs(gain) <= abs(jitter)


#: The footnote of ``pacs run --compare --clock measured`` for a reduction marked ``*``.
NOISE_NOTE = (
    "* within the measured clock's noise: the same nodes and observation points as\n"
    "  sequential, and no more time gained than their planning and waits differ by"
)


def _unset_as_null(doc: Any) -> Any:
    """``doc`` with its non-finite numbers (times never reached: NaN) as ``None``."""
    if isinstance(doc, float) and not math.isfinite(doc):
        return None
    if isinstance(doc, dict):
        return {k: _unset_as_null(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_unset_as_null(v) for v in doc]
    return doc


#: Signals that stop ``pacs live`` cleanly (Ctrl-C, ``docker stop``/``timeout``, a closed
#: terminal); the exit status is 128 + the signal's number.
