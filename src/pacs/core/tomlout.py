"""Writing scenario values as TOML (the reader is :func:`pacs.core.resources.parse_toml`).

Both domains write a scenario back as TOML (``pacs scenario show``, and the
experiments, which hand the scenario to their worker processes as text), and
every scenario the loader accepts must read back equal. :func:`toml_value`
writes one value of the scenario's plain data:

* ``bool``: ``true`` / ``false``;
* ``int``: its decimal digits (an integer stays an integer: ``workers = 2``);
* ``float``: :func:`repr`, the shortest text that reads back to the same float
  (``2500.0``, ``1e-05``, ``-0.0``; always a valid TOML float when finite);
* ``str``: a TOML basic string: ``"`` and ``\\`` escaped, ``\\b \\t \\n \\f \\r``
  by their short escapes, every other character that :meth:`str.isprintable`
  refuses (control characters, separators, format characters…) as
  ``\\uXXXX`` or, beyond the BMP, ``\\UXXXXXXXX``; everything else, non-ASCII
  included, written literally (the text is UTF-8), so never a surrogate pair;
* a list or tuple: ``[a, b, …]``.
"""

from __future__ import annotations

import math
from typing import Any

_SHORT = {"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r", '"': '\\"', "\\": "\\\\"}


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string (quoted), read back exactly by any TOML 1.0 reader.

    Raises:
        ValueError: ``text`` holds a lone surrogate, which no TOML string can hold.
    """
    out = ['"']
    for c in text:
        short = _SHORT.get(c)
        if short is not None:
            out.append(short)
        elif c.isprintable():
            out.append(c)
        else:
            n = ord(c)
            if 0xD800 <= n <= 0xDFFF:
                raise ValueError(f"a TOML string cannot hold the surrogate U+{n:04X}")
            out.append(f"\\u{n:04X}" if n <= 0xFFFF else f"\\U{n:08X}")
    out.append('"')
    return "".join(out)


def toml_value(v: Any) -> str:
    """A TOML value of a scenario's plain data (see the module docstring).

    Raises:
        ValueError: a float that is not finite, or a type TOML values here do not take.
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"a scenario number must be finite, got {v!r}")
        return repr(float(v))  # float(): a NumPy float's repr names its type
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise ValueError(f"no TOML value for {type(v).__name__}")


__all__ = ["toml_string", "toml_value"]
