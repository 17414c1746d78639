"""Per-module summary of a mutmut campaign (`make mutants`): reads `mutmut results --all true`.

Score = (killed + timeout) / (all - equivalent), where EQUIVALENT lists the mutants TESTING.md
shows to be equivalent; "no tests" and "survived" count as not killed.

`summary.py --only FILE` scores only the mutants FILE names (a sample drawn by sample.py) and adds
each module's 95 % Wilson interval for the score of the whole module.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

# the equivalent survivors, by mutmut name, with their reasons in TESTING.md
EQUIVALENT_FILE = Path(__file__).with_name("equivalent.txt")
STATUSES = ("killed", "survived", "timeout", "no tests", "suspicious", "segfault", "not checked")


def campaign() -> dict[str, str]:
    """Every mutant of the campaign in the working directory: mutmut name -> status."""
    mutmut = Path(sys.executable).with_name("mutmut")
    out = subprocess.run([str(mutmut), "results", "--all", "true"], capture_output=True, text=True, check=True).stdout
    pairs = (line.strip().rpartition(": ") for line in out.splitlines())
    return {name: status for name, _, status in pairs if name}


def module_of(name: str) -> str:
    return re.split(r"\.x[_ǁ]", name, maxsplit=1)[0]


def main(argv: list[str]) -> int:
    statuses = campaign()
    sampled = len(argv) == 2 and argv[0] == "--only"
    if sampled:
        only = set(Path(argv[1]).read_text().split())
        statuses = {name: status for name, status in statuses.items() if name in only}
    equivalent = set()
    if EQUIVALENT_FILE.exists():
        equivalent = {line.split("#")[0].strip() for line in EQUIVALENT_FILE.read_text().splitlines()} - {""}
    counts: dict[str, Counter] = defaultdict(Counter)
    for name, status in statuses.items():
        counts[module_of(name)]["equivalent" if status == "survived" and name in equivalent else status] += 1
    header = f"{'module':28} {'killed':>6} {'surv':>5} {'equiv':>5} {'tmout':>5} {'notest':>6} {'other':>5} {'score':>7}"
    print(header + ("  95 % interval" if sampled else ""))
    total: Counter = Counter()
    for module in sorted(counts):
        c = counts[module]
        total.update(c)
        print(row(module, c, sampled))
    print(row("all", total, sampled))
    return 0


def row(module: str, c: Counter, interval: bool = False) -> str:
    detected = c["killed"] + c["timeout"]
    other = sum(v for k, v in c.items() if k not in ("killed", "survived", "equivalent", "timeout", "no tests"))
    judged = sum(c.values()) - c["equivalent"] - c["not checked"]
    score = f"{100 * detected / judged:6.1f}%" if judged else "     -"
    text = (f"{module:28} {c['killed']:6} {c['survived']:5} {c['equivalent']:5} {c['timeout']:5} "
            f"{c['no tests']:6} {other:5} {score:>7}")
    if interval and judged:
        low, high = wilson(detected, judged)
        text += f"  {100 * low:5.1f}-{100 * high:5.1f}%"
    return text


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a proportion k/n (95 % for z = 1.96)."""
    p, z2 = k / n, z * z
    centre, half = (p + z2 / (2 * n)) / (1 + z2 / n), z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
