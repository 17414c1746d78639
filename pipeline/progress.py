"""Progress bars for long stages: shown on a terminal, silent otherwise or with --quiet."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")

# The CLI turns bars off for --quiet; they are also off whenever stderr is not a terminal.
enabled = True


def track(items: Iterable[T], total: int, description: str) -> Iterator[T]:
    """Iterate over ``items`` with a rich progress bar on stderr when one is wanted."""
    if not (enabled and sys.stderr.isatty()):
        yield from items
        return
    from rich.console import Console
    from rich.progress import Progress

    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(description, total=total)
        for item in items:
            yield item
            bar.advance(task)
