"""Fuzzing the command line: every input ends in exit 0, or exit 2 with one line.

Scenario files (one or two keys of the built-in scenario replaced by hostile
values: NaN, infinities, huge and tiny numbers, integers too large for a float,
wrong types) and the numeric options of ``plan``, ``run`` and ``learn`` are
drawn by Hypothesis and passed to :func:`pacs.cli.main`.

Why in-process, under a soft ``RLIMIT_AS`` cap: a fresh interpreter costs about
a second (NumPy, SciPy, Numba), so a subprocess per example would allow some
forty examples a minute; in-process the same entry point runs a few hundred
examples in seconds, under an address-space cap (the process's current size
plus 2 GiB) that turns any unbounded allocation into a ``MemoryError`` — which
``main`` does not catch, so the example fails. Each example also runs under a
``SIGALRM`` deadline, NumPy's floating-point warnings are errors (a warning
would be a second line on stderr), and the root logger writes to the captured
stderr. A few subprocess runs under the same kind of cap check the real
process: its stderr, exit status and that no traceback escapes.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import resource
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pacs.cli import main
from pacs.core import resources
from pacs.domains import builtin_text, load_scenario, parse_scenario
from pacs.gate import scenario as world
from pacs.gate.scenario import RANGES

#: Wall-clock bound of one example (s); the fuzzed runs are small by construction.
EXAMPLE_SECONDS = 30
#: Bound on the planner's tables during the fuzz (keeps valid heavy scenarios quick).
FUZZ_MEMORY_LIMIT = "64MiB"


class _Timeout(Exception):
    pass


def _alarm(signum: int, frame: object) -> None:
    raise _Timeout


def _vm_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


@contextlib.contextmanager
def _capped(extra: int = 2 << 30) -> Iterator[None]:
    """Soft address-space cap of the current size plus ``extra`` bytes (restored after)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    size = _vm_bytes()
    if size == 0:  # no /proc (not Linux): run uncapped rather than guess
        yield
        return
    cap = size + extra
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _call(argv: list[str]) -> tuple[int, str, str, float]:
    """``main(argv)`` with stdout/stderr captured, logging to that stderr, bounded in time."""
    out, err = io.StringIO(), io.StringIO()
    root = logging.getLogger()
    saved = root.handlers[:]
    root.handlers = [logging.StreamHandler(err)]
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(EXAMPLE_SECONDS)
    t0 = time.perf_counter()
    try:
        with (
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
            warnings.catch_warnings(),
        ):
            warnings.simplefilter("error", RuntimeWarning)
            code = main(argv)
    except _Timeout:
        pytest.fail(f"pacs {' '.join(argv)} took more than {EXAMPLE_SECONDS} s")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        root.handlers = saved
        resources.set_memory_limit(None)
    return code, out.getvalue(), err.getvalue(), time.perf_counter() - t0


def _check(code: int, out: str, err: str, argv: list[str]) -> None:
    assert "Traceback" not in err, err
    # A result that is not finite is a defect, even when refused cleanly at the end.
    assert "not finite" not in err, (argv, err)
    if code == 0:
        if "--json" in argv:
            json.loads(out)  # strict: no NaN, no Infinity
        return
    assert code == 2, (argv, code, err)
    assert err.count("\n") == 1 and err.strip(), (argv, err)


# -- strategies ------------------------------------------------------------------------

