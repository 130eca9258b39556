"""Doors planner benchmark: nodes per second on one core, and the scaling on two.

Run:  .venv/bin/python benchmarks/bench_doors_planner.py [--scenario building] [--repeat 3]
      [--open-nodes 2000] [--json FILE]

1. Single core: the initial FSS computation from the start (``learned``; the
   whole of a sequential run's planning on ``building``, doors spec §9), best
   of N runs, for the compiled (Numba) and the NumPy kernels. Each run builds
   a fresh :class:`~pacs.doors.search.Searcher`, so its tables are included.
2. Counting, on one core: after the pruned initial plan, :meth:`min_next_nodes`
   and :meth:`next_nodes` (the next iteration's nodes, counted without a
   search; the tables they fill included), and building a planner for each of
   the best plan's predicted outcomes with its :meth:`initial_nodes` (what
   planning while acting does first).
3. Two cores, on warm tables (one full pass first, as a long-lived planner has
   them), all in one run, on the first ``--open-nodes`` open nodes of the
   pruned initial plan in candidate order (a whole iteration of ``building``
   from the start is hundreds of times the initial computation):

   * ``search_many``: the one-step searches of those open nodes with 1 and 2
     threads (``workers``; the compiled kernels release the GIL);
   * ``planner``: an iteration over the same open nodes (the others dropped)
     through ``DoorsPlanner(workers=1|2)`` (searches, then building the new
     open nodes, which stays serial);
   * ``processes``: the searches split over two worker processes with their own
     tables, sending back what an expansion keeps (for comparison only);
   * ``machine``: a pure compiled spin loop on 1 and 2 threads: the parallelism
     the machine offered during the run (on a shared machine, less than 2).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

from pacs.core.jit import njit
from pacs.domains import load_scenario
from pacs.doors.learning import make_estimator
from pacs.doors.model import JointBelief, prior_belief
from pacs.doors.planner import DoorsPlanner
from pacs.doors.scenario import DoorsScenario
from pacs.doors.search import Backend, ObserveOption, Searcher

Job = tuple[tuple[float, float], JointBelief]
_worker: Searcher | None = None


def single(s: DoorsScenario, backend: Backend, repeat: int) -> dict[str, float]:
    best, nodes = math.inf, 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        p = DoorsPlanner(
            s,
            s.start,
            prior_belief(s),
            make_estimator("learned", scenario=s.name),
            Searcher(s, backend),
        )
        nodes = p.generate()
        best = min(best, time.perf_counter() - t0)
    return {"nodes": nodes, "seconds": best, "knodes_per_s": nodes / best / 1e3}


def counting(s: DoorsScenario, predicted: int = 20) -> dict[str, float]:
    """Seconds of the counts after the pruned initial plan, and of predicted-state planners."""
    est = make_estimator("learned", scenario=s.name)
    p = DoorsPlanner(s, s.start, prior_belief(s), est, Searcher(s))
    p.generate()
    p.prune(s.start)
    t0 = time.perf_counter()
    low = p.min_next_nodes()
    t1 = time.perf_counter()
    nodes = p.next_nodes()
    t2 = time.perf_counter()
    x = p.best_target(s.start)
    states = [q.belief for q in p.best_outcomes(s.start)[:predicted]]
    t3 = time.perf_counter()
    planners = [DoorsPlanner(s, x, b, est, p.searcher) for b in states]
    t4 = time.perf_counter()
    initial = sum(q.initial_nodes() for q in planners)
    t5 = time.perf_counter()
    return {
        "open_nodes": p.open_nodes(),
        "min_next_nodes": low,
        "min_next_nodes_s": t1 - t0,
        "next_nodes": nodes,
        "next_nodes_s": t2 - t1,
        "planners": len(planners),
        "construct_s": t4 - t3,
        "initial_nodes": initial,
        "initial_nodes_s": t5 - t4,
    }


def _init(name: str) -> None:
    global _worker
    _worker = Searcher(load_scenario(name), "numba")
    _worker.search(_worker.s.start, prior_belief(_worker.s))  # compile and warm


Compact = tuple[int, float, int, ObserveOption | None]


def _search_compact(job: list[Job]) -> list[Compact]:
    """What an expansion keeps: choice, cost, nodes and the chosen option (small to send)."""
    assert _worker is not None
    out: list[Compact] = []
    for r in _worker.search_many(job):
        out.append((r.choice, r.cost, r.nodes, r.option(r.choice - 2) if r.choice >= 2 else None))
    return out


@njit(nogil=True)
def _spin(n: int) -> float:
    acc = 0.0
    for i in range(n):
        acc += (i % 7) * 1e-9
    return acc


def timed(f: Callable[[], Any], repeat: int = 3) -> float:
    """Best wall time (s) of ``repeat`` calls."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def _planner(s: DoorsScenario, searcher: Searcher, workers: int, cap: int) -> DoorsPlanner:
    """The pruned initial plan, keeping only its first ``cap`` open nodes."""
    est = make_estimator("learned", scenario=s.name)
    p = DoorsPlanner(s, s.start, prior_belief(s), est, searcher, workers)
    p.generate()
    p.prune(s.start)
    left = cap
    for i in p.active:
        c = p.candidates[i]
        c.open = c.open[:left]
        left -= len(c.open)
    return p


