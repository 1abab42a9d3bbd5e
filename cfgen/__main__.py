"""`python -m cfgen` and the `cfgen` console command (pyproject: cfgen = "cfgen.__main__:main").

The SIGINT handler goes in before anything else is imported: cfgen.cli pulls in NumPy,
SciPy and CasADi (most of a build's time), and a Ctrl-C during those imports must end
like any other, with exit status 130 and one line.
"""

import sys

from . import interrupt


def main(argv: list[str] | None = None) -> int:
    interrupt.install()
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        print("cfgen: interrupted", file=sys.stderr)
        return 130
    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main())
