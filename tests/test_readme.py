"""The README's generated blocks: well formed, and small ones regenerate identically.

The full campaigns (Table 1, sweep) are not run here; ``python
scripts/readme_tables.py --check`` compares every block.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
RESULTS = ROOT / "docs" / "results.md"


def _load() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "readme_tables", ROOT / "scripts" / "readme_tables.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["readme_tables"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


rt = _load()


def test_every_block_is_well_formed_and_has_a_generator() -> None:
    found: dict[str, str] = {}
    for page in rt.PAGES:
        text = page.read_text("utf-8")
        for name in rt.blocks(text):
            assert name not in found, f"{name} is in two pages"
            found[name] = text
    assert set(found) == set(rt.GENERATORS)
    for name, text in found.items():
        assert rt.block_text(text, name).strip(), f"block {name} is empty"


def test_the_readme_is_a_front_door() -> None:
    """At most 200 lines, with the headline table; the results live in docs/results.md."""
    text = README.read_text("utf-8")
    assert len(text.splitlines()) <= 200
    assert set(rt.blocks(text)) == {"headline"}


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("<!-- table:a -->\nx\n", "never closed"),
        ("x\n<!-- /table:a -->\n", "closes nothing"),
        ("<!-- table:a -->\n<!-- table:b -->\n<!-- /table:b -->\n<!-- /table:a -->\n", "inside"),
        ("<!-- table:a -->\n<!-- /table:a -->\n<!-- table:a -->\n<!-- /table:a -->\n", "twice"),
        ("<!-- table:a -->\n<!-- /table:b -->\n", "closes nothing"),
        ("<!-- table: a -->\n", "malformed"),
    ],
)
def test_malformed_markers_are_refused(text: str, needle: str) -> None:
    with pytest.raises(rt.MarkerError, match=needle):
        rt.blocks(text)


def test_replace_block_changes_only_that_block() -> None:
    text = (
        "a\n<!-- table:x -->\nold\n<!-- /table:x -->\n"
        "b\n<!-- table:y -->\nkeep\n<!-- /table:y -->\n"
    )
    new = rt.replace_block(text, "x", "new 1\nnew 2\n")
    assert rt.block_text(new, "x") == "new 1\nnew 2\n"
    assert rt.block_text(new, "y") == "keep\n"
    assert new.startswith("a\n") and "\nb\n" in new and new.endswith("\n")


@pytest.mark.parametrize("name", ["runs", "estimators", "estimators-summary", "live-vs-sim"])
def test_small_blocks_regenerate_identically(name: str) -> None:
    """What ``pacs run --compare`` and the planner benchmark print now is in the README."""
    assert rt.main(["--check", name]) == 0


def test_check_reports_a_stale_block(tmp_path: Path, capsys) -> None:
    text = RESULTS.read_text("utf-8")
    stale = rt.replace_block(text, "runs", "| stale |\n")
    path = tmp_path / "results.md"
    path.write_text(stale, "utf-8")
    assert rt.main(["--check", "--readme", str(path), "runs"]) == 1
    assert "runs differs" in capsys.readouterr().err
    assert rt.main(["--readme", str(path), "runs"]) == 0
    assert path.read_text("utf-8") == text


def test_the_first_two_commands_are_the_documented_ones() -> None:
    first_block = README.read_text("utf-8").split("```bash\n", 1)[1].split("```", 1)[0]
    setup = "python3 -m venv .venv && .venv/bin/pip install -q -e "
    # The test command installs exactly what CI installs ("exactly as CI does").
    ci = (ROOT / ".ci" / "run").read_text("utf-8")
    extras = re.search(r"pip install -q -e '(\.\[[a-z,]+\])'", ci)
    assert extras is not None
    assert first_block.splitlines() == [
        setup + "'.[dev]' && .venv/bin/pacs table1",
        setup + f"'{extras.group(1)}' && .venv/bin/python -m pytest",
    ]
    assert ".venv/bin/python -m pytest" in ci.splitlines()[-1]


def _python_blocks() -> list[str]:
    text = README.read_text("utf-8")
    return [part.split("```", 1)[0] for part in text.split("```python\n")[1:]]


def test_the_readme_has_its_two_python_examples() -> None:
    assert len(_python_blocks()) == 2


@pytest.mark.parametrize("index", [0, 1])
def test_python_examples_run(index: int, monkeypatch, capsys) -> None:
    """The README's Python blocks run as written (from the repository root)."""
    code = _python_blocks()[index]
    monkeypatch.chdir(ROOT)
    monkeypatch.setattr(sys, "path", list(sys.path))
    exec(compile(code, f"README python block {index + 1}", "exec"), {})
    assert "both" in capsys.readouterr().out
