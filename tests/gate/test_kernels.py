"""The compiled one-step search (pacs.gate.kernels) equals the NumPy path, and degrades."""

from __future__ import annotations

import numpy as np
import pytest

from pacs import Belief, Planner, SearchSpace, load_scenario, make_estimator
from pacs.domains import builtin_scenarios
from pacs.gate import kernels


@pytest.mark.skipif(not kernels.AVAILABLE, reason="Numba not installed")
@pytest.mark.parametrize("p0", [0.1, 0.5, 0.9])
def test_compiled_kernel_matches_numpy(p0: float) -> None:
    scen = load_scenario("miura-shirai").with_p0(p0)
    fast, slow = SearchSpace(scen), SearchSpace(scen)
    fast.use_kernel, slow.use_kernel = True, False
    pf = Planner(fast, scen.start, Belief(*scen.prior()), make_estimator("exhaustive"))
    ps = Planner(slow, scen.start, Belief(*scen.prior()), make_estimator("exhaustive"))
    pf.generate()
    ps.generate()
    for _ in range(3):
        ids = pf._open()
        lays_f = [fast.layout(fast.point(i)) for i in pf.nodes.pt[ids].tolist()]
        lays_s = [slow.layout(slow.point(i)) for i in ps.nodes.pt[ids].tolist()]
        rf = fast.search(lays_f, pf.nodes.a[ids], pf.nodes.b[ids])
        rs = slow.search(lays_s, ps.nodes.a[ids], ps.nodes.b[ids])
        for name in ("count", "choice", "child_ptr", "child_bin"):
            np.testing.assert_array_equal(getattr(rf, name), getattr(rs, name))
        for name in ("cost", "fixed", "p_impassable", "p_pass", "child_p", "child_a", "child_b"):
            np.testing.assert_allclose(getattr(rf, name), getattr(rs, name), rtol=0, atol=1e-11)
        assert pf.iterate() == ps.iterate()
    np.testing.assert_allclose(pf.costs(scen.start), ps.costs(scen.start), rtol=0, atol=1e-10)


@pytest.mark.skipif(not kernels.AVAILABLE, reason="Numba not installed")
def test_kernels_degrade_without_a_writable_numba_cache() -> None:
    import subprocess
    import sys

    code = (
        "import numba.core.caching as c\n"
        "c.CacheImpl._locator_classes = []\n"
        "from pacs.core import jit\n"
        "from pacs.cli import main\n"
        "assert not jit.CACHING\n"
        "raise SystemExit(main(['scenario', 'list']))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == list(builtin_scenarios())  # both domains' built-ins
    assert proc.stderr.count("\n") == 1 and "no writable Numba cache" in proc.stderr
