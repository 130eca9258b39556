"""The doors golden set (``tests/golden/doors.jsonl.gz``) keeps exercising what it guards.

The byte-for-byte comparison itself is ``tests/test_golden.py`` (every setting of
``golden_traces.SETTINGS``, ``doors`` included); this checks, from the stored
runs alone, that the set covers planning while acting, acting while planning and
runs with several observations, so a speed change that alters any of them shows.
"""

from __future__ import annotations

import json
from collections import Counter

from golden_traces import DOORS_BUILDING_RUNS, load
from pacs.core.sim import PAPER_MODES as MODES


def test_the_doors_set_covers_awp_pwa_and_several_observations():
    runs = load("doors")
    small = [k for k in runs if k.startswith("doors building-small ")]
    big = [k for k in runs if k.startswith("doors building ")]
    assert len(small) == 2 * 3 * 3 * len(MODES) + len(MODES)
    assert len(big) == sum(len(r[3]) for r in DOORS_BUILDING_RUNS)
    cases: Counter[str] = Counter()
    pwa: Counter[str] = Counter()
    observations: Counter[int] = Counter()
    for text in runs.values():
        summary = json.loads(text.splitlines()[0])
        cases.update(summary["cases"])
        pwa.update(summary["pwa"])
        observations[len(summary["observations"])] += 1
        assert len(text.splitlines()) > 2  # a trace, not only a summary
    assert cases["1"] > 0 and cases["2b"] > 0 and cases["stop"] > 0, cases
    assert pwa["options_run"] > 0 and pwa["resumed"] > 0, pwa
    assert max(observations) >= 3, observations
