"""SIGINT for the command line: installed first, before any heavy import, by cfgen/__main__.py.

The handler raises KeyboardInterrupt as Python's own does, and also records that a SIGINT
came. A build checks the record at its commit point (cfgen.output), so a SIGINT that some
library caught and dropped still stops it there, with the previous output left as it was.
This module imports nothing but `signal`: it must load in milliseconds.
"""

from __future__ import annotations

import signal

_seen = False


def _handler(signum: int, frame: object) -> None:
    global _seen
    _seen = True
    raise KeyboardInterrupt


def install() -> None:
    signal.signal(signal.SIGINT, _handler)


def record() -> None:
    """Note a SIGINT that was held off (cfgen.output holds SIGINT during the folder swap)."""
    global _seen
    _seen = True


def seen() -> bool:
    """True once a SIGINT has arrived (cleared only by a new process)."""
    return _seen