hostile_numbers = st.one_of(
    st.sampled_from(
        ["nan", "inf", "-inf", "1e308", "-1e308", "1e-300", "-1e-300", "0", "-0.0", "1e20"]
    ),
    st.sampled_from(["1" + "0" * 400, "-" + "9" * 330, "123456789012345678901234567890"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(-1e4, 1e4).map(repr),
    st.integers(-(10**30), 10**30).map(str),
)
toml_values = st.one_of(
    hostile_numbers,
    hostile_numbers.map(lambda v: f"[{v}, 0.0]"),
    hostile_numbers.flatmap(lambda v: hostile_numbers.map(lambda w: f"[{v}, {w}]")),
    st.sampled_from(['"text"', "true", "[]", "[1, 2, 3]", "{a = 1}", '"' + "x" * 300 + '"']),
)
keys = st.sampled_from(sorted(RANGES))


def _plausible(key: tuple[str, str]) -> st.SearchStrategy[str]:
    """Values inside the key's accepted range, spread over its orders of magnitude."""
    lo, hi, _, _ = RANGES[key]
    builtin = parse_scenario(builtin_text("miura-shirai"))
    current = world.scenario_to_dict(builtin)[key[0]][key[1]]
    if isinstance(current, list):
        coordinate = st.one_of(st.floats(-400.0, 700.0), st.sampled_from([lo, hi, 0.0]))
        return st.tuples(coordinate, coordinate).map(lambda p: f"[{p[0]!r}, {p[1]!r}]")
    return st.one_of(
        st.floats(0.1, 10.0).map(lambda f: repr(current * f)),
        st.floats(max(lo, 0.0), hi).map(repr),
        st.sampled_from([lo, hi]).map(repr),
    )


edit = st.one_of(
    st.tuples(keys, toml_values),
    keys.flatmap(lambda k: st.tuples(st.just(k), _plausible(k))),
)


def _scenario_text(edits: list[tuple[tuple[str, str], str]]) -> str:
    lines = builtin_text("miura-shirai").splitlines()
    for (section, key), value in edits:
        sec = lines.index(f"[{section}]")
        i = next(j for j in range(sec, len(lines)) if lines[j].startswith(key + " "))
        lines[i] = f"{key} = {value}"
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def scenario_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


_durations: list[float] = []
_outcomes: list[int] = []


@settings(
    max_examples=250,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    edits=st.lists(edit, min_size=1, max_size=2),
    command=st.sampled_from(["plan", "run"]),
)
def test_fuzz_scenario_files(scenario_dir: Path, edits, command: str) -> None:
    path = scenario_dir / "s.toml"
    path.write_text(_scenario_text(edits))
    argv = [command, "--scenario", str(path), "--json", "--memory-limit", FUZZ_MEMORY_LIMIT]
    if command == "plan":
        argv += ["--iterations", "2"]
    with _capped():
        code, out, err, dt = _call(argv)
    _durations.append(dt)
    _outcomes.append(code)
    _check(code, out, err, argv)


cli_numbers = st.one_of(
    hostile_numbers,
    st.sampled_from(["abc", "", "0x10", "1e3", "--", "5", "0.3", "60.5", "100", "8GiB", "1MiB"]),
    st.floats(0.01, 0.99).map(repr),
    st.integers(0, 200).map(str),
)


@settings(
    max_examples=250,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    data=st.data(),
    command=st.sampled_from(["plan", "run", "learn"]),
)
def test_fuzz_cli_values(tmp_path_factory: pytest.TempPathFactory, data, command: str) -> None:
    options = {
        "plan": ["--p0", "--iterations", "--node-time", "--memory-limit"],
        "run": ["--p0", "--seed", "--width", "--speed", "--node-time", "--memory-limit"],
        "learn": ["--cases", "--seed", "--memory-limit"],
    }[command]
    chosen = data.draw(st.lists(st.sampled_from(options), min_size=1, max_size=3, unique=True))
    argv = [command]
    for opt in chosen:
        argv += [f"{opt}={data.draw(cli_numbers)}"]
    if command == "plan":
        argv += ["--json"] if "--iterations" in chosen else ["--json", "--iterations", "1"]
    elif command == "run":
        argv += ["--json"]
    else:
        out = tmp_path_factory.mktemp("learn") / "m.json"
        argv += [f"--out={out}"]
        if "--cases" not in chosen:
            argv += ["--cases=100"]
    if "--memory-limit" not in chosen:
        argv += ["--memory-limit", FUZZ_MEMORY_LIMIT]
    with _capped():
        code, out_text, err, dt = _call(argv)
    _durations.append(dt)
    _outcomes.append(code)
    _check(code, out_text, err, argv)


def test_fuzz_durations_are_bounded() -> None:
    # Runs after the fuzz tests in this module (file order): report and bound their time.
    if not _durations:
        pytest.skip("fuzz tests deselected")
    worst = max(_durations)
    logging.getLogger(__name__).info(
        "fuzz: %d examples (%d exit 0, %d exit 2), %.1f s total, worst %.2f s",
        len(_durations), _outcomes.count(0), _outcomes.count(2), sum(_durations), worst,
    )  # fmt: skip
    assert worst < EXAMPLE_SECONDS


# -- the real process, under a hard memory cap ---------------------------------------------


def _limit_memory() -> None:  # runs in the child before exec
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))


