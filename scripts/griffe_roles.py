"""A griffe extension for the docs site: Sphinx roles in docstrings as inline code.

The docstrings cite objects the Sphinx way (``:func:`run_trial```,
``:class:`~pacs.core.scheduler.Domain```); Markdown has no roles, so the API
reference (mkdocstrings, ``mkdocs.yml``) would show them verbatim. This turns
each into inline code of the name as Sphinx displays it (the last component
after ``~``), leaving the source unchanged.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|mod|data|attr|meth|exc|obj|const):`(?P<name>[^`]+)`")


def plain_roles(text: str) -> str:
    """``text`` with every ``:role:`name``` replaced by ```name``` (``~a.b`` → ```b```)."""

    def code(match: re.Match[str]) -> str:
        name = match["name"]
        if name.startswith("~"):
            name = name.rsplit(".", 1)[-1]
        return f"`{name}`"

    return _ROLE.sub(code, text)


class SphinxRolesAsCode(griffe.Extension):
    """Rewrites the roles of every docstring as the object tree is built."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        """Rewrite ``obj``'s docstring (griffe calls this for every object)."""
        if obj.docstring is not None:
            obj.docstring.value = plain_roles(obj.docstring.value)