def scaling(name: str, repeat: int, cap: int) -> dict[str, Any]:
    global _worker
    s = load_scenario(name)
    searcher = Searcher(s, "numba")
    p = _planner(s, searcher, 1, cap)
    jobs = [
        (searcher.points.point(n.point), n.belief) for i in p.active for n in p.candidates[i].open
    ]
    searcher.search_many(jobs)  # warm tables
    one = searcher.search_many(jobs, 1)
    assert searcher.search_many(jobs, 2) == one, "threads must not change a search"
    nodes = sum(r.nodes for r in one)
    t1 = timed(lambda: searcher.search_many(jobs, 1), repeat)
    t2 = timed(lambda: searcher.search_many(jobs, 2), repeat)

    def iteration(workers: int) -> float:
        q = _planner(s, searcher, workers, cap)
        t0 = time.perf_counter()
        q.iterate()
        return time.perf_counter() - t0

    p1 = min(iteration(1) for _ in range(repeat))
    p2 = min(iteration(2) for _ in range(repeat))
    searcher.close()

    halves = [jobs[0::2], jobs[1::2]]
    _worker = searcher
    serial = timed(lambda: _search_compact(halves[0]) + _search_compact(halves[1]), repeat)
    with ProcessPoolExecutor(2, initializer=_init, initargs=(name,)) as ex:
        list(ex.map(_search_compact, [jobs, jobs]))  # warm each worker's tables the same way
        got: list[list[Compact]] = []
        procs = timed(lambda: got.append(list(ex.map(_search_compact, halves))), repeat)
    assert sum(r[2] for part in got[0] for r in part) == nodes

    spin_n = 200_000_000
    _spin(10)
    m1 = timed(lambda: (_spin(spin_n), _spin(spin_n)), 2)
    with ThreadPoolExecutor(2) as ex:
        m2 = timed(lambda: list(ex.map(_spin, [spin_n, spin_n])), 2)
    return {
        "open_nodes": len(jobs),
        "nodes": nodes,
        "search_many": {"1_s": t1, "2_s": t2, "speedup": t1 / t2},
        "planner": {"1_s": p1, "2_s": p2, "speedup": p1 / p2},
        "processes": {"serial_s": serial, "2_s": procs, "speedup": serial / procs},
        "machine": {"1_s": m1, "2_s": m2, "speedup": m1 / m2},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="building")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--open-nodes", type=int, default=2000)
    ap.add_argument("--json")
    args = ap.parse_args()
    s = load_scenario(args.scenario)
    out = {
        "scenario": args.scenario,
        "numba": single(s, "numba", args.repeat),
        "numpy": single(s, "numpy", 1),
        "counting": counting(s),
        "two_cores": scaling(args.scenario, args.repeat, args.open_nodes),
    }
    text = json.dumps(out, indent=2)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
