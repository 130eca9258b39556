"""MkDocs hooks (``hooks:`` in ``mkdocs.yml``): pages that include the repository's own text.

A line ``<!-- python: PATH NAME -->`` is replaced, when the site is built, by
the source of the top-level function or class ``NAME`` (or ``Class.method``)
of the Python file ``PATH`` (from the repository root), as a fenced code
block, so a page cannot drift from the code it shows;
``docs/writing-a-domain.md`` walks through ``examples/door.py`` with it. (The
result tables are written in ``docs/results.md`` itself, by
``scripts/readme_tables.py``.)
"""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError

_PYTHON = re.compile(r"^<!-- python: (?P<path>\S+) (?P<name>[\w.]+) -->[ \t]*$", re.MULTILINE)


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


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """MkDocs hook: replace a page's ``<!-- python: … -->`` lines."""
    root = Path(config.config_file_path).parent
    page_path = page.file.src_uri

    def code(match: re.Match[str]) -> str:
        path, name = match["path"], match["name"]
        try:
            source = (root / path).read_text(encoding="utf-8")
            return f"```python\n{python_source(source, name)}```"
        except OSError as exc:
            raise PluginError(f"{page_path}: cannot read {path}: {exc.strerror}") from None
        except KeyError:
            raise PluginError(f"{page_path}: {path} defines no {name}") from None

    return _PYTHON.sub(code, markdown)
