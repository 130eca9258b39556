"""The ideal-versus-IR-SIM table of docs/robots.md is what its script prints from the runs."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from helpers import ROOT


def _gap_module():
    path = ROOT / "benchmarks" / "irsim_gap.py"
    spec = importlib.util.spec_from_file_location("irsim_gap", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("irsim_gap", module)
    spec.loader.exec_module(module)
    return module


def test_the_docs_table_is_the_committed_runs_table() -> None:
    runs = sorted(str(p) for p in (ROOT / "results" / "irsim").glob("*.jsonl"))
    assert len(runs) == 2
    # The docs list the gate world first, as the command that made it does.
    runs.sort(key=lambda p: Path(p).name != "miura-shirai.jsonl")
    text = (ROOT / "docs" / "robots.md").read_text("utf-8")
    block = text.split("<!-- table:irsim -->\n", 1)[1].split("\n<!-- /table:irsim -->", 1)[0]
    assert block == _gap_module().table(runs)


def test_the_agreement_table_is_the_committed_runs_table() -> None:
    """docs/robots.md's simulation-against-IR-SIM table is what --agreement prints."""
    runs = [
        str(ROOT / "results" / "irsim-agreement" / f"{name}.jsonl")
        for name in ("miura-shirai", "miura-shirai-keep", "building-small", "building-small-keep")
    ]
    text = (ROOT / "docs" / "robots.md").read_text("utf-8")
    block = text.split("<!-- table:agreement -->\n", 1)[1].split("\n<!-- /table:agreement -->")[0]
    assert block == _gap_module().agreement(runs)
    rows = [line for line in block.splitlines()[2:]]
    assert len(rows) == 20  # both worlds, both pairs, every mode


def test_the_building_table_is_the_committed_runs_table() -> None:
    """docs/robots.md's `building` in real time (×1): what --agreement prints of its runs."""
    runs = [str(ROOT / "results" / "irsim-building" / "building.jsonl")]
    text = (ROOT / "docs" / "robots.md").read_text("utf-8")
    block = text.split("<!-- table:agreement-building -->\n", 1)[1]
    block = block.split("\n<!-- /table:agreement-building -->")[0]
    assert block == _gap_module().agreement(runs)
    assert len(block.splitlines()[2:]) == 5  # one pair, every mode
