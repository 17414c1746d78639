"""The one exception type a user is meant to see.

A LamicError is a problem the user can fix: a bad config, a bad input file, a stage run out of
order. Its message names the file, the key or the sample and says what would be valid; the CLI
prints it as one line and exits with status 2. Any other exception is a bug and keeps its traceback.
"""


class LamicError(Exception):
    """A user-fixable error; ``str(err)`` is a complete one-line message."""


class StageOrderError(LamicError):
    """A stage's input artifact is missing, incomplete, of another schema or stale."""


class Interrupted(KeyboardInterrupt):
    """A Ctrl-C that a command caught and tidied after; ``str(err)`` says what it left, for the
    CLI's one line (``lamic: interrupted; <it>``)."""
