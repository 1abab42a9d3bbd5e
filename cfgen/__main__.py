"""`python -m cfgen` and the `cfgen` console command (pyproject: cfgen = "cfgen.__main__:main").

The SIGINT handler goes in before anything else is imported: cfgen.cli pulls in NumPy
and CasADi (a good part of a build's time), and a Ctrl-C during those imports must end
like any other, with exit status 130 and one line (cfgen.interrupt).
"""

import signal
import sys

from . import interrupt


def main(argv: list[str] | None = None) -> int:
    """The entry point: it takes over SIGINT for the rest of the process (from Python, use cfgen.cli.main)."""
    interrupt.install()
    try:
        from .cli import main as cli_main  # a SIGINT meanwhile is recorded, not raised

        if interrupt.seen():
            print("cfgen: interrupted", file=sys.stderr)
            return 130
        interrupt.start()
        return cli_main(argv)
    finally:  # cfgen is done: a late SIGINT must not kill the interpreter on its way out
        signal.signal(signal.SIGINT, signal.SIG_IGN)


if __name__ == "__main__":
    sys.exit(main())
