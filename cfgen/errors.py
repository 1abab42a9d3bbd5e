"""The one exception type for user errors.

A `SpecError` is something the user can fix: a bad key, a malformed expression,
a parameter out of range. The CLI prints its message as one line on stderr and
exits with status 2; anything else escaping the CLI is a bug in cfgen.
"""


class SpecError(Exception):
    """A user error: `where` names the place (file, key), the message says what and why."""

    def __init__(self, where: str, message: str):
        self.where = where
        self.message = message
        super().__init__(f"{where}: {message}" if where else message)
