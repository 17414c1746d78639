"""Seed ranges, the one parser of `lamic sweep --seeds`, a sweep file's ``seeds:`` and `lamic
baseline --seeds`: "0-4" (both ends included: 0, 1, 2, 3, 4), "0,2,7", a mix ("3, 0-1"), or a
YAML list of integers.

The seeds are counted before they are listed: "0-100000000" is refused against the caller's bound
at the cost of a subtraction, not of a list of a hundred million integers."""

from __future__ import annotations

import re

from pipeline.config.limits import MAX_SEED
from pipeline.errors import LamicError

PART = re.compile(r"([0-9]{1,19})(?:-([0-9]{1,19}))?")  # ASCII digits; 19 digits hold every int64
EXPECTED = "expected seeds such as 0-4 or 0,2,7"


def parse(raw, where: str, *, most: int, least: int = 1) -> tuple[int, ...]:
    """The seeds ``raw`` names, in its order: a string of ranges and single seeds, or a list of
    integers. Refused, as one line starting with ``where`` and ``raw``: what is no seed (not a
    non-negative int64), a range that runs backwards, fewer than ``least`` or more than ``most``
    distinct seeds, a seed given twice."""
    if isinstance(raw, str):
        spans = _spans(raw, where)
    elif isinstance(raw, list) and all(type(s) is int for s in raw):  # bool is no seed
        spans = [(s, s) for s in raw]
    else:
        raise LamicError(f"{where} {raw!r}: {EXPECTED}, or a list of integers")
    if any(not 0 <= low <= MAX_SEED or not 0 <= high <= MAX_SEED for low, high in spans):
        raise LamicError(f"{where} {raw!r}: a seed is an integer from 0 to {MAX_SEED}")
    wrong_count = f"{where} {raw!r}: expected {least} to {most:,} distinct seeds"
    if not least <= sum(high - low + 1 for low, high in spans) <= most:  # counted, not listed
        raise LamicError(wrong_count)
    seeds = tuple(seed for low, high in spans for seed in range(low, high + 1))
    if len(set(seeds)) < len(seeds):
        twice = next(seed for k, seed in enumerate(seeds) if seed in seeds[:k])
        raise LamicError(f"{where} {raw!r}: seed {twice} is given twice")
    return seeds


def _spans(text: str, where: str) -> list[tuple[int, int]]:
    """'0-4, 7' -> [(0, 4), (7, 7)]: each part's first and last seed."""
    spans = []
    for part in text.split(","):
        match = PART.fullmatch(part.strip())
        if match is None:
            raise LamicError(f"{where} {text!r}: {EXPECTED}")
        low = int(match[1])
        high = int(match[2]) if match[2] is not None else low
        if high < low:
            raise LamicError(f"{where} {text!r}: the range {part.strip()} runs backwards; write it {high}-{low}")
        spans.append((low, high))
    return spans
