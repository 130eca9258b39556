"""The experiments store: lock, record validation, links, bounded reads, restarts."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pacs import load_scenario
from pacs.cli import main
from pacs.core.sim import MODES
from pacs.experiments.run import check_scheduler_address, run_experiment
from pacs.experiments.store import (
    LOCK_FILE,
    MAX_TRIALS,
    REJECTED_FILE,
    ExperimentConfig,
    ExperimentError,
    Store,
    load_trials,
    make_config,
)
from pacs.gate.scenario import ScenarioError

SCEN = load_scenario("miura-shirai")


def cfg(trials: int = 3, p0s: tuple[float, ...] = (0.3, 0.7)):
    return make_config("table1", SCEN, list(p0s), trials, 1)


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """A finished 2-cell experiment of 3 trials (built once, copied by the tests)."""
    out = tmp_path_factory.mktemp("finished")
    recs = run_experiment(cfg(), out, jobs=1, progress=False)
    return out, recs


def copy_of(finished: tuple[Path, list[dict]], dest: Path) -> Path:
    shutil.copytree(finished[0], dest)
    (dest / LOCK_FILE).unlink(missing_ok=True)
    return dest


def lines_of(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_second_run_on_a_locked_directory_is_refused(tmp_path: Path) -> None:
    config = cfg()
    with Store(tmp_path, config), pytest.raises(ExperimentError, match="in use by another run"):
        run_experiment(config, tmp_path, jobs=1, progress=False)
    # Released on exit: the run now goes through.
    assert len(run_experiment(config, tmp_path, jobs=1, progress=False)) == 6 * len(MODES)


def test_lock_is_refused_by_another_process_in_one_line(tmp_path: Path) -> None:
    config = cfg(2, (0.5,))
    with Store(tmp_path, config):
        proc = subprocess.run(
            [sys.executable, "-m", "pacs.cli", "table1", "--trials", "2", "--p0", "0.5",
             "--jobs", "1", "--out", str(tmp_path)],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "in use by another run" in proc.stderr
    assert not (tmp_path / "trials.jsonl").exists()


@pytest.mark.parametrize(
    ("edit", "why"),
    [
        (lambda r: {"mode": r["mode"], "seed": r["seed"]}, "wrong fields"),
        (lambda r: {**r, "seed": True}, "seed not one of"),
        (lambda r: {**r, "seed": 99}, "seed not one of"),
        (lambda r: {**r, "p0": 0.5}, "cell not in the configuration"),
        (lambda r: {**r, "t_decide": float("nan")}, "times not finite"),
        (lambda r: {**r, "t_decide": "1"}, "times not finite"),
        (lambda r: {**r, "cases": {"1": -1}}, "bad case"),
        (lambda r: {**r, "nodes": 1.5}, "bad node count"),
        (lambda r: [r], "not an object"),
    ],
)
def test_an_invalid_line_never_replaces_a_valid_record(
    tmp_path: Path, finished, edit, why, caplog
) -> None:
    out = copy_of(finished, tmp_path / "d")
    trials = out / "trials.jsonl"
    genuine = lines_of(trials)
    forged = json.dumps(edit(json.loads(genuine[0])))
    with open(trials, "a") as f:
        f.write(forged + "\n")
    loaded = load_trials(trials, cfg())
    [(reason, dropped)] = loaded.dropped.items()
    assert why in reason and dropped == [forged.encode() + b"\n"]
    # The rerun keeps every genuine record, runs nothing, reports and sets the line aside.
    calls: list[int] = []
    recs = run_experiment(cfg(), out, jobs=1, progress=False, on_trial=calls.append)
    assert recs == finished[1] and calls == []
    assert "dropped 1 lines" in caplog.text
    assert lines_of(trials) == genuine
    assert lines_of(out / REJECTED_FILE) == [forged]


def test_a_duplicate_or_altered_copy_never_replaces_the_first(tmp_path: Path, finished) -> None:
    out = copy_of(finished, tmp_path / "d")
    trials = out / "trials.jsonl"
    genuine = lines_of(trials)
    altered = {**json.loads(genuine[1]), "t_decide": 1.0}
    with open(trials, "a") as f:
        f.write(genuine[0] + "\n" + json.dumps(altered) + "\n")
    loaded = load_trials(trials, cfg())
    assert len(loaded.dropped["duplicate"]) == 2
    assert run_experiment(cfg(), out, jobs=1, progress=False) == finished[1]
    assert lines_of(trials) == genuine


def test_a_stub_then_its_real_record_keeps_the_real_one(tmp_path: Path, finished) -> None:
    """The reported crash: one appended stub made every rerun fail (KeyError t_decide)."""
    out = copy_of(finished, tmp_path / "d")
    trials = out / "trials.jsonl"
    genuine = lines_of(trials)
    stub = json.dumps({k: json.loads(genuine[0])[k] for k in ("mode", "seed", "p0", "node_time")})
    trials.write_text("\n".join([stub, *genuine]) + "\n")
    assert run_experiment(cfg(), out, jobs=1, progress=False) == finished[1]
    assert main(["table1", "--trials", "3", "--p0", "0.3,0.7", "--out", str(out)]) == 0


def test_deep_or_long_lines_are_dropped_not_crashing(tmp_path: Path, finished) -> None:
    out = copy_of(finished, tmp_path / "d")
    trials = out / "trials.jsonl"
    genuine = lines_of(trials)
    with open(trials, "a") as f:
        f.write("[" * 60000 + "\n")
        f.write('{"a": "' + "x" * 200_000 + '"}\n')
    loaded = load_trials(trials, cfg())
    assert set(loaded.dropped) == {"unparsable", "too long"}
    assert run_experiment(cfg(), out, jobs=1, progress=False) == finished[1]
    assert lines_of(trials) == genuine


@pytest.mark.parametrize("name", ["trials.jsonl", "config.json"])
def test_symlinked_store_files_are_refused(tmp_path: Path, finished, name: str) -> None:
    out = copy_of(finished, tmp_path / "d")
    victim = tmp_path / "victim"
    (out / name).rename(victim)
    (out / name).symlink_to(victim)
    before = victim.read_bytes()
    with pytest.raises(ExperimentError, match="symbolic link"):
        run_experiment(cfg(), out, jobs=1, progress=False)
    assert victim.read_bytes() == before


def test_planted_links_are_replaced_not_followed(tmp_path: Path, finished) -> None:
    """Outputs and the repair go through exclusive temporary files renamed into place."""
    out = copy_of(finished, tmp_path / "d")
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    for name in ("table.md", "table.csv", "table1.png", "trials.tmp", ".trials.jsonl.tmp"):
        (out / name).unlink(missing_ok=True)
        (out / name).symlink_to(victim)
    with open(out / "trials.jsonl", "a") as f:
        f.write("torn")  # forces the repair
    assert main(["table1", "--trials", "3", "--p0", "0.3,0.7", "--out", str(out)]) == 0
    assert victim.read_text() == "precious\n"
    assert not (out / "table.md").is_symlink() and "| 0.3 | 3 |" in (out / "table.md").read_text()


def test_fifo_trials_file_is_refused_without_blocking(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "trials.jsonl")
    with pytest.raises(ExperimentError, match="not a regular file"):
        run_experiment(cfg(), tmp_path, jobs=1, progress=False)


@pytest.mark.parametrize(
    "text",
    ["[" * 100_000, "x" * (2 << 20), '{"kind": "table1"}', "[]", "\xff"],
    ids=["deep", "huge", "fields", "list", "binary"],
)
def test_bad_config_json_is_one_line(tmp_path: Path, capsys, text: str) -> None:
    (tmp_path / "config.json").write_text(text, "latin-1")
    code = main(["table1", "--trials", "2", "--p0", "0.5", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "config.json" in err


def test_reordered_p0_is_the_same_experiment(tmp_path: Path, finished) -> None:
    out = copy_of(finished, tmp_path / "d")
    calls: list[int] = []
    recs = run_experiment(cfg(p0s=(0.7, 0.3)), out, jobs=1, progress=False, on_trial=calls.append)
    assert recs == finished[1] and calls == []


def test_config_without_trials_is_replaceable(tmp_path: Path) -> None:
    (tmp_path / "config.json").write_text(cfg(5).to_json())  # left by an older failed start
    assert len(run_experiment(cfg(2, (0.5,)), tmp_path, jobs=1, progress=False)) == 2 * len(MODES)
    assert json.loads((tmp_path / "config.json").read_text())["trials"] == 2
    with pytest.raises(ExperimentError, match="trials differ"):
        run_experiment(cfg(5, (0.5,)), tmp_path, jobs=1, progress=False)


@contextlib.contextmanager
def read_only(path: Path) -> Iterator[None]:
    """Make ``path`` unwritable even for root (``chattr +i``), or skip."""
    if os.geteuid() != 0:
        path.chmod(0o555)
        try:
            yield
        finally:
            path.chmod(0o755)
        return
    if shutil.which("chattr") is None:
        pytest.skip("root without chattr: cannot make a directory read-only")
    if subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not supported here")
    try:
        yield
    finally:
        subprocess.run(["chattr", "-i", str(path)], check=True)


def test_read_only_finished_directory_is_summarised(tmp_path: Path, finished) -> None:
    out = copy_of(finished, tmp_path / "d")
    argv = [sys.executable, "-m", "pacs.cli", "table1", "--trials", "3", "--p0", "0.3,0.7",
            "--out", str(out)]  # fmt: skip
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with read_only(out):
        assert not os.access(out, os.W_OK)
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0 and "| 0.3 | 3 |" in proc.stdout
        assert proc.stderr.count("\n") == 1 and "not writable" in proc.stderr
        # An unfinished experiment there is refused in one line.
        proc = subprocess.run([*argv[:5], "4", *argv[6:]], capture_output=True, text=True)
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1
        assert "trials differ" in proc.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


# -- fuzzing ---------------------------------------------------------------------------

JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=6),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_fuzzed_appended_lines_never_replace_genuine_records(finished, data) -> None:
    out, genuine = finished
    lines = (out / "trials.jsonl").read_bytes().splitlines(keepends=True)
    forged: list[bytes] = []
    for _ in range(data.draw(st.integers(1, 4))):
        rec = json.loads(data.draw(st.sampled_from(lines)))
        kind = data.draw(st.sampled_from(["field", "drop", "value", "bytes"]))
        if kind == "field":
            rec[data.draw(st.sampled_from(sorted(rec)))] = data.draw(JSON)
            forged.append(json.dumps(rec).encode() + b"\n")
        elif kind == "drop":
            rec.pop(data.draw(st.sampled_from(sorted(rec))))
            forged.append(json.dumps(rec).encode() + b"\n")
        elif kind == "value":
            forged.append(json.dumps(data.draw(JSON)).encode() + b"\n")
        else:
            forged.append(data.draw(st.binary(max_size=80)).replace(b"\n", b"") + b"\n")
    torn = data.draw(st.binary(max_size=40)).replace(b"\n", b"")
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "trials.jsonl"
        path.write_bytes(b"".join([*lines, *forged]) + torn)
        loaded = load_trials(path, cfg())
    assert sorted(loaded.records, key=lambda r: (r["p0"], r["seed"], r["mode"])) == sorted(
        genuine, key=lambda r: (r["p0"], r["seed"], r["mode"])
    )
    blank = sum(not line.strip() for line in forged)  # blank lines are skipped
    assert sum(map(len, loaded.dropped.values())) == len(forged) - blank + bool(torn)


@settings(max_examples=300, deadline=None)
@given(text=st.one_of(st.text(max_size=200), JSON.map(json.dumps)))
def test_fuzzed_config_json_is_a_config_or_one_error(text: str) -> None:
    try:
        config = ExperimentConfig.from_json(text)
    except ExperimentError:
        return
    assert config.kind in ("table1", "sweep") and all(math.isfinite(p) for p in config.p0s)


FLOATS = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10, 10**30).map(float)


@settings(max_examples=300, deadline=None)
@given(
    p0s=st.lists(FLOATS, max_size=4),
    taus=st.lists(FLOATS, max_size=4),
    trials=st.integers(-5, 10**20),
    seed=st.integers(-5, 10**20),
)
def test_fuzzed_experiment_values_are_a_bounded_config_or_one_error(p0s, taus, trials, seed):
    try:
        config = make_config("sweep", SCEN, p0s, trials, seed, taus)
    except (ExperimentError, ScenarioError) as exc:
        assert "\n" not in str(exc)
        return
    assert config.total <= MAX_TRIALS
    assert all(0 < p < 1 for p in config.p0s) and all(0 <= t <= 1 for t in config.node_times)


@settings(max_examples=300, deadline=None)
@given(address=st.text(max_size=40) | st.from_regex(r"(tcp|tls|http)://[a-z0-9.]{0,9}(:\d{0,6})?"))
def test_fuzzed_scheduler_addresses_are_checked_in_one_line(address: str) -> None:
    try:
        check_scheduler_address(address)
    except ExperimentError as exc:
        assert "\n" not in str(exc)
    else:
        assert address.startswith(("tcp://", "tls://", "ws://", "wss://", "inproc://"))


def _faster(trials: int = 3):
    """The same experiment but for the robot's speed: its records are another experiment's."""
    s = SCEN
    robot = dataclasses.replace(s.robot, max_speed=40.0)
    return make_config("table1", dataclasses.replace(s, robot=robot), [0.3, 0.7], trials, 1)


@pytest.mark.parametrize("where", ["appended", "prepended", "replacing"])
def test_a_record_of_another_experiment_is_refused_in_one_line(
    tmp_path: Path, finished, where: str
) -> None:
    out = copy_of(finished, tmp_path / "d")
    other = tmp_path / "other"
    run_experiment(_faster(1), other, jobs=1, progress=False)
    trials, foreign = out / "trials.jsonl", lines_of(other / "trials.jsonl")
    genuine = lines_of(trials)
    mixed = {
        "appended": genuine + foreign,
        "prepended": foreign + genuine,
        "replacing": foreign,
    }[where]
    trials.write_text("\n".join(mixed) + "\n")
    if where == "replacing":
        (out / "config.json").unlink()  # the attack: the configuration is gone too
    before = trials.read_bytes()
    with pytest.raises(ExperimentError, match="is a record of another experiment") as info:
        run_experiment(cfg(), out, jobs=1, progress=False)
    line = mixed.index(foreign[0]) + 1
    assert str(info.value).startswith(f"{trials}: line {line} is a record of another experiment")
    assert trials.read_bytes() == before  # nothing replaced


def test_every_record_names_its_cell_s_experiment(finished) -> None:
    recs = [json.loads(x) for x in lines_of(finished[0] / "trials.jsonl")]
    digests = {r["experiment"] for r in recs}
    assert len(digests) == 1 and len(next(iter(digests))) == 16
