"""A seeded random sample of a mutmut campaign's mutants, for when the whole campaign does not fit.

    python tests/mutation/sample.py REGEX K SEED > sample.txt

draws K mutants (all of them if fewer) uniformly from every module whose name matches REGEX,
using `mutmut results --all true` from the mutants/ campaign in the working directory. Run the
ones still to judge (`mutmut run NAME ...` reruns every mutant it is given, killed or not, so give
it those not yet killed) and score them with `summary.py --only sample.txt`, which adds each
module's 95 % Wilson interval.
"""

from __future__ import annotations

import re
import sys
from collections import defaultdict

import numpy as np

from summary import campaign, module_of


def main(pattern: str, k: int, seed: int) -> int:
    rng = np.random.default_rng(seed)
    names: dict[str, list[str]] = defaultdict(list)
    for name in campaign():
        if re.search(pattern, module_of(name)):
            names[module_of(name)].append(name)
    for module in sorted(names):
        pool = sorted(names[module])
        chosen = pool if len(pool) <= k else [pool[i] for i in sorted(rng.choice(len(pool), k, replace=False))]
        print("\n".join(chosen))
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 4 or not (sys.argv[2].isdigit() and sys.argv[3].isdigit()):
        print("usage: python tests/mutation/sample.py REGEX K SEED  (K and SEED whole numbers)", file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3])))
