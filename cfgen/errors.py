"""The exception types the CLI reports as such.

A `SpecError` is something the user can fix: a bad key, a malformed expression,
a parameter out of range, an output folder that is not cfgen's. The CLI prints its
message as one line on stderr and exits with status 2. `Interrupted` (SIGINT) exits
with 130. Anything else escaping a command is a bug in cfgen: exit status 1, one line
saying so (CFGEN_DEBUG=1 prints the traceback).
"""


class SpecError(Exception):
    """A user error: `where` names the place (file, key), the message says what and why."""

    def __init__(self, where: str, message: str):
        self.where = where
        self.message = message
        super().__init__(f"{where}: {message}" if where else message)


class Interrupted(KeyboardInterrupt):
    """SIGINT stopped cfgen; the message says what became of the output folder."""
