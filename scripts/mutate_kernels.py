"""Hand-made mutants of the doors kernels, each against ``tests/doors`` (docs/testing.md).

Run:  .venv/bin/python scripts/mutate_kernels.py [--only NAME ...] [--timeout S] [--list]

mutmut (``tests/mutation.sh``) does not reach the compiled kernels of
``src/pacs/doors/`` (``rules.py``, ``merging.py``, ``batch.py``, ``counting.py``):
Numba compiles them from their source, and its on-disk cache would not even
notice a mutant of ``rules.py`` that the other modules' kernels call. So each
mutant below (a file, an exact source fragment that occurs in it once, and its
replacement) is applied to a fresh copy of ``src/`` in a temporary directory, never to the
working tree, and ``tests/doors`` runs against that copy (``PYTHONPATH``) with
a fresh ``NUMBA_CACHE_DIR``, serially, stopping at the first failure
(``-x -q -p no:cacheprovider -n 0 -m "not slow"``: the one ``slow`` doors test
refits the building model, several minutes, and what it checks ``building-small``'s
refit checks too). A mutant is *killed* when the tests fail or time out, and
*survived* when they pass. The unmutated copy runs first and must pass.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RULES = "pacs/doors/rules.py"
MERGING = "pacs/doors/merging.py"
BATCH = "pacs/doors/batch.py"
COUNTING = "pacs/doors/counting.py"


@dataclass(frozen=True)
class Mutant:
    name: str
    file: str  # relative to src/
    fragment: str  # occurs exactly once in the file
    replacement: str
    what: str


MUTANTS = [
    Mutant("safe-undecided-passable", RULES, "if status[k] == 1 and dt_z[k] < safe:",
           "if status[k] != 2 and dt_z[k] < safe:",
           "safe_time: an undecided door counts as passable"),
    Mutant("worth-trying-no-tobs", RULES, "return door_time + t_obs < safe - TIME_TOL",
           "return door_time < safe - TIME_TOL",
           "worth_trying: the observation time dropped from the rule"),
    Mutant("worth-trying-slack-sign", RULES, "return door_time + t_obs < safe - TIME_TOL",
           "return door_time + t_obs < safe + TIME_TOL",
           "worth_trying: the 1e-9 slack on the wrong side"),
    Mutant("no-interval-dedup", RULES,
           "if codes[qrow] >= 0 and ab[qrow, 0] == ab[row, 0] and ab[qrow, 1] == ab[row, 1]:",
           "if False:",
           "bin_classes: equal bin intervals no longer share a class (no merging)"),
    Mutant("dedup-loop-off-by-one", RULES, "for qi in range(ri):",
           "for qi in range(ri - 1):",
           "bin_classes: the row just before is never compared"),
    Mutant("dedup-wrong-index", RULES, "and ab[qrow, 1] == ab[row, 1]:",
           "and ab[qrow, 1] == ab[row, 0]:",
           "bin_classes: b compared with a"),
    Mutant("stride-wrong-index", MERGING, "stride[i] = stride[i + 1] * radix[i + 1]",
           "stride[i] = stride[i + 1] * radix[i]",
           "search_loop: the mixed-radix strides use the wrong radix"),
    Mutant("odometer-skips-changed", MERGING,
           "for i in range(changed, nu):\n            row = base[i] + combo[i]",
           "for i in range(changed + 1, nu):\n            row = base[i] + combo[i]",
           "search_loop: the first changed door of a combination keeps its old row"),
    Mutant("prob-product-off-by-one", MERGING,
           "run_p[i] = probs[row] if i == 0 else run_p[i - 1] * probs[row]",
           "run_p[i] = probs[row] if i <= 1 else run_p[i - 1] * probs[row]",
           "search_loop: the first door's probability left out of the product"),
    Mutant("safe-wrong-index", MERGING,
           "if codes[row] == -1 and dt_z[u[i]] < s:",
           "if codes[row] == -1 and dt_z[i] < s:",
           "search_loop: door i of U taken for door u[i] in the safe route"),
    Mutant("merge-overwrites", MERGING, "prob[found] = prob[found] + p",
           "prob[found] = p",
           "search_loop: a merged outcome keeps its last member's probability"),
    Mutant("pi-flipped", MERGING, "pi[k] = (sb[g, i] - w_r) / (sb[g, i] - sa[g, i])",
           "pi[k] = (w_r - sa[g, i]) / (sb[g, i] - sa[g, i])",
           "search_loop: π_k is the probability of impassable"),
    Mutant("tour-end-unweighted", MERGING, "cc = cc + r * s_end[k]\n            if cc < best",
           "cc = cc + s_end[k]\n            if cc < best",
           "search_loop: the tour's final safe route not weighted by its probability"),
    Mutant("tour-min-flipped", MERGING, "cost[g] = s_z if s_z <= best else best",
           "cost[g] = s_z if s_z >= best else best",
           "search_loop: T = max(S, T_tour) instead of the minimum"),
    Mutant("lower-unweighted", MERGING, "tot += r * pi[k] * dt_z[k]", "tot += pi[k] * dt_z[k]",
           "search_loop: the lower bound's terms not weighted by r"),
    Mutant("lb-sort-off-by-one", BATCH, "while m >= 0 and dt[z, lb[m]] > t:",
           "while m > 0 and dt[z, lb[m]] > t:",
           "_batch_loop: the insertion sort never moves a door to the front"),
    Mutant("expected-lower", BATCH, "expected += g_prob[g] * g_cost[g]",
           "expected += g_prob[g] * g_low[g]",
           "_batch_loop: the option's cost from the lower bounds"),
    Mutant("option-no-tobs", BATCH, "ocost[j] = leg_seconds(dx[j], v, accel) + t_obs + expected",
           "ocost[j] = leg_seconds(dx[j], v, accel) + expected",
           "_batch_loop: the option's cost without the observation time"),
    Mutant("key-no-offset", BATCH, "key[n + g, i] = codes[off[j, i] + g_combo[g, i]]",
           "key[n + g, i] = codes[g_combo[g, i]]",
           "_batch_loop: the outcome key read from the wrong table"),
    Mutant("count-base", COUNTING, "total = 2 + succ.shape[0]", "total = 1 + succ.shape[0]",
           "_search_count: one node too few per search"),
    Mutant("count-leads-off-by-one", COUNTING, "for m in range(nu):\n        lead",
           "for m in range(nu - 1):\n        lead",
           "_search_count: the outcomes led by the slowest door's pass not counted"),
    Mutant("count-no-worth-trying", COUNTING,
           "worth = worth_trying(dt[z, u[i]], t_obs, safe)",
           "worth = True",
           "_search_count: the worth-trying rule dropped from the count"),
    Mutant("count-distinct-off-by-one", COUNTING,
           "scratch) - 2", "scratch) - 1",
           "_search_count: one distinct interval too many per door"),
    Mutant("best-tour-transposed", BATCH,
           "if status[k] == 1 and dt_g[prev, k] < s_end:",
           "if status[k] == 1 and dt_g[k, prev] < s_end:",
           "_best_tour: the passable-door test reads door_prev(G_k) for door_k(G_prev)"),
]  # fmt: skip


def apply(src: Path, m: Mutant) -> None:
    """Apply ``m`` to the copy of ``src/`` at ``src`` (the fragment must occur once)."""
    path = src / m.file
    text = path.read_text("utf-8")
    if text.count(m.fragment) != 1:
        raise SystemExit(f"{m.name}: fragment occurs {text.count(m.fragment)}× in {m.file}")
    path.write_text(text.replace(m.fragment, m.replacement), "utf-8")


def run_tests(mutant: Mutant | None, timeout: float, pytest_args: list[str]) -> tuple[str, float]:
    """``tests/doors`` against a mutated copy of ``src/``: ("killed"|"survived"|…, seconds)."""
    with tempfile.TemporaryDirectory(prefix="pacs-mutant-") as tmp:
        src = Path(tmp) / "src"
        shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns("__pycache__"))
        if mutant is not None:
            apply(src, mutant)
        cache = Path(tmp) / "numba-cache"
        cache.mkdir()
        env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_CACHE_DIR": str(cache)}
        env["TMPDIR"] = tmp  # the session's own cache (conftest) goes even if pytest crashes
        env.pop("PACS_TEST_NUMBA_CACHE_DIR", None)
        where = subprocess.run(
            [sys.executable, "-c", "import pacs.doors.merging as k; print(k.__file__)"],
            env=env, capture_output=True, text=True, check=True, cwd=ROOT,
        ).stdout.strip()  # fmt: skip
        if not Path(where).is_relative_to(src):
            raise SystemExit(f"the copy is not what Python imports: {where}")
        cmd = [sys.executable, "-m", "pytest", "tests/doors", "-x", "-q", "-p", "no:cacheprovider"]
        cmd += ["-n", "0", "-m", "not slow", *pytest_args]
        t0 = time.monotonic()
        try:
            proc = subprocess.run(
                cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=timeout
            )
        except subprocess.TimeoutExpired:
            return "killed (timeout)", time.monotonic() - t0
        took = time.monotonic() - t0
        if proc.returncode == 0:
            return "survived", took
        if proc.returncode == 1:  # a test failed (or crashed: pytest reports it)
            failed = [ln for ln in proc.stdout.splitlines() if ln.startswith(("FAILED", "ERROR"))]
            return "killed" + (f" by {failed[0].split()[1]}" if failed else ""), took
        if proc.returncode < 0:  # the interpreter died (Numba checks no bounds)
            return f"killed (signal {-proc.returncode})", took
        return f"error (pytest exit {proc.returncode})\n{proc.stdout[-2000:]}", took


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    ap.add_argument("--only", nargs="+", metavar="NAME", help="run only these mutants")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per mutant")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--skip-baseline", action="store_true", help="do not run the unmutated copy")
    args, pytest_args = ap.parse_known_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]
    if args.list:
        for m in MUTANTS:
            print(f"{m.name:28} {m.file:22} {m.what}")
        return 0
    if not args.skip_baseline:
        fate, took = run_tests(None, args.timeout, pytest_args)
        print(f"{'(unmutated)':28} {fate} [{took:.0f} s]", flush=True)
        if fate != "survived":
            print("the unmutated copy fails its tests: no score", file=sys.stderr)
            return 2
    killed = 0
    for m in chosen:
        fate, took = run_tests(m, args.timeout, pytest_args)
        killed += fate.startswith("killed")
        print(f"{m.name:28} {fate} [{took:.0f} s]", flush=True)
        if fate.startswith("error"):
            return 2
    print(f"score: {killed}/{len(chosen)} killed = {100 * killed / max(1, len(chosen)):.1f} %")
    return 0 if killed == len(chosen) else 1


if __name__ == "__main__":
    sys.exit(main())
