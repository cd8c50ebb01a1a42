"""The ``llp`` command's entry point: :func:`llpmodel.coupling.cli.main`, with a stop while it loads.

Loading the command takes a second or more (numpy, scipy, FiPy, scikit-fem, numba, dask), and a
Ctrl-C or SIGTERM in that time reached no handler of the command's: it ended in a traceback of
whichever library was being imported.  This module imports nothing heavy itself, so that the
stop is caught from the first line of Python on.
"""

from __future__ import annotations

import sys

from llpmodel.coupling.stops import taken_as_interrupts

#: what a stop before the command has begun says: nothing was started, so nothing is lost
STOPPED = "llp: stopped by {}; nothing was started\n"


def main(argv: list[str] | None = None) -> int:
    """Run the ``llp`` command (``argv``: its arguments, default ``sys.argv[1:]``); exit status 130
    and one line if it is stopped before it has begun."""
    try:
        with taken_as_interrupts():            # the command takes them so again as it begins
            from llpmodel.coupling.cli import main as command

            return command(argv)
    except KeyboardInterrupt as stop:   # the command catches every stop once begun: this one came before
        sys.stderr.write(STOPPED.format(str(stop) or "SIGINT"))
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
