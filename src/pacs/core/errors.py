"""An exception and the ones it came from: the chain a traceback shows."""

from __future__ import annotations


def exception_chain(exc: BaseException) -> list[BaseException]:
    """``exc``, then the exception it came from (``__cause__``, else ``__context__``), and so on.

    A chain that loops (an exception set as its own context) ends at the repeat.
    """
    out: list[BaseException] = []
    todo: BaseException | None = exc
    while todo is not None and all(todo is not e for e in out):
        out.append(todo)
        todo = todo.__cause__ or todo.__context__
    return out