@pytest.mark.parametrize(
    "case",
    [
        ["plan", "--scenario", "/dev/zero"],
        ["plan", "--improvement", "learned", "--model", "/dev/zero"],
        ["run", "--node-time", "1e308", "--json"],
        ["plan", "--scenario", "GRANULARITY"],
        ["run", "--scenario", "RMIN", "--mode", "awp"],
    ],
)
def test_subprocess_under_memory_cap(tmp_path: Path, case: list[str]) -> None:
    argv = list(case)
    if "GRANULARITY" in argv:
        p = tmp_path / "g.toml"
        p.write_text(_scenario_text([(("planner", "granularity"), "1e-9")]))
        argv[argv.index("GRANULARITY")] = str(p)
    if "RMIN" in argv:
        p = tmp_path / "r.toml"
        p.write_text(_scenario_text([(("robot", "min_turning_radius"), "1e308")]))
        argv[argv.index("RMIN")] = str(p)
    env = {k: v for k, v in os.environ.items() if k != resources.MEMORY_LIMIT_ENV}
    proc = subprocess.run(
        [sys.executable, "-m", "pacs.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=_limit_memory,
        env=env,
        check=False,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr


# -- the TOML and JSON readers: hostile text is refused cheaply, before parsing ---------

#: Wall-clock bound (s) of parsing any accepted-size hostile scenario text.
PARSE_SECONDS = 10

dotted_keys = st.integers(1, 60_000).map(lambda n: ".".join(["a"] * n) + " = 1")
huge_integers = st.integers(1, 20_000).map(lambda n: "x = " + "9" * n)
hostile_lines = st.one_of(
    dotted_keys,
    huge_integers,
    st.integers(1, 20_000).map(lambda n: "[" + ".".join(["t"] * n) + "]"),
    st.integers(1, 5_000).map(lambda n: "x = {" + ".".join(["a"] * n) + " = 1}"),
    st.integers(1, 5_000).map(lambda n: "x = " + "[" * n + "]" * n),
    st.integers(1, 5_000).map(lambda n: '"' + "\u2028" * n + '" = 1'),
)


@settings(max_examples=60, deadline=None, database=None, derandomize=True)
@given(
    lines=st.lists(hostile_lines, min_size=1, max_size=4),
    bom=st.booleans(),
    repeat=st.sampled_from([1, 20]),
)
def test_fuzz_toml_reader_is_bounded(lines: list[str], bom: bool, repeat: int) -> None:
    """Long dotted keys, huge integers, deep nesting: parsed or one ScenarioError, quickly."""
    text = ("\ufeff" if bom else "") + "\n".join(lines * repeat) + "\n"
    text = text[: resources.MAX_FILE_BYTES]
    t0 = time.perf_counter()
    with _capped(256 << 20):
        try:
            resources.parse_toml(text)
        except resources.ScenarioError as exc:
            assert "\n" not in str(exc)
    assert time.perf_counter() - t0 < PARSE_SECONDS


def test_toml_reader_refuses_long_lines_before_parsing(monkeypatch: pytest.MonkeyPatch) -> None:
    """A line longer than MAX_LINE never reaches tomllib (whose cost is quadratic in it)."""
    import tomllib

    def boom(text: str) -> object:
        raise AssertionError("parsed")

    monkeypatch.setattr(tomllib, "loads", boom)
    for line in (".".join(["a"] * 50_000) + " = 1", "x = " + "9" * 5000):
        with pytest.raises(resources.ScenarioError, match="longer than 1000 characters"):
            resources.parse_toml("a = 1\n" + line + "\n")


def test_toml_reader_digit_limit_is_a_clean_error(monkeypatch: pytest.MonkeyPatch) -> None:
    # Under the line bound, but past a (lowered) int-str limit: tomllib's ValueError.
    monkeypatch.setattr(resources, "MAX_LINE", 10**6)
    with pytest.raises(resources.ScenarioError, match="malformed TOML: Exceeds the limit"):
        resources.parse_toml("x = " + "9" * 5000 + "\n")


def test_toml_reader_accepts_a_byte_order_mark(tmp_path: Path) -> None:
    text = builtin_text("miura-shirai")
    assert resources.parse_toml("\ufeff" + text) == resources.parse_toml(text)
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert world.scenario_to_dict(load_scenario(p)) == world.scenario_to_dict(
        load_scenario("miura-shirai")
    )


def _model_text() -> str:
    return (Path(resources.__file__).parents[1] / "data" / "learned-miura-shirai.json").read_text()


@pytest.mark.parametrize(
    "attack",
    [
        "bigint",
        "bigint-coefficient",
        "deep",
        "bom",
        "loop",
        "dotted",
        "scenario-bigint",
        "scenario-loop",
    ],
)
def test_cli_readers_refuse_hostile_files(tmp_path: Path, attack: str) -> None:
    """Model and scenario files: exit 2 with one line (or accepted), never a traceback."""
    model = json.loads(_model_text())
    p = tmp_path / "f.json"
    argv = ["plan", "--iterations", "0", "--json", "--improvement", "learned", "--model", str(p)]
    if attack == "bigint":
        p.write_text('{"format": 1, "x": ' + "9" * 5000 + "}")
    elif attack == "bigint-coefficient":
        model["coefficients"][0] = 1
        big = json.dumps(model).replace('"coefficients": [1', '"coefficients": [' + "9" * 5000)
        p.write_text(big)
    elif attack == "deep":
        p.write_text("[" * 100_000 + "]" * 100_000)
    elif attack == "bom":
        p.write_bytes(b"\xef\xbb\xbf" + json.dumps(model).encode())
    elif attack == "loop":
        (tmp_path / "a").symlink_to(tmp_path / "b")
        (tmp_path / "b").symlink_to(tmp_path / "a")
        argv[-1] = str(tmp_path / "a")
    elif attack == "dotted":
        p = tmp_path / "s.toml"
        p.write_text(".".join(["a"] * 50_000) + " = 1\n")
        argv = ["plan", "--scenario", str(p)]
    elif attack == "scenario-bigint":
        p = tmp_path / "s.toml"
        p.write_text(builtin_text("miura-shirai") + "x = " + "9" * 5000 + "\n")
        argv = ["plan", "--scenario", str(p)]
    elif attack == "scenario-loop":
        (tmp_path / "a.toml").symlink_to(tmp_path / "b.toml")
        (tmp_path / "b.toml").symlink_to(tmp_path / "a.toml")
        argv = ["plan", "--scenario", str(tmp_path / "a.toml")]
    with _capped():
        code, out, err, _ = _call(argv)
    _check(code, out, err, argv)
    if attack == "bom":
        assert code == 0, err
    else:
        assert code == 2, err
    if attack.endswith("loop"):
        assert "symbolic links" in err, err


@pytest.mark.parametrize("attack", ["dotted", "bigint"])
def test_subprocess_hostile_toml_under_memory_cap(tmp_path: Path, attack: str) -> None:
    """The user's reproduction: a 100 KB dotted key (3.6 GB in tomllib) and a 5000-digit int."""
    p = tmp_path / "s.toml"
    if attack == "dotted":
        p.write_text(".".join(["a"] * 50_000) + " = 1\n")
    else:
        p.write_text('domain = "doors"\nx = ' + "9" * 5000 + "\n")
    proc = subprocess.run(
        [sys.executable, "-m", "pacs.cli", "plan", "--scenario", str(p)],
        capture_output=True, text=True, timeout=120, preexec_fn=_limit_memory, check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
