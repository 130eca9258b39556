"""Does the control loop stay on time while the planner works? Thread vs process.

Run:  .venv/bin/python benchmarks/bench_live_worker.py

A 500 Hz control loop (what ``pacs live`` does while waiting: poll the robot,
check for cancel) measures how late each tick wakes while the planner runs the
``miura-shirai-fine`` step 0 + 2 iterations (exhaustive) over and over for a
few seconds: (a) nothing running, (b) the planner in a worker thread of the
same process, (c) the planner in a separate process.
"""

from __future__ import annotations

import multiprocessing as mp
import threading
import time

import numpy as np

from pacs import Belief, Planner, SearchSpace, load_scenario, make_estimator
from pacs.gate import kernels

PERIOD = 0.002
SECONDS = 3.0


def planner_work(stop: threading.Event | None = None, seconds: float = SECONDS) -> int:
    s = load_scenario("miura-shirai-fine")
    end = time.perf_counter() + seconds
    nodes = 0
    while time.perf_counter() < end and not (stop and stop.is_set()):
        space = SearchSpace(s)
        p = Planner(space, s.start, Belief(*s.prior()), make_estimator("exhaustive"))
        nodes += p.generate()
        for _ in range(2):
            nodes += p.iterate()
    return nodes


def control_loop(seconds: float) -> np.ndarray:
    late = []
    nxt = time.perf_counter() + PERIOD
    end = time.perf_counter() + seconds
    while nxt < end:
        time.sleep(max(0.0, nxt - time.perf_counter()))
        late.append(time.perf_counter() - nxt)
        nxt += PERIOD
    return np.array(late) * 1e3


def report(name: str, late: np.ndarray) -> None:
    print(
        f"{name:<22} ticks {len(late):5d}  lateness ms: median {np.median(late):6.3f}  "
        f"p99 {np.percentile(late, 99):6.3f}  max {late.max():6.3f}"
    )


def main() -> None:
    kernels.warm_up()
    planner_work(seconds=0.5)  # warm caches
    report("idle", control_loop(SECONDS))
    t = threading.Thread(target=planner_work)
    t.start()
    report("planner in a thread", control_loop(SECONDS))
    t.join()
    proc = mp.get_context("spawn").Process(target=planner_work, kwargs={"seconds": SECONDS + 2})
    proc.start()
    time.sleep(2.0)  # let the child import and warm up
    report("planner in a process", control_loop(SECONDS))
    proc.join()


if __name__ == "__main__":
    main()
