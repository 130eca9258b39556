"""The ``pacs`` console script's entry point: Ctrl-C during start-up exits quietly.

Importing :mod:`pacs.cli` takes a second or more (NumPy, SciPy, Numba, the
compiled kernels) and :func:`pacs.cli.main` installs its handlers only once it
runs; a Ctrl-C before then would print a ``KeyboardInterrupt`` traceback. This
module (outside the ``pacs`` package, whose ``__init__`` is the heavy import)
guards that import and ends such a run as ``main`` ends an interrupted one:
one line on stderr and exit status 130 (128 + SIGINT).
"""

from __future__ import annotations

import sys

#: Exit status of a run interrupted by Ctrl-C (128 + SIGINT).
INTERRUPTED = 130


def main() -> int:
    """Import the command line and run it; 130 if interrupted before its handlers."""
    try:
        from pacs.cli import main as cli_main

        return cli_main()
    except KeyboardInterrupt:
        print("pacs: interrupted", file=sys.stderr)
        return INTERRUPTED


if __name__ == "__main__":
    raise SystemExit(main())
