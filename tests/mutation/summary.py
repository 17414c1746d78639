"""Per-module summary of a mutmut campaign (`make mutants`): reads `mutmut results --all true`.

Score = (killed + timeout) / (all - equivalent), where EQUIVALENT lists the mutants TESTING.md
shows to be equivalent; "no tests" and "survived" count as not killed.
"""

from __future__ import annotations

import re
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

# the equivalent survivors, by mutmut name, with their reasons in TESTING.md
EQUIVALENT_FILE = Path(__file__).with_name("equivalent.txt")
STATUSES = ("killed", "survived", "timeout", "no tests", "suspicious", "segfault", "not checked")


def main() -> int:
    mutmut = Path(sys.executable).with_name("mutmut")
    out = subprocess.run([str(mutmut), "results", "--all", "true"], capture_output=True, text=True, check=True).stdout
    equivalent = set()
    if EQUIVALENT_FILE.exists():
        equivalent = {line.split("#")[0].strip() for line in EQUIVALENT_FILE.read_text().splitlines()} - {""}
    counts: dict[str, Counter] = defaultdict(Counter)
    for line in out.splitlines():
        name, _, status = line.strip().rpartition(": ")
        if not name:
            continue
        module = re.split(r"\.x[_ǁ]", name, maxsplit=1)[0]
        counts[module]["equivalent" if status == "survived" and name in equivalent else status] += 1
    header = f"{'module':28} {'killed':>6} {'surv':>5} {'equiv':>5} {'tmout':>5} {'notest':>6} {'other':>5} {'score':>7}"
    print(header)
    total: Counter = Counter()
    for module in sorted(counts):
        c = counts[module]
        total.update(c)
        print(row(module, c))
    print(row("all", total))
    return 0


def row(module: str, c: Counter) -> str:
    detected = c["killed"] + c["timeout"]
    other = sum(v for k, v in c.items() if k not in ("killed", "survived", "equivalent", "timeout", "no tests"))
    judged = sum(c.values()) - c["equivalent"] - c["not checked"]
    score = f"{100 * detected / judged:6.1f}%" if judged else "     -"
    return (f"{module:28} {c['killed']:6} {c['survived']:5} {c['equivalent']:5} {c['timeout']:5} "
            f"{c['no tests']:6} {other:5} {score:>7}")


if __name__ == "__main__":
    sys.exit(main())
