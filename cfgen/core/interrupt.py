"""SIGINT for the command line: installed first, before any heavy import, by cfgen/__main__.py.

Three phases, so that Ctrl-C always ends cfgen with one line and exit status 130, and a build
leaves either the previous output or the new one:
- while NumPy, SciPy and CasADi load, a SIGINT is only recorded (an exception raised inside an
  extension's initialisation can leave the interpreter to die by SIGINT at exit); cfgen stops
  as soon as the imports are done;
- then the handler raises KeyboardInterrupt, as Python's own does, and records it: a build
  checks the record at its commit point (cfgen.core.output), so a SIGINT that a library caught
  and dropped still stops it there;
- from the commit point on (the new folder is being put in place) a SIGINT is recorded and
  ignored: the build is done, cfgen finishes and exits 0.
A launcher may start cfgen with SIGINT blocked (`env --block-signal=INT cfgen ...`: nothing
before cfgen's first line can handle it, docs/output.md); `install` unblocks it once the handler
is in, and a SIGINT that waited meanwhile is recorded then.
This module imports nothing but `signal`: it must load in milliseconds.
"""

from __future__ import annotations

import signal

_seen = False
_raising = False
_installed = False


def _handler(signum: int, frame: object) -> None:
    global _seen
    _seen = True
    if _raising:
        raise KeyboardInterrupt


def install() -> None:
    """Take over SIGINT, recording only (unless SIGINT is ignored, e.g. in a background job), and
    unblock it (a launcher's block: one that came meanwhile is delivered, and recorded, now)."""
    global _installed, _raising
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, _handler)
        _installed, _raising = True, False
    signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])


def start() -> None:
    """From now on a SIGINT raises KeyboardInterrupt."""
    global _raising
    _raising = _installed


def commit() -> None:
    """The point of no return of a build: from now on a SIGINT is recorded and ignored."""
    global _raising
    _raising = False


def record() -> None:
    global _seen
    _seen = True


def seen() -> bool:
    """True once a SIGINT has arrived (never cleared)."""
    return _seen


def stop_requested() -> bool:
    """A SIGINT came to the command line (with cfgen's handler; from Python, KeyboardInterrupt is all)."""
    return _installed and _seen
