"""Table 1's claims over the LASA handwriting benchmark (issue 25): the per-run rows of the toy's
evaluate (pipeline.verdicts.table1), counted over a sweep's shape x obstacle-position cases.

A sweep is over LASA shapes when its summary table (pipeline.experiments.summary.table) has the
swept column ``demos.shape``. Each case is one variant that ran; a case where a claim is undecided
(NaN in its ``holds:`` column) is left out of that claim's share, so each row says its own n.

The shares are statistics of the benchmark, not claims the paper makes about it: the paper judges
Table 1 on one toy path. They are judged all the same, against one threshold fixed here before the
sweep ran, so that "holds over the benchmark" means one thing: a claim holds over the shapes when
it holds in at least 4 of 5 cases, SEED_SHARE, the majority by which a claim holds over seeds.
"""

from __future__ import annotations

import math

from pipeline.verdicts import SEED_SHARE, Verdict, judge
from pipeline.verdicts.table1 import BOTH, BOTH_MAGNITUDE, CLAIM

SHAPE, AT = "demos.shape", "obstacle.at"
MAGNITUDE = ", at the paper's magnitude"
A, B = CLAIM["procrustes"][0], CLAIM["rmse"][0]
SAFE_FIELDS = ("the Khatib path keeps the safety radius", "the Fajen path keeps the safety radius")
SAFE = "both fields keep the safety radius"
# Each row: its claim, and the evaluate verdicts (summary columns "holds: <claim>") that must all
# hold in a case for it to count.
CLAIMS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (A, (A,)),
    (B, (B,)),
    (A + MAGNITUDE, (A + MAGNITUDE,)),
    (B + MAGNITUDE, (B + MAGNITUDE,)),
    (BOTH, (BOTH,)),
    (BOTH_MAGNITUDE, (BOTH_MAGNITUDE,)),
    (SAFE, SAFE_FIELDS),
)
# A claim holds over the sweep when it holds in at least 80 % of the shape x position cases: the
# 4-in-5 majority of SEED_SHARE, as the scene sweeps take it.
SHARE = SEED_SHARE
# The per-shape table's columns: a short heading per claim of CLAIMS.
SHORT = {A: "(a)", B: "(b)", A + MAGNITUDE: "(a) at the paper's magnitude", B + MAGNITUDE: "(b) at the paper's magnitude",
         BOTH: "(a) and (b)", BOTH_MAGNITUDE: "(a) and (b) at the paper's magnitudes", SAFE: "both keep r"}


def is_lasa(frame) -> bool:
    """Whether the summary table is of a sweep over LASA shapes."""
    return SHAPE in frame.columns


def case_values(frame, claim: str):
    """Per variant that ran, 1.0 where ``claim`` (a name of CLAIMS) holds, 0.0 where it fails, NaN
    where it is undecided or a column it needs is missing (a Series over the ran rows)."""
    import pandas as pd

    ok = frame[frame["status"] == "ok"]
    columns = [f"holds: {c}" for c in dict(CLAIMS)[claim]]
    if not all(c in frame.columns for c in columns):
        return pd.Series(math.nan, index=ok.index, dtype=float)
    return ok[columns].astype(float).min(axis=1, skipna=False)  # NaN where any is


def rows(frame) -> list[Verdict]:
    """The benchmark's rows, one per claim of CLAIMS: the share of the shape x position cases
    where it holds, against SHARE; [] for a sweep that is not over LASA shapes."""
    if not is_lasa(frame):
        return []
    out = []
    for claim, _ in CLAIMS:
        values = case_values(frame, claim).dropna()
        share = float(values.mean()) if len(values) else math.nan
        out.append(judge(claim, f"share of the shape x position cases where it holds (n = {len(values)})", share, ">=", SHARE,
                         len(values)))
    return out


