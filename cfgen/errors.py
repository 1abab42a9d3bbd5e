"""The exception types the CLI reports as such.

A `SpecError` is something the user can fix: a bad key, a malformed expression,
a parameter out of range, an output folder that is not cfgen's. The CLI prints its
message as one line on stderr and exits with status 2. `Interrupted` (SIGINT) exits
with 130. Anything else escaping a command is a bug in cfgen: exit status 1, one line
saying so (CFGEN_DEBUG=1 prints the traceback).
"""


def one_line(text: str) -> str:
    """`text` with line breaks and other control characters escaped (\\n, \\x1b, \\u2028): one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


class SpecError(Exception):
    """A user error: `where` names the place (file, key), the message says what and why.

    Both are made one line here (every control character escaped), whatever a
    caller puts in them, so a value echoed in a message can never span lines.
    """

    def __init__(self, where: str, message: str):
        self.where = one_line(where)
        self.message = one_line(message)
        super().__init__(f"{self.where}: {self.message}" if self.where else self.message)


class Interrupted(KeyboardInterrupt):
    """SIGINT stopped cfgen; the message says what became of the output folder."""
