"""Doors planner benchmark: nodes per second on one core, and the scaling on two.

Run:  .venv/bin/python benchmarks/bench_doors_planner.py [--scenario building] [--repeat 3]
      [--json FILE]

1. Single core: the initial FSS computation from the start and one iteration
   (``learned``, pruned after generation) of the ``building`` candidate
   scenario (K = 4), best of N runs, for the compiled (Numba) and the NumPy
   kernels. Each run builds a fresh :class:`~pacs.doors.search.Searcher`, so
   its tables are included.
2. Two cores: the one-step searches of that iteration's open nodes, split in
   two halves, run (a) in one thread, (b) in two threads (the Numba kernel
   releases the GIL; the Python around it does not) and (c) in two worker
   processes with their own tables, which send back what an expansion keeps
   (choice, cost, nodes, chosen option). All three run on warm tables (one
   full pass first, in each process); the speed-up is measured in one run.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

from pacs.doors.learning import make_estimator
from pacs.doors.model import JointBelief, prior_belief
from pacs.doors.planner import DoorsPlanner
from pacs.doors.scenario import DoorsScenario, load_scenario
from pacs.doors.search import Backend, ObserveOption, Searcher, SearchResult

_worker: Searcher | None = None


def single(s: DoorsScenario, backend: Backend, repeat: int) -> dict[str, float]:
    best, nodes = math.inf, 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        p = DoorsPlanner(
            s, s.start, prior_belief(s), make_estimator("learned"), Searcher(s, backend)
        )
        nodes = p.generate()
        p.prune(s.start)
        nodes += p.iterate()
        best = min(best, time.perf_counter() - t0)
    return {"nodes": nodes, "seconds": best, "knodes_per_s": nodes / best / 1e3}


def _init(name: str) -> None:
    global _worker
    _worker = Searcher(load_scenario(name), "numba")
    _worker.search(_worker.s.start, prior_belief(_worker.s))  # compile and warm


def _search(job: list[tuple[tuple[float, float], JointBelief]]) -> list[SearchResult]:
    assert _worker is not None
    return [_worker.search(z, b) for z, b in job]


Compact = tuple[int, float, int, ObserveOption | None]


def _search_compact(job: list[tuple[tuple[float, float], JointBelief]]) -> list[Compact]:
    """What an expansion keeps: choice, cost, nodes and the chosen option (small to send)."""
    out: list[Compact] = []
    for r in _search(job):
        out.append((r.choice, r.cost, r.nodes, r.observe[r.choice - 2] if r.choice >= 2 else None))
    return out


def scaling(name: str) -> dict[str, float]:
    s = load_scenario(name)
    searcher = Searcher(s, "numba")
    p = DoorsPlanner(s, s.start, prior_belief(s), make_estimator("learned"), searcher)
    p.generate()
    p.prune(s.start)
    jobs = [
        (searcher.points.point(n.point), n.belief) for i in p.active for n in p.candidates[i].open
    ]
    halves = [jobs[0::2], jobs[1::2]]
    global _worker
    _worker = searcher
    _search(jobs)  # warm tables (per-door outcomes, layouts), as a long-lived planner has them

    def timed(f):  # type: ignore[no-untyped-def]
        t0 = time.perf_counter()
        out = f()
        return time.perf_counter() - t0, out

    t1, serial = timed(lambda: _search_compact(halves[0]) + _search_compact(halves[1]))
    nodes = sum(r[2] for r in serial)
    with ThreadPoolExecutor(2) as ex:
        t2, _ = timed(lambda: list(ex.map(_search_compact, halves)))
    with ProcessPoolExecutor(2, initializer=_init, initargs=(name,)) as ex:
        list(ex.map(_search, [jobs, jobs]))  # warm each worker's tables the same way
        t3, got = timed(lambda: list(ex.map(_search_compact, halves)))
    assert sum(r[2] for part in got for r in part) == nodes
    return {
        "open_nodes": len(jobs),
        "nodes": nodes,
        "serial_s": t1,
        "threads_s": t2,
        "processes_s": t3,
        "speedup_threads": t1 / t2,
        "speedup_processes": t1 / t3,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="building")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json")
    args = ap.parse_args()
    s = load_scenario(args.scenario)
    out = {
        "scenario": args.scenario,
        "numba": single(s, "numba", args.repeat),
        "numpy": single(s, "numpy", 1),
        "two_cores": scaling(args.scenario),
    }
    text = json.dumps(out, indent=2)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
