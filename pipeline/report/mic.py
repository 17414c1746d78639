"""Figures of minimal intervention control: the impedance and the push experiment of one reading,
and the verdict statistics against R for both readings. Each function returns PNG bytes."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline import verdicts  # noqa: E402
from pipeline.report.drawing import png, tight_layout  # noqa: E402
from pipeline.report.learning import PlainLog  # noqa: E402

NEGATIVE_DIAGONAL = (
    "Why a diagonal entry can be negative: the LQT feedback gain K_q is not symmetric, so a negative entry is coupling "
    "between joints, not instability; the eigenvalues of its symmetric part (right) say whether it is a spring (all > 0)."
)
READING_STYLE = {"full": dict(color="tab:purple", marker="s"), "position": dict(color="tab:green", marker="o")}
OPERATORS = {">=": "≥", "<=": "≤", ">": ">", "<": "<", "==": "="}


def _impedance_scale(ax, *values: np.ndarray) -> None:
    """Symmetric log, with the zero line, where the values change sign; log where they are
    positive and span more than a decade; else linear, so that a narrow band is not flattened."""
    every = np.concatenate([np.ravel(v) for v in values])
    if every.min() <= 0:
        ax.set_yscale("symlog", linthresh=1.0)
        ax.axhline(0.0, color="k", lw=0.6)
    elif every.max() > 10 * every.min():
        ax.set_yscale("log")
    else:
        return
    ax.yaxis.set_major_formatter(PlainLog())
    ax.yaxis.set_minor_formatter(PlainLog(labelOnlyBase=False))


def _diagonal_panel(ax, t, diagonal, names, symbol: str, unit: str, what: str) -> None:
    for j in range(diagonal.shape[1]):
        ax.plot(t, diagonal[:, j], lw=1.1, label=names[j])
    ax.set_ylabel(f"{symbol} ({unit})")
    ax.set_title(f"{what}: diagonal entries of {symbol} per joint ({int(np.sum(diagonal < 0))} of {diagonal.size} negative)", fontsize=9)


def _eigenvalue_panel(ax, t, eigenvalues, symbol: str, what: str) -> None:
    """Every eigenvalue of the symmetric part thin, the smallest (the one that decides) bold."""
    ax.plot(t, eigenvalues[:, 1:], color="0.55", lw=0.8)
    ax.plot(t, eigenvalues[:, 0], color="k", lw=1.8)
    soft = int(np.sum(eigenvalues[:, 0] <= 0))
    spring = "a spring at every step" if soft == 0 else f"no spring at {soft} of {t.shape[0]} steps"
    ax.set_title(f"{what}: eigenvalues λ of sym({symbol}) (bold: the smallest), {spring}", fontsize=9)


def _push_panel(ax, pushes: dict) -> None:
    """The pushes' deviations against the variance along them, with the verdict rows' statistics."""
    ax.scatter(pushes["variance_high"], pushes["deviation_high"], color="tab:red", s=18, label="along the largest-variance eigenvector")
    ax.scatter(pushes["variance_low"], pushes["deviation_low"], color="tab:blue", s=18, label="along the smallest-variance eigenvector")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("variance along the push, vᵀ Σ_qq v (rad²)")
    ax.set_ylabel("mean deviation |δq| over the window (rad)")
    ax.set_title("\n".join(f"{v.statistic}: {v.value:.3g} ({OPERATORS[v.op]} {v.threshold:g}) → {v.verdict}" for v in pushes["verdicts"]),
                 fontsize=8)
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3, which="both")


def _radius_panel(ax, t, spectral_radius) -> None:
    above = spectral_radius > verdicts.SPECTRAL_RADIUS
    ax.plot(t, spectral_radius, color="tab:blue", lw=1.2, label="ρ(A + B K_t)")
    ax.scatter(t[above], spectral_radius[above], color="tab:red", s=8, zorder=3, label=f"above 1: {int(above.sum())} of {t.shape[0]} steps")
    ax.axhline(1.0, color="k", ls="--", lw=0.9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("spectral radius ρ")
    ax.set_title(f"closed loop per step: max ρ = {spectral_radius.max():.4f} (stable: ≤ 1)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)


def gains_figure(
    t: np.ndarray,
    reading: str,
    stiffness: np.ndarray,
    stiffness_eigenvalues: np.ndarray,
    damping: np.ndarray,
    damping_eigenvalues: np.ndarray,
    spectral_radius: np.ndarray,
    variance: np.ndarray,
    pushes: dict,
    r_ratio: float,
    names: list[str],
    dpi: int,
) -> bytes:
    """One reading's impedance over time (stiffness and damping, each as its diagonal beside the
    eigenvalues of its symmetric part), its closed loop's spectral radius and its push experiment.

    Parameters
    ----------
    t : ndarray, shape (T,)
        s.
    reading : str
        "full" or "position", for the titles.
    stiffness, stiffness_eigenvalues : ndarray, shape (T, n)
        Diagonal of -K_q and eigenvalues of its symmetric part (ascending), 1/s^2.
    damping, damping_eigenvalues : ndarray, shape (T, n)
        The same for -K_qd, 1/s.
    spectral_radius : ndarray, shape (T,)
        Of A + B K_t, per step.
    variance : ndarray, shape (T,)
        Trace of Sigma_qq, rad^2.
    pushes : dict
        ``variance_high``, ``variance_low`` (P,) rad^2, the variance along each push;
        ``deviation_high``, ``deviation_low`` (P,) rad, mean deviation over the window;
        ``verdicts``: the reading's minimal-intervention rows (pipeline.verdicts.Verdict), whose
        statistics the panel prints.
    r_ratio : float
        R / (median(Q) dt^2).
    names : list of str
        Joint names.
    """
    fig, axes = plt.subplots(3, 2, figsize=(13, 11), dpi=dpi)
    impedances = (("stiffness", "−K_q", "1/s²", stiffness, stiffness_eigenvalues),
                  ("damping", "−K_q̇", "1/s", damping, damping_eigenvalues))
    for (ax_diagonal, ax_eigen), (what, symbol, unit, diagonal, eigenvalues) in zip(axes, impedances):
        ax_eigen.sharey(ax_diagonal)  # one scale per row: the two read against each other
        _diagonal_panel(ax_diagonal, t, diagonal, names, symbol, unit, what)
        _eigenvalue_panel(ax_eigen, t, eigenvalues, symbol, what)
        _impedance_scale(ax_diagonal, diagonal, eigenvalues)
        for ax in (ax_diagonal, ax_eigen):
            ax.set_xlabel("t (s)")
            ax.grid(alpha=0.3, which="both")
    # minimal intervention: the stiffness falls where the demonstrations vary
    twin = axes[0, 1].twinx()
    twin.plot(t, variance, color="tab:orange", ls="--", lw=1.2)
    twin.set_yscale("log")
    twin.set_ylabel("tr Σ_qq (rad², dashed orange)")
    _radius_panel(axes[2, 0], t, spectral_radius)
    _push_panel(axes[2, 1], pushes)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="upper center", bbox_to_anchor=(0.5, 0.965), ncol=len(names), fontsize=8, frameon=False)
    fig.suptitle(f"Minimal intervention control, {reading} reading: R / (median(Q)·Δt²) = {r_ratio:.2g}")
    fig.text(0.5, 0.01, NEGATIVE_DIAGONAL, ha="center", fontsize=8)
    tight_layout(fig, rect=(0, 0.025, 1, 0.945))
    return png(fig)


def sensitivity_figure(
    r: np.ndarray,
    readings: dict[str, dict],
    thresholds: dict[str, float],
    dpi: int,
) -> bytes:
    """The verdict statistics against R, both readings, with their thresholds.

    Parameters
    ----------
    r : ndarray, shape (S,)
        The values of R (times I).
    readings : dict of reading -> dict
        ``ratio``, ``share``, ``spearman``, ``spectral_radius`` (S,) and ``chosen`` (float, the
        reading's shipped R), ``scale`` (float, median(Q) dt^2, so R / scale is the R ratio).
    thresholds : dict
        ``ratio``, ``share``, ``spearman``, ``spectral_radius``: each statistic's threshold.
    """
    panels = [
        ("ratio", "median ratio of deviations, high / low", "≥"),
        ("share", "share of instants with high > low", "≥"),
        ("spearman", "Spearman ρ, deviation vs variance", "≥"),
        ("spectral_radius", "max spectral radius ρ(A + B K_t)", "≤"),
    ]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.2), dpi=dpi)
    for ax, (key, label, op) in zip(axes, panels):
        for reading, data in readings.items():
            style = READING_STYLE.get(reading, {})
            ax.plot(r, data[key], lw=1.2, label=f"{reading} (R/(median Q·Δt²) = R/{data['scale']:.3g})", **style)
            ax.axvline(data["chosen"], color=style.get("color", "k"), ls=":", lw=1.0)
        ax.axhline(thresholds[key], color="k", ls="--", lw=0.9, label="threshold")
        ax.set_xscale("log")
        ax.set_xlabel("R (control weight, times I)")
        ax.set_title(f"{label} ({op} {thresholds[key]:.3g})", fontsize=9)
        ax.grid(alpha=0.3, which="both")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles[:-1] + [plt.Line2D([], [], color="k", ls="--", lw=0.9)], labels[:-1] + ["threshold of the verdict"],
               loc="lower center", ncol=len(readings) + 1, fontsize=8)
    fig.suptitle("Sensitivity of the minimal-intervention statistics to R (dotted: each reading's shipped R)")
    tight_layout(fig, rect=(0, 0.07, 1, 1))
    return png(fig)


def figures_from_artifact(control, names: list[str], dpi: int) -> dict[str, bytes]:
    """gains_full.png, gains_position.png and mic_sensitivity.png from a control artifact (the
    ``Artifact`` of stage control)."""
    return {name: function(*args) for name, (function, args) in figure_calls(control, names, dpi).items()}


def figure_calls(control, names: list[str], dpi: int) -> dict[str, tuple]:
    """What figures_from_artifact draws, as calls (function, arguments) by file name: the arrays
    are read from the artifact here, the drawing is left to the caller (pipeline.report.parallel)."""
    t = control.array("t", (None,))
    steps, n = t.shape[0], len(names)
    variance = control.array("variance", (steps,))
    pushes_shared = {k: control.array(f"pushes/{k}", (None,)) for k in ("variance_high", "variance_low")}
    rows = [verdicts.from_json(row) for row in json.loads(control.attrs["verdicts"])]
    out = {}
    readings = {}
    for reading in ("full", "position"):
        arr = {k: control.array(f"{reading}/{k}", (steps, n)) for k in ("stiffness", "stiffness_eigenvalues", "damping", "damping_eigenvalues")}
        pushes = {
            **pushes_shared,
            "deviation_high": control.array(f"{reading}/pushes/deviation_high", (None,)),
            "deviation_low": control.array(f"{reading}/pushes/deviation_low", (None,)),
            "verdicts": [row for row in rows if row.claim.startswith(f"minimal intervention ({reading} reading)")],
        }
        out[f"gains_{reading}.png"] = (gains_figure, (
            t, reading, arr["stiffness"], arr["stiffness_eigenvalues"], arr["damping"], arr["damping_eigenvalues"],
            control.array(f"{reading}/spectral_radius", (steps,)), variance, pushes,
            float(control.attrs[f"{reading}_r_ratio"]), names, dpi,
        ))
        readings[reading] = {
            **{k: control.array(f"sensitivity/{reading}/{k}", (None,)) for k in ("ratio", "share", "spearman", "spectral_radius")},
            "chosen": float(control.attrs[f"{reading}_control_weight"]),
            "scale": float(control.attrs[f"{reading}_median_precision_dt2"]),
        }
    thresholds = {"ratio": verdicts.MIC_RATIO, "share": verdicts.MIC_SHARE, "spearman": verdicts.MIC_SPEARMAN, "spectral_radius": 1.0}
    out["mic_sensitivity.png"] = (sensitivity_figure, (control.array("sensitivity/R", (None,)), readings, thresholds, dpi))
    return out
