"""The doors world through the generic core: ``check_domain`` and ``run_trial`` in every mode."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from pacs.core.check import check_domain
from pacs.core.sim import MODES, run_trial
from pacs.domains import load_scenario
from pacs.doors.domain import DoorsDomain, route_index, route_name
from pacs.doors.model import FALLBACK


@pytest.fixture(scope="module")
def domain() -> DoorsDomain:
    return DoorsDomain(load_scenario("building-small"))


def test_check_domain_passes(domain: DoorsDomain) -> None:
    # No warnings: every simulated observation lands in a predicted outcome.
    assert check_domain(domain, seeds=(1, 2), draws=20) == []
    low = DoorsDomain(domain.scenario.with_p0(0.2))
    assert check_domain(low, seeds=(3,), draws=20) == []


@pytest.mark.parametrize("mode", list(MODES))
def test_run_trial_every_mode_is_deterministic(domain: DoorsDomain, mode: str) -> None:
    a, b = run_trial(domain, mode, 7), run_trial(domain, mode, 7)
    assert a.trace_lines() == b.trace_lines()
    summary = a.summary()
    json.dumps(summary, allow_nan=True)
    assert a.route in {"fallback", "door 1", "door 2"}
    assert math.isfinite(a.t_arrive) and a.t_arrive >= a.t_decide > 0.0
    assert len(a.truth["widths"]) == 2 and all(math.isfinite(w) for w in a.truth["widths"])
    ends = [e for e in a.events if e["event"] == "arrive"]
    assert ends and ends[-1]["position"] == list(domain.scenario.destination)


def test_draw_order_is_widths_then_one_uniform_per_door(domain: DoorsDomain) -> None:
    s = domain.scenario
    rng, ref = np.random.default_rng(3), np.random.default_rng(3)
    w = domain.draw_truth(rng, None)
    assert w == tuple(float(ref.uniform(*s.prior(k))) for k in range(s.k))
    at = s.doors[1].position
    m = domain.measure(at, w, rng)
    expect = [w[k] + s.error(k, at) * (2.0 * float(ref.uniform()) - 1.0) for k in range(s.k)]
    assert list(m) == expect
    assert m[1] == w[1]  # exact at the door
    # A fixed truth still makes the draws (the same stream afterwards).
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    domain.draw_truth(r1, None)
    assert domain.draw_truth(r2, (70.0, 50.0)) == (70.0, 50.0)
    assert r1.uniform() == r2.uniform()
    with pytest.raises(ValueError, match="one finite width per door"):
        domain.draw_truth(r2, (70.0, math.nan))


def test_fixed_widths_decide_the_route(domain: DoorsDomain) -> None:
    s = domain.scenario
    both_closed = run_trial(domain, "sequential", 1, truth=(s.robot_width - 10.0,) * 2)
    assert both_closed.route == "fallback"
    assert both_closed.truth == {"widths": [s.robot_width - 10.0] * 2}
    both_open = run_trial(domain, "sequential", 1, truth=(s.robot_width + 10.0,) * 2)
    assert both_open.route.startswith("door")


def test_routes_and_legs(domain: DoorsDomain) -> None:
    s = domain.scenario
    assert route_name(FALLBACK) == "fallback" and route_name(1) == "door 2"
    assert route_index("door 1", 2) == 0 and route_index("fallback", 2) == FALLBACK
    with pytest.raises(ValueError):
        route_index("door 3", 2)
    legs = domain.route_legs(s.start, "door 2")
    assert legs == [
        (s.doors[1].position, math.dist(s.start, s.doors[1].position)),
        (s.destination, s.doors[1].route_length),
    ]
    assert domain.route_legs(s.fallback_entrance, "fallback") == [
        (s.destination, s.fallback_length)
    ]


def test_interpret_refuses_bad_measurements(domain: DoorsDomain) -> None:
    s = domain.scenario
    state = domain.initial_state()
    with pytest.raises(ValueError, match="finite"):
        domain.interpret(s.doors[0].position, state, (math.inf, 60.0))
    with pytest.raises(ValueError, match="finite"):
        domain.interpret(s.doors[0].position, state, (60.0,))
    obs = domain.interpret(s.doors[0].position, state, (s.robot_width + 5.0, s.robot_width + 5.0))
    assert obs.key is not None or obs.route is not None


WARM_CHECK = """
from pacs.core.jit import AVAILABLE
from pacs.doors import batch
from pacs.domains import load_scenario, make_domain
kernels = [batch._batch_loop, batch._best_tour]
assert AVAILABLE and not any(k.signatures for k in kernels)
make_domain(load_scenario("building"))
print(all(k.signatures for k in kernels))
"""


def test_make_domain_loads_the_doors_kernels_in_a_fresh_process() -> None:
    """A measured run's first search must not pay for compiling or loading them."""
    pytest.importorskip("numba")
    out = subprocess.run(
        [sys.executable, "-c", WARM_CHECK], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "True"
