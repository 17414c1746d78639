"""Pieces of the lines lamic prints: a message made one printable line, and the user's own
config and overrides as they would type them again. Light: the CLI imports this at start."""

from __future__ import annotations

MAX_ERROR = 10_000  # characters of an error line (before the warnings appended to it): a backstop against a
# message quoting a huge input; a list of valid choices (the frames of a URDF) stays whole


def one_line(text: str, limit: int = MAX_ERROR) -> str:
    """A message as one printable line of at most ``limit`` characters: a line break or other
    unprintable character in it (a key or a value quoted from an input) is escaped."""
    text = "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def again(config, sets) -> str:
    """The user's own config and overrides as they would type them again, for a command lamic
    suggests: ``configs/x.yaml --set run.name=foo`` (each word quoted for a POSIX shell), so that
    the suggestion targets the same run. It goes where runner.execute puts its config file."""
    import shlex

    return " ".join([shlex.quote(str(config)), *(f"--set {shlex.quote(item)}" for item in sets or [])])
