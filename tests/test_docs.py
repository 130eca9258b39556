"""The documentation: links that resolve, a CLI page generated from the parser, includes.

``mkdocs build --strict`` (run by ``.ci/run``) checks the site's links and
anchors between pages; these tests check what it cannot: README.md's links,
that no link leaves the repository except to a public web page, that
``docs/cli.md`` is the output of ``scripts/cli_reference.py`` and lists every
option, and the hook that includes source excerpts.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

import pytest

from pacs.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]

_FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.MULTILINE | re.DOTALL)
_CODE = re.compile(r"`[^`\n]*`")
_COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)
#: Inline links and images ``[text](target "title")``, reference definitions
#: ``[id]: target`` and HTML ``href``/``src`` attributes.
_LINKS = (
    re.compile(r"!?\[[^\]]*\]\(\s*<?(?P<target>[^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)"),
    re.compile(r"^ {0,3}\[[^\]]+\]:\s*<?(?P<target>\S+?)>?(?:\s|$)", re.MULTILINE),
    re.compile(r"\b(?:href|src)\s*=\s*[\"'](?P<target>[^\"']+)[\"']"),
)
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def _script(name: str) -> ModuleType:
    """Import ``scripts/<name>.py`` (the scripts are not a package)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def links(markdown: str) -> list[str]:
    """Link targets of ``markdown``, outside code blocks, inline code and comments."""
    text = _COMMENT.sub("", _CODE.sub("", _FENCE.sub("", markdown)))
    return [m["target"] for pattern in _LINKS for m in pattern.finditer(text)]


def link_problem(page: Path, target: str) -> str | None:
    """Why ``target`` (a link on ``page``) is not allowed, or ``None`` if it is."""
    if _SCHEME.match(target):
        if target.startswith(("https://", "http://")):
            return None
        return "only http(s) links may leave the repository"
    if target.startswith("#"):
        return None  # an anchor on the page itself; mkdocs --strict checks docs/ anchors
    path = target.split("#", 1)[0].split("?", 1)[0]
    if path.startswith(("/", "\\", "~")):
        return "absolute file path"
    resolved = (page.parent / path).resolve()
    if not resolved.is_relative_to(ROOT):
        return "leaves the repository"
    if "shared" in Path(path).parts:
        return "points into shared/, which is not part of the repository"
    if page.is_relative_to(DOCS) and not resolved.is_relative_to(DOCS):
        return "leaves docs/: the site cannot serve it"
    if not resolved.exists():
        return "no such file"
    return None


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve_and_stay_in_the_repository(page: Path) -> None:
    problems = [
        f"{target}: {why}"
        for target in links(page.read_text(encoding="utf-8"))
        if (why := link_problem(page, target)) is not None
    ]
    assert not problems, f"{page.relative_to(ROOT)}: " + "; ".join(problems)


def test_link_scanner_finds_and_judges_every_kind(tmp_path: Path) -> None:
    text = (
        '[a](docs/model.md) ![b](docs/figures/sweep.png "t") [c](https://example.org/x)\n'
        "`[skip](in-code.md)` <!-- [skip](in-comment.md) -->\n"
        "```\n[skip](in-fence.md)\n```\n"
        '[d]: ftp://host/file\n<a href="/etc/passwd">e</a> [f](../shared/SPEC.md) [g](#top)\n'
    )
    found = links(text)
    assert sorted(found) == sorted(
        [
            "docs/model.md",
            "docs/figures/sweep.png",
            "https://example.org/x",
            "ftp://host/file",
            "/etc/passwd",
            "../shared/SPEC.md",
            "#top",
        ]
    )
    readme = ROOT / "README.md"
    judged = {t: link_problem(readme, t) for t in found}
    assert judged["docs/model.md"] is None and judged["https://example.org/x"] is None
    assert judged["#top"] is None
    assert judged["ftp://host/file"] == "only http(s) links may leave the repository"
    assert judged["/etc/passwd"] == "absolute file path"
    assert judged["../shared/SPEC.md"] == "leaves the repository"
    assert link_problem(readme, "shared/SPEC.md") is not None
    assert link_problem(readme, "docs/no-such-page.md") == "no such file"
    assert link_problem(DOCS / "index.md", "../examples/door.py") == (
        "leaves docs/: the site cannot serve it"
    )


def test_cli_page_is_the_generator_output() -> None:
    expected = _script("cli_reference").render()
    actual = (DOCS / "cli.md").read_text(encoding="utf-8")
    assert actual == expected, "docs/cli.md is out of date: run python scripts/cli_reference.py"


