"""The paper's two claims on Table 1 (the toy example, §4.1) as verdict rows, and their wording.

(a) "the Procrustes distance prefers Fajen": procrustes_khatib / procrustes_fajen > 1;
(b) "RMSE prefers Khatib" (the paper's case that RMSE misjudges): rmse_fajen / rmse_khatib > 1.
Each also at the paper's magnitude (pipeline.verdicts.MAGNITUDE), both together, and each field's
safety. The toy's evaluate stage judges them and its report words them, from this one place.
"""

from __future__ import annotations

import math

from pipeline.paper import TABLE1
from pipeline.verdicts import HOLDS, MAGNITUDE, UNDECIDED, Verdict, judge

# The paper's two claims on Table 1, each as a ratio that exceeds 1 when the claim holds.
# (a) "the Procrustes distance prefers Fajen": procrustes_khatib / procrustes_fajen > 1;
# (b) "RMSE prefers Khatib" (the paper's case that RMSE misjudges): rmse_fajen / rmse_khatib > 1.
PAPER_RATIO = {
    "procrustes": TABLE1["procrustes"]["khatib"] / TABLE1["procrustes"]["fajen"],  # 3.33
    "rmse": TABLE1["rmse"]["fajen"] / TABLE1["rmse"]["khatib"],  # 1.11
}
# At the paper's magnitude: log(ratio) >= MAGNITUDE log(paper's ratio), i.e. ratio >= paper ** MAGNITUDE.
MAGNITUDE_RATIO = {key: value**MAGNITUDE for key, value in PAPER_RATIO.items()}
CLAIM = {
    "procrustes": ("(a) the Procrustes distance prefers Fajen", "procrustes_khatib / procrustes_fajen"),
    "rmse": ("(b) RMSE prefers Khatib", "rmse_fajen / rmse_khatib"),
}
BOTH = "(a) and (b) together"
BOTH_MAGNITUDE = "(a) and (b) together at the paper's magnitudes"


def ratio(numerator: float, denominator: float) -> float:
    """numerator / denominator; NaN unless both are finite and the denominator is positive."""
    if not (math.isfinite(numerator) and math.isfinite(denominator)) or denominator <= 0:
        return float("nan")
    return numerator / denominator


def claim_ratios(metrics: dict[str, float]) -> dict[str, float]:
    """The two claims' ratios (NaN where a field was not run)."""
    get = lambda key: float(metrics.get(key, float("nan")))  # noqa: E731
    return {
        "procrustes": ratio(get("procrustes_khatib"), get("procrustes_fajen")),
        "rmse": ratio(get("rmse_fajen"), get("rmse_khatib")),
    }


def effect_share(value: float, key: str) -> float:
    """log(ratio) / log(paper's ratio): 1 at the paper's effect, 0 at no effect."""
    if not math.isfinite(value) or value <= 0:
        return float("nan")
    return math.log(value) / math.log(PAPER_RATIO[key])


def claim_verdicts(metrics: dict[str, float], safety: float, n_samples: int, n_steps: dict[str, int]) -> list[Verdict]:
    """Table 1's claims on one run, as verdict rows.

    Parameters
    ----------
    metrics : dict
        rmse_<field>, procrustes_<field>, min_obstacle_distance_<field> for khatib and fajen.
    safety : float
        The safety radius, m.
    n_samples : int
        The number of samples both metrics compare.
    n_steps : dict
        Field -> the number of integration samples its minimum distance is taken over.

    Returns
    -------
    list of Verdict
        Per claim (procrustes, rmse): the claim, and the claim at the paper's magnitude; then both
        claims together (the smaller ratio > 1), both at the paper's magnitudes (the smaller
        effect share >= MAGNITUDE); then each field's safety.
    """
    ratios = claim_ratios(metrics)
    rows = []
    for key in ("procrustes", "rmse"):
        claim, statistic = CLAIM[key]
        rows.append(judge(claim, statistic, ratios[key], ">", 1.0, n_samples))
        rows.append(judge(f"{claim}, at the paper's magnitude", statistic, ratios[key], ">=", MAGNITUDE_RATIO[key], n_samples))
    values = list(ratios.values())
    smaller = min(values) if all(math.isfinite(v) for v in values) else float("nan")
    rows.append(judge(BOTH, "the smaller of the two ratios", smaller, ">", 1.0, n_samples))
    shares = [effect_share(ratios[key], key) for key in ("procrustes", "rmse")]
    least = min(shares) if all(math.isfinite(s) for s in shares) else float("nan")
    rows.append(
        judge(BOTH_MAGNITUDE, "the smaller of log(ratio) / log(paper's ratio)", least, ">=", MAGNITUDE, n_samples)
    )
    for field in ("khatib", "fajen"):
        value = float(metrics.get(f"min_obstacle_distance_{field}", float("nan")))
        rows.append(
            judge(
                f"the {field.capitalize()} path keeps the safety radius",
                f"min_obstacle_distance_{field}",
                value,
                ">=",
                safety,
                n_steps.get(field, 0),
                unit="m",
            )
        )
    return rows


def together_sentence(rows: list[Verdict]) -> str:
    """Whether both claims hold together, and at the paper's magnitudes, in words from ``rows``."""
    by = {r.claim: r for r in rows}
    a, b = by[CLAIM["procrustes"][0]], by[CLAIM["rmse"][0]]
    am, bm = by[f"{a.claim}, at the paper's magnitude"], by[f"{b.claim}, at the paper's magnitude"]
    both, mag = by[BOTH], by[BOTH_MAGNITUDE]

    def shown(r: Verdict) -> str:
        return f"{r.value:.3g}"

    numbers = (
        f"ratio (a) {shown(a)} (the paper's {PAPER_RATIO['procrustes']:.3g}; its magnitude needs "
        f">= {MAGNITUDE_RATIO['procrustes']:.3g}), ratio (b) {shown(b)} (the paper's "
        f"{PAPER_RATIO['rmse']:.3g}; its magnitude needs >= {MAGNITUDE_RATIO['rmse']:.3g})"
    )
    if UNDECIDED in (both.verdict, mag.verdict):
        return f"Whether both claims hold together cannot be judged on this set-up: {numbers}."
    if both.verdict != HOLDS:
        failing = [name for name, r in (("(a)", a), ("(b)", b)) if r.verdict != HOLDS]
        return f"The two claims do not hold together on this set-up: {' and '.join(failing)} {'fails' if len(failing) == 1 else 'fail'}; {numbers}."
    if mag.verdict == HOLDS:
        return f"Both claims hold together on this set-up, and both at the paper's magnitudes: {numbers}."
    short = [name for name, r in (("(a)", am), ("(b)", bm)) if r.verdict != HOLDS]
    return (
        f"Both claims hold together on this set-up, but not at the paper's magnitudes: "
        f"{' and '.join(short)} {'falls' if len(short) == 1 else 'fall'} short; {numbers}."
    )