def counts(frame) -> dict[str, int]:
    """The cases behind ``rows``: the variants, those that ran and the shapes among them, and how
    (a) and (b) fall together over the cases where both are decided (``combinations``); {} if not
    over LASA shapes."""
    if not is_lasa(frame):
        return {}
    ok = frame[frame["status"] == "ok"]
    out = {"variants": len(frame), "ran": len(ok), "not_ran": len(frame) - len(ok), "shapes": int(ok[SHAPE].nunique())}
    return out | combinations(case_values(frame, A), case_values(frame, B))


def combinations(a, b) -> dict[str, int]:
    """Over the cases where (a) and (b) are both decided (Series of 1.0 / 0.0 / NaN): in how many
    both hold, (a) without (b), (b) without (a), neither."""
    decided = a.notna() & b.notna()
    a, b = a[decided] == 1, b[decided] == 1
    return {"a_and_b": int((a & b).sum()), "a_only": int((a & ~b).sum()), "b_only": int((~a & b).sum()),
            "neither": int((~a & ~b).sum())}


def per_shape(frame) -> list[dict]:
    """Per shape (in the table's order): ``shape``, ``positions`` (its cases that ran), per claim
    of CLAIMS the number of them where it holds and the number decided (``holding``: claim ->
    (holding, decided)), and how (a) and (b) fall together in them (``combinations``)."""
    if not is_lasa(frame):
        return []
    ok = frame[frame["status"] == "ok"]
    values = {claim: case_values(frame, claim) for claim, _ in CLAIMS}
    out = []
    for shape in dict.fromkeys(ok[SHAPE]):
        mine = ok[SHAPE] == shape
        holding = {claim: (int((v[mine] == 1).sum()), int(v[mine].notna().sum())) for claim, v in values.items()}
        out.append({"shape": shape, "positions": int(mine.sum()), "holding": holding,
                    "combinations": combinations(values[A][mine], values[B][mine])})
    return out


def per_position(frame) -> list[dict]:
    """Per obstacle position (``obstacle.at``, ascending): ``at``, ``cases`` (those that ran) and
    ``holding`` as per_shape's; [] for a sweep that does not sweep it."""
    if not is_lasa(frame) or AT not in frame.columns:
        return []
    ok = frame[frame["status"] == "ok"]
    values = {claim: case_values(frame, claim) for claim, _ in CLAIMS}
    out = []
    for at in sorted(ok[AT].dropna().unique()):
        mine = ok[AT] == at
        out.append({"at": float(at), "cases": int(mine.sum()),
                    "holding": {claim: (int((v[mine] == 1).sum()), int(v[mine].notna().sum())) for claim, v in values.items()}})
    return out


def split(shapes: list[dict], claim: str) -> dict[str, list[str]]:
    """The shapes where ``claim`` holds at every decided position (``all``), at none (``none``),
    and at some but not all (``some``: there the verdict depends on where the obstacle stands)."""
    out: dict[str, list[str]] = {"all": [], "some": [], "none": []}
    for entry in shapes:
        holding, decided = entry["holding"][claim]
        if decided:
            out["all" if holding == decided else "none" if holding == 0 else "some"].append(entry["shape"])
    return out


def apart(shapes: list[dict], which: str) -> list[str]:
    """The shapes with a position where the two claims part: ``which`` "a_only" ((a) holds, (b)
    fails) or "b_only" ((b) holds, (a) fails)."""
    return [entry["shape"] for entry in shapes if entry["combinations"][which]]


def to_json(frame) -> dict:
    """rows, counts and per_shape as JSON (reports/<sweep>/verdicts.json)."""
    return {
        "verdicts": [v.to_json() for v in rows(frame)],
        "counts": counts(frame),
        "threshold": {"share": SHARE, "why": "a claim holds over the shapes in at least 4 of 5 cases (SEED_SHARE)"},
        "shapes": [{"shape": e["shape"], "positions": e["positions"],
                    "holding": {claim: {"holds": h, "decided": d} for claim, (h, d) in e["holding"].items()},
                    "combinations": e["combinations"]} for e in per_shape(frame)],
        "positions": [{"at": e["at"], "cases": e["cases"],
                       "holding": {claim: {"holds": h, "decided": d} for claim, (h, d) in e["holding"].items()}}
                      for e in per_position(frame)],
    }
