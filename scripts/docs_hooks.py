"""MkDocs hooks (``hooks:`` in ``mkdocs.yml``): pages that show the repository's own code.

A block

    <!-- python: PATH NAME -->
    ```python
    …
    ```
    <!-- /python -->

holds the source of the top-level function, class or assignment ``NAME`` (or
``Class.method``) of the Python file ``PATH`` (from the repository root), so
that the page shows its code when read as a file too;
``docs/writing-a-domain.md`` walks through ``examples/door.py`` with them.
``python scripts/docs_hooks.py`` writes the blocks (a bare ``<!-- python: PATH
NAME -->`` line becomes one); ``--check`` only compares, and the site build
refuses a page whose blocks differ from the code, so a page cannot drift from
the code it shows. (The result tables are written in ``docs/results.md``
itself, by ``scripts/readme_tables.py``.)
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError

_PYTHON = re.compile(
    r"^<!-- python: (?P<path>\S+) (?P<name>[\w.]+) -->[ \t]*"
    r"(?:\n```python\n.*?^```\n<!-- /python -->[ \t]*)?$",
    re.MULTILINE | re.DOTALL,
)
ROOT = Path(__file__).resolve().parent.parent
#: The pages with blocks of code.
PAGES = ("docs/writing-a-domain.md",)


def _defines(node: ast.stmt) -> set[str]:
    """The names a statement defines: a def's or class's, or an assignment's targets."""
    if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
        return {node.name}
    targets = node.targets if isinstance(node, ast.Assign) else []
    if isinstance(node, ast.AnnAssign):
        targets = [node.target]
    names: set[str] = set()
    for target in targets:
        elts = target.elts if isinstance(target, ast.Tuple) else [target]
        names.update(e.id for e in elts if isinstance(e, ast.Name))
    return names


def python_source(source: str, name: str) -> str:
    """The source text of the definition ``name`` in the Python module ``source``.

    Args:
        source: a Python module's text.
        name: a top-level function, class or assigned name (the whole assignment
            statement, e.g. ``A, B = …``), or ``Class.member`` for a method
            (decorators included).

    Returns:
        The definition's lines, dedented to the left margin.

    Raises:
        KeyError: when ``source`` defines no such name.
    """
    body: list[ast.stmt] = ast.parse(source).body
    node: ast.stmt | None = None
    for part in name.split("."):
        node = next((n for n in body if part in _defines(n)), None)
        if node is None:
            raise KeyError(name)
        body = node.body if isinstance(node, ast.ClassDef) else []
    assert node is not None and node.end_lineno is not None
    decorators = getattr(node, "decorator_list", [])
    first = min([node.lineno] + [d.lineno for d in decorators])
    lines = source.splitlines()[first - 1 : node.end_lineno]
    indent = min(len(line) - len(line.lstrip()) for line in lines if line.strip())
    return "\n".join(line[indent:] for line in lines) + "\n"


def fill(markdown: str, root: Path, where: str = "page") -> str:
    """``markdown`` with every ``<!-- python: … -->`` block holding the code it names.

    Raises:
        KeyError, OSError: a file that cannot be read or defines no such name,
            with ``where`` in the message.
    """

    def code(match: re.Match[str]) -> str:
        path, name = match["path"], match["name"]
        try:
            source = (root / path).read_text(encoding="utf-8")
        except OSError as exc:
            raise OSError(f"{where}: cannot read {path}: {exc.strerror}") from None
        try:
            text = python_source(source, name)
        except KeyError:
            raise KeyError(f"{where}: {path} defines no {name}") from None
        return f"<!-- python: {path} {name} -->\n```python\n{text}```\n<!-- /python -->"

    return _PYTHON.sub(code, markdown)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """MkDocs hook: refuse a page whose ``<!-- python: … -->`` blocks differ from the code."""
    root = Path(config.config_file_path).parent
    page_path = page.file.src_uri
    try:
        current = fill(markdown, root, page_path)
    except (KeyError, OSError) as exc:
        raise PluginError(str(exc).strip("'\"")) from None
    if current != markdown:
        raise PluginError(
            f"{page_path}: its code blocks differ from the code; run python scripts/docs_hooks.py"
        )
    return markdown


def main() -> int:
    """Write the pages' code blocks (``--check``: exit 1 when one is out of date)."""
    check = "--check" in sys.argv[1:]
    stale = []
    for page in PAGES:
        path = ROOT / page
        text = path.read_text(encoding="utf-8")
        current = fill(text, ROOT, page)
        if current != text:
            stale.append(page)
            if not check:
                path.write_text(current, encoding="utf-8")
    if check and stale:
        print(f"out of date: {', '.join(stale)} (run python scripts/docs_hooks.py)")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
