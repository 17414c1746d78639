"""Table 1 and Figure 4 of the paper's toy example, regenerated from a run's metrics."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipeline.report.paper import TABLE1  # noqa: E402

FIELDS = ("khatib", "fajen")


def table1(metrics: dict[str, float]) -> pd.DataFrame:
    """Rows rmse and procrustes; columns khatib, fajen, paper_khatib, paper_fajen (NaN if not run)."""
    rows = []
    for metric in ("rmse", "procrustes"):
        row = {"metric": metric}
        for field in FIELDS:
            row[field] = metrics.get(f"{metric}_{field}", np.nan)
        for field in FIELDS:
            row[f"paper_{field}"] = TABLE1[metric][field]
        rows.append(row)
    return pd.DataFrame(rows, columns=["metric", *FIELDS, *(f"paper_{f}" for f in FIELDS)])


def _claim(metric: str, better: str, worse: str, table: pd.DataFrame) -> str:
    row = table.set_index("metric").loc[metric]
    label = {"rmse": "RMSE", "procrustes": "the Procrustes distance"}[metric]
    b, w = row[better], row[worse]
    if np.isnan(b) or np.isnan(w):
        return "cannot be judged: this run did not reproduce with both fields."
    verdict = "holds" if b < w else "does not hold"
    return (
        f"{verdict} on this run: {label} is {b:.4g} for {better.capitalize()} and {w:.4g} for "
        f"{worse.capitalize()} (ratio {w / b:.3g}; the paper has {row['paper_' + better]:g} and "
        f"{row['paper_' + worse]:g})."
    )


def claims(table: pd.DataFrame, metrics: dict[str, float], safety: float) -> list[str]:
    """A sentence on each of the paper's two claims, and on how close each field came."""
    lines = [
        f"Claim (a), the Procrustes distance prefers Fajen, {_claim('procrustes', 'fajen', 'khatib', table)}",
        f"Claim (b), RMSE prefers Khatib (the paper's case that RMSE misjudges), {_claim('rmse', 'khatib', 'fajen', table)}",
    ]
    for field in FIELDS:
        key = f"min_obstacle_distance_{field}"
        if key in metrics:
            kept = "keeps" if metrics[key] >= safety else "does not keep"
            lines.append(
                f"{field.capitalize()} passes {metrics[key]:.3g} m from the obstacle and {kept} the safety radius of {safety:g} m."
            )
    return lines


def samples_note(n_samples: int) -> str:
    return (
        f"Both metrics compare {n_samples} time-indexed samples of each path with the demonstration. "
        "The Procrustes distance (20) is a root *sum* of squares over the normalised samples, so its "
        "size grows with the number of samples; the paper does not give its count, and only the "
        "ordering of the two fields is comparable with the paper's values."
    )


def table1_markdown(table: pd.DataFrame, metrics: dict[str, float], n_samples: int, safety: float) -> str:
    """Table 1 as Markdown, with a sentence on each of the paper's two claims."""
    lines = [
        "# Table 1: comparison of imitation metrics (toy example)",
        "",
        "| metric | Khatib | Fajen | paper Khatib | paper Fajen |",
        "|---|---|---|---|---|",
    ]
    for _, row in table.iterrows():
        cells = ["n/a" if np.isnan(row[f]) else f"{row[f]:.4g}" for f in FIELDS]
        lines.append(f"| {row['metric']} | {' | '.join(cells)} | {row['paper_khatib']:g} | {row['paper_fajen']:g} |")
    lines += ["", *(f"- {line}" for line in claims(table, metrics, safety)), "", samples_note(n_samples)]
    return "\n".join(lines) + "\n"


def figure4(
    demo: np.ndarray,
    paths: dict[str, np.ndarray],
    obstacle: np.ndarray,
    safety: float,
    dpi: int,
) -> bytes:
    """The demonstration, the avoidance paths and the obstacle, as PNG bytes.

    Parameters
    ----------
    demo : ndarray, shape (K, 2)
    paths : dict of name -> ndarray, shape (K_r, 2)
    obstacle : ndarray, shape (2,)
    """
    styles = {
        "none": dict(color="0.5", ls=":", label="DMP without obstacle"),
        "khatib": dict(color="tab:red", ls="-", label="Khatib field"),
        "fajen": dict(color="tab:green", ls="-", label="Fajen field"),
    }
    fig, ax = plt.subplots(figsize=(7, 4), dpi=dpi)
    ax.plot(demo[:, 0], demo[:, 1], color="tab:blue", lw=2.5, label="demonstration")
    for name, path in paths.items():
        ax.plot(path[:, 0], path[:, 1], lw=1.8, **styles[name])
    ax.plot(*obstacle, "ko", ms=7, label="obstacle")
    ax.add_patch(plt.Circle(obstacle, safety, color="k", fill=False, ls="--", lw=0.8, label="safety radius"))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Toy example: obstacle avoidance with two potential fields")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()
