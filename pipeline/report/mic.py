"""Figures of minimal intervention control: the impedance and the push experiment of one reading,
and the verdict statistics against R for both readings. Each function returns PNG bytes."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline import verdicts  # noqa: E402
from pipeline.report.drawing import png, tight_layout  # noqa: E402

NEGATIVE_DIAGONAL = (
    "A diagonal entry of −K_q or −K_q̇ can be negative in a stable loop: the blocks are not symmetric, and a joint's own "
    "gain can be outweighed by its coupling to other joints and velocities; the band, λ of the symmetric part, says "
    "whether the gain resists every displacement."
)
READING_STYLE = {"full": dict(color="tab:purple", marker="s"), "position": dict(color="tab:green", marker="o")}


def _impedance_panel(ax, t, diagonal, eigenvalues, names, symbol: str, unit: str) -> None:
    for j in range(diagonal.shape[1]):
        ax.plot(t, diagonal[:, j], lw=1.0, label=names[j])
    ax.fill_between(t, eigenvalues[:, 0], eigenvalues[:, -1], color="0.5", alpha=0.25, lw=0,
                    label=f"λ of sym({symbol}): min … max")
    ax.plot(t, eigenvalues[:, 0], color="k", lw=0.8, ls=":")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{symbol} ({unit})")
    ax.grid(alpha=0.3, which="both")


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
    """One reading's impedance over time, its closed loop's spectral radius and its push experiment.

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
        ``share``, ``ratio``, ``spearman`` (floats), the direction and time statistics.
    r_ratio : float
        R / (median(Q) dt^2).
    names : list of str
        Joint names.
    """
    fig, axes = plt.subplots(2, 2, figsize=(13, 8), dpi=dpi)
    (ax_k, ax_d), (ax_rho, ax_push) = axes
    _impedance_panel(ax_k, t, stiffness, stiffness_eigenvalues, names, "−K_q", "1/s²")
    ax_k.set_title("stiffness: diagonal per joint, band of eigenvalues")
    twin = ax_k.twinx()
    twin.plot(t, variance, color="k", ls="--", lw=1.1, label="tr Σ_qq")
    twin.set_yscale("log")
    twin.set_ylabel("tr Σ_qq (rad²)")
    handles, labels = ax_k.get_legend_handles_labels()
    extra = twin.get_legend_handles_labels()
    ax_k.legend(handles + extra[0], labels + extra[1], fontsize=7, ncol=2, loc="lower left")
    _impedance_panel(ax_d, t, damping, damping_eigenvalues, names, "−K_q̇", "1/s")
    ax_d.set_title("damping: diagonal per joint, band of eigenvalues")

    above = spectral_radius > 1.0 + 1e-9
    ax_rho.plot(t, spectral_radius, color="tab:blue", lw=1.2, label="ρ(A + B K_t)")
    ax_rho.scatter(t[above], spectral_radius[above], color="tab:red", s=8, zorder=3, label=f"above 1: {int(above.sum())} of {t.shape[0]} steps")
    ax_rho.axhline(1.0, color="k", ls="--", lw=0.9)
    ax_rho.set_xlabel("t (s)")
    ax_rho.set_ylabel("spectral radius ρ")
    ax_rho.set_title(f"closed loop per step: max ρ = {spectral_radius.max():.4f}")
    ax_rho.legend(fontsize=8)
    ax_rho.grid(alpha=0.3)

    ax_push.scatter(pushes["variance_high"], pushes["deviation_high"], color="tab:red", s=18, label="along the largest-variance eigenvector")
    ax_push.scatter(pushes["variance_low"], pushes["deviation_low"], color="tab:blue", s=18, label="along the smallest-variance eigenvector")
    ax_push.set_xscale("log")
    ax_push.set_yscale("log")
    ax_push.set_xlabel("variance along the push, vᵀ Σ_qq v (rad²)")
    ax_push.set_ylabel("mean deviation |δq| over the window (rad)")
    ax_push.set_title(
        f"pushes: high > low at {pushes['share']:.0%} of instants, median ratio {pushes['ratio']:.3g}, "
        f"Spearman ρ {pushes['spearman']:+.2f}",
        fontsize=9,
    )
    ax_push.legend(fontsize=8, loc="upper left")
    ax_push.grid(alpha=0.3, which="both")
    fig.suptitle(f"Minimal intervention control, {reading} reading: R / (median(Q)·Δt²) = {r_ratio:.2g}")
    fig.text(0.5, 0.01, NEGATIVE_DIAGONAL, ha="center", fontsize=8, wrap=True)
    tight_layout(fig, rect=(0, 0.04, 1, 0.97))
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
    out = {}
    readings = {}
    for reading in ("full", "position"):
        arr = {k: control.array(f"{reading}/{k}", (steps, n)) for k in ("stiffness", "stiffness_eigenvalues", "damping", "damping_eigenvalues")}
        pushes = {
            **pushes_shared,
            "deviation_high": control.array(f"{reading}/pushes/deviation_high", (None,)),
            "deviation_low": control.array(f"{reading}/pushes/deviation_low", (None,)),
            "share": float(control.attrs[f"{reading}_push_share"]),
            "ratio": float(control.attrs[f"{reading}_push_median_ratio"]),
            "spearman": float(control.attrs[f"{reading}_push_spearman"]),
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
