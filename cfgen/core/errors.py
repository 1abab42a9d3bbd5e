"""The exception types the CLI reports as such.

A `SpecError` is something the user can fix: a bad key, a malformed expression,
a parameter out of range, an output folder that is not cfgen's. The CLI prints its
message as one line on stderr and exits with status 2, as for `Missing` (a program or disk
space the environment lacks). `Interrupted` (SIGINT) exits
with 130. Anything else escaping a command is a bug in cfgen: exit status 1, one line
saying so (CFGEN_DEBUG=1 prints the traceback).
"""


WHERE_MAX = 240  # characters of a SpecError's `where` (a path and a key), and of its message
MESSAGE_MAX = 1000


def one_line(text: str, limit: int | None = None) -> str:
    """`text` with line breaks and other control characters escaped (\\n, \\x1b, \\u2028): one line;
    with `limit`, at most that long: a longer one keeps its head and its last quarter around '...'."""
    s = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))
    if limit is None or len(s) <= limit:
        return s
    tail = limit // 4
    return f"{s[:limit - tail - 3]}...{s[len(s) - tail:]}"


class SpecError(Exception):
    """A user error: `where` names the place (file, key), the message says what and why.

    Both are made one line here (every control character escaped) and bounded (WHERE_MAX,
    MESSAGE_MAX), whatever a caller puts in them, so a value echoed in a message can never span
    lines or fill a terminal (a 100 KB key).
    """

    def __init__(self, where: str, message: str):
        self.where = one_line(where, WHERE_MAX)
        self.message = one_line(message, MESSAGE_MAX)
        super().__init__(f"{self.where}: {self.message}" if self.where else self.message)


class Missing(Exception):
    """The environment lacks something cfgen needs (a program such as the C compiler): the
    command line reports it as a user error (one line, exit status 2), not as a bug."""


class Interrupted(KeyboardInterrupt):
    """SIGINT stopped cfgen; the message says what became of the output folder."""
