"""``scripts/readme_tables.py`` without an optional extra: it checks the rest, and says so."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "readme_tables_extras", ROOT / "scripts" / "readme_tables.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["readme_tables_extras"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


rt = _load()


def test_without_pomdp_py_the_peer_block_is_skipped_and_the_rest_checked(
    monkeypatch, capsys
) -> None:
    monkeypatch.setitem(sys.modules, "pomdp_py", None)  # import pomdp_py raises ImportError
    assert rt.missing_extra("peer") == "needs the peers extra (pomdp_py is not installed)"
    assert rt.missing_extra("runs") is None
    assert rt.main(["--check", "runs", "peer"]) == 0
    out = capsys.readouterr().out
    assert "skipped block peer: needs the peers extra (pomdp_py is not installed)" in out
    assert "checked 1 block(s), 1 as printed: runs" in out


def test_with_pomdp_py_the_peer_block_is_checked(capsys) -> None:
    pytest.importorskip("pomdp_py", reason="the peers extra is not installed")
    assert rt.missing_extra("peer") is None
    assert rt.main(["--check", "peer"]) == 0
    assert "checked 1 block(s), 1 as printed: peer" in capsys.readouterr().out


def test_every_generator_needing_an_extra_is_declared() -> None:
    assert set(rt.NEEDS) <= set(rt.GENERATORS)
