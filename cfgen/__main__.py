"""`python -m cfgen` and the `cfgen` console command (pyproject: cfgen = "cfgen.__main__:main").

The SIGINT handler goes in before anything else is imported: cfgen.app.cli pulls in NumPy
and CasADi (a good part of a build's time), and a Ctrl-C during those imports must end
like any other, with exit status 130 and one line (cfgen.core.interrupt).

OpenBLAS is asked for one thread unless the environment says otherwise: cfgen's matrices are
tiny (nothing it writes depends on BLAS), and the threads OpenBLAS starts at NumPy's import
spin for about 0.1 s of CPU, which on a 2-core machine is time taken from the build itself.

`run` (the console command and `python -m cfgen`) ends the process without the interpreter's
teardown once cfgen is done and its output flushed: freeing CasADi's expression graphs and the
modules took about 60 ms of a 0.6 s `cfgen build` (every file cfgen writes is closed by then).
"""

import os
import signal
import sys

from cfgen.core import interrupt


def main(argv: list[str] | None = None) -> int:
    """The entry point: it takes over SIGINT for the rest of the process (from Python, use cfgen.app.cli.main)."""
    interrupt.install()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy's import (cfgen.app.cli)
    try:
        from cfgen.app.cli import main as cli_main  # a SIGINT meanwhile is recorded, not raised

        if interrupt.seen():
            print("cfgen: interrupted", file=sys.stderr)
            return 130
        interrupt.start()
        return cli_main(argv)
    finally:  # cfgen is done: a late SIGINT must not kill the interpreter on its way out
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def run() -> None:
    """The process entry: main(), then exit at once with its status (see the module docstring)."""
    code = main()  # argparse's SystemExit (--help, usage errors) takes the ordinary way out
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except OSError:  # a closed pipe: what was written is all the reader wanted
        pass
    os._exit(code)


if __name__ == "__main__":
    run()