def _parsers(
    parser: argparse.ArgumentParser, prog: str = "pacs"
) -> list[tuple[str, argparse.ArgumentParser]]:
    out = [(prog, parser)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += _parsers(sub, f"{prog} {name}")
    return out


def test_cli_page_documents_every_command_and_option() -> None:
    page = (DOCS / "cli.md").read_text(encoding="utf-8")
    sections = re.split(r"^#{2,} ", page, flags=re.MULTILINE)
    by_command = {s.split("\n", 1)[0].strip("`"): s for s in sections[1:]}
    parsers = _parsers(build_parser())
    assert sorted(by_command) == sorted(prog for prog, _ in parsers)
    for prog, parser in parsers:
        for action in parser._actions:
            for option in action.option_strings:
                assert f"`{option}`" in by_command[prog], f"{prog} {option}"
            if action.help and action.help is not argparse.SUPPRESS:
                assert " ".join(action.help.split()) in by_command[prog], f"{prog} {action.dest}"
        if parser.description:
            assert parser.description in by_command[prog]


def test_results_page_holds_the_result_tables() -> None:
    """The results are written in docs/results.md itself (the README keeps one summary)."""
    page = (DOCS / "results.md").read_text(encoding="utf-8")
    assert "<!-- readme-section:" not in page
    blocks = re.findall(r"<!-- table:([\w-]+) -->", page)
    assert {"table1-learned", "table1-optimistic", "sweep", "optimum", "peer"} <= set(blocks)
    assert {"doors-measured", "doors-overlap-prune-measured"} <= set(blocks)


def test_python_source_extracts_definitions_and_assignments() -> None:
    hooks = _script_or_skip("docs_hooks")
    source = (
        "A, B = 1, 2\nC: int = 3\n\n\ndef f(x):\n    return x\n\n\n"
        "class K:\n    @staticmethod\n    def g(\n        y,\n    ):\n        return y\n"
    )
    assert hooks.python_source(source, "B") == "A, B = 1, 2\n"
    assert hooks.python_source(source, "C") == "C: int = 3\n"
    assert hooks.python_source(source, "f") == "def f(x):\n    return x\n"
    assert hooks.python_source(source, "K.g") == (
        "@staticmethod\ndef g(\n    y,\n):\n    return y\n"
    )
    for missing in ("g", "K.f", "Z"):
        with pytest.raises(KeyError):
            hooks.python_source(source, missing)


def test_writing_a_domain_excerpts_exist_in_the_example() -> None:
    hooks = _script_or_skip("docs_hooks")
    page = (DOCS / "writing-a-domain.md").read_text(encoding="utf-8")
    wanted = re.findall(r"^<!-- python: (\S+) ([\w.]+) -->$", page, flags=re.MULTILINE)
    assert ("examples/door.py", "DoorDomain") in wanted
    for path, name in wanted:
        assert hooks.python_source((ROOT / path).read_text(encoding="utf-8"), name)


def _script_or_skip(name: str) -> ModuleType:
    """The hooks module, which imports mkdocs (the ``docs`` extra, installed by CI)."""
    pytest.importorskip("mkdocs", reason="the docs extra is not installed")
    return _script(name)


def test_sphinx_roles_become_inline_code() -> None:
    pytest.importorskip("griffe", reason="the docs extra is not installed")
    roles = _script("griffe_roles")
    text = (
        "See :func:`run_trial`, :class:`~pacs.core.scheduler.Domain`, "
        ":py:meth:`Planner.iterate` and :data:`pacs.core.sim.MODES`; ``kept`` and :other:`x`."
    )
    assert roles.plain_roles(text) == (
        "See `run_trial`, `Domain`, `Planner.iterate` and `pacs.core.sim.MODES`; "
        "``kept`` and :other:`x`."
    )


def test_writing_a_domain_shows_its_code_in_the_markdown_itself() -> None:
    """Read as a file, the page shows the example's code (blocks written by
    ``scripts/docs_hooks.py``), and the blocks are the example's current code."""
    hooks = _script_or_skip("docs_hooks")
    page = (DOCS / "writing-a-domain.md").read_text(encoding="utf-8")
    assert page.count("```python\n") >= page.count("<!-- python: ") >= 6
    assert hooks.fill(page, ROOT) == page
    stale = page.replace("DETOUR_LEN, SPEED, T_OBS = 700.0", "DETOUR_LEN, SPEED, T_OBS = 701.0")
    assert hooks.fill(stale, ROOT) == page  # a drifted block is rewritten (the build refuses it)
