"""Table 1, its verdict rows, Figure 4 and the scan figure of the paper's toy example, regenerated
from a run's artifacts (and those of its companion set-ups).

Every sentence here is computed from the numbers it states: the verdicts come from
pipeline.stages.toy.evaluate.claim_verdicts (thresholds in pipeline.verdicts), never from text written
before the run.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap, TwoSlopeNorm  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402

from pipeline.paper import TABLE1, field_parameters  # noqa: E402
from pipeline.verdicts.table1 import BOTH, BOTH_MAGNITUDE, MAGNITUDE_RATIO, PAPER_RATIO, together_sentence  # noqa: E402
from pipeline.verdicts import HEADER, HOLDS, Verdict  # noqa: E402

FIELDS = ("khatib", "fajen")


@dataclass(frozen=True)
class Setup:
    """One toy set-up's Table 1: its run name, demonstration, metrics and verdict rows."""

    run: str
    setup: dict
    metrics: dict[str, float]
    verdicts: list[Verdict]
    n_samples: int

    @property
    def table(self) -> pd.DataFrame:
        return table1(self.metrics)

    def verdict(self, claim: str) -> str:
        return next(v.verdict for v in self.verdicts if v.claim == claim)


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


def table1_csv(setups: list[Setup]) -> str:
    """Table 1 of every set-up, one block of rows per set-up (column ``setup``: its run name)."""
    frames = [s.table.assign(setup=s.run) for s in setups]
    table = pd.concat(frames, ignore_index=True)
    return table[["setup", *table.columns[:-1]]].to_csv(index=False, float_format="%.6g")


def _demonstrated(setup: dict) -> str:
    """What was demonstrated, in words: the synthetic path, or LASA's or recorded demonstrations."""
    if "demos" not in setup:  # the synthetic toy
        return "a straight minimum-jerk path" if setup["bump"] == 0 else f"a minimum-jerk path with a {setup['bump']:g} m sine bump"
    count = setup["count"]
    if setup["demos"] == "lasa":
        what = (f"{count} LASA demonstrations of {setup['shape']} (scaled by {setup['scale']:.4g} m per mm and "
                f"{setup['time_scale']:.4g} in time)")
    else:
        what = f"{count} recorded demonstration{'s' * (count != 1)} ({setup['path']})"
    return f"the GMR mean of {what}" if count > 1 else what


def figure_title(setup: dict) -> str:
    """Figure 4's title: the toy example's, or what the demonstrations are."""
    if "demos" not in setup:
        return "Toy example: obstacle avoidance with two potential fields"
    what = f"LASA shape {setup['shape']}" if setup["demos"] == "lasa" else "recorded demonstrations"
    return f"{what}: obstacle avoidance with two potential fields"


def describe(setup: dict) -> str:
    """The demonstration and the obstacle in words, e.g. for a table's caption."""
    path = _demonstrated(setup)
    point = lambda p: "(" + ", ".join(f"{c:g}" for c in p) + ")"  # noqa: E731
    if "obstacle" in setup:
        where = f"obstacle at {point(setup['obstacle'])}"
        if "at" in setup:
            where = f"obstacle at {point(np.round(setup['obstacle'], 4) + 0.0)}, {setup['at']:g} of the way along the path" + (
                f" and {setup['offset']:g} m to its left" if setup["offset"] else "")
    else:
        def one(o: dict) -> str:
            at = point(o["position"]) if "position" in o else f"on a path of {len(o['path'])} waypoints"
            size = f", radius {o['radius']:g} m" if o.get("radius") else ""
            moving = f", moving at {point(o['velocity'])} m/s" if o.get("velocity") and any(o["velocity"]) else ""
            return at + size + moving
        where = f"{len(setup['obstacles'])} obstacle(s): " + "; ".join(one(o) for o in setup["obstacles"])
    if "safety_fraction" in setup:  # a fraction of the demonstrated path's size
        return (
            f"{path} from {point(np.round(setup['start'], 4) + 0.0)} to {point(np.round(setup['goal'], 4) + 0.0)} in "
            f"{setup['duration']:.4g} s; {where}, safety radius {setup['safety_radius']:.3g} m "
            f"({setup['safety_fraction']:g} of the path's size, {setup['size']:.3g} m)"
        )
    return (
        f"{path} from {point(setup['start'])} to {point(setup['goal'])} in {setup['duration']:g} s; "
        f"{where}, safety radius {setup['safety_radius']:g} m"
    )


def table_rows(table: pd.DataFrame) -> list[list[str]]:
    return [
        [row["metric"], *("n/a" if np.isnan(row[f]) else f"{row[f]:.4g}" for f in FIELDS), f"{row['paper_khatib']:g}", f"{row['paper_fajen']:g}"]
        for _, row in table.iterrows()
    ]


TABLE_HEADER = ["metric", "Khatib", "Fajen", "paper Khatib", "paper Fajen"]


def _md_table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in rows)]


def safety_sentence(s: Setup) -> str:
    """Which fields keep the safety radius, from the safety rows."""
    rows = [v for v in s.verdicts if v.statistic.startswith("min_obstacle_distance_")]
    parts = [
        f"{v.statistic.rsplit('_', 1)[1].capitalize()} passes {v.value:.3g} m from the obstacle "
        f"({'keeps' if v.verdict == HOLDS else 'does not keep'} the {v.threshold:.3g} m radius)"
        for v in rows
    ]
    return "; ".join(parts) + "." if parts else ""


def across_sentence(setups: list[Setup]) -> str:
    """Over all set-ups shown: where both claims hold together, and where at the paper's magnitudes."""
    both = [s.run for s in setups if s.verdict(BOTH) == HOLDS]
    mag = [s.run for s in setups if s.verdict(BOTH_MAGNITUDE) == HOLDS]
    n = len(setups)

    def where(names: list[str]) -> str:
        return f"{len(names)}" + (f" ({', '.join(names)})" if names else "")

    return (
        f"Of the {n} set-up{'s' if n != 1 else ''} shown, both claims hold together in {where(both)}, "
        f"and together at the paper's magnitudes in {where(mag)}."
    )


@dataclass(frozen=True)
class ScanCounts:
    """What the scan's grid shows, as counts of demonstrations."""

    total: int
    valid: int
    a: int
    b: int
    both: int
    both_magnitude: int
    both_safe: int
    best_a_where_both: float  # the largest ratio (a) among the cells where both hold (NaN if none)
    a_magnitude: int  # cells where (a) reaches the paper's magnitude
    best_b_where_a_magnitude: float  # the largest ratio (b) among them (NaN if none)

    def sentence(self, bumps: np.ndarray, durations: np.ndarray) -> str:
        grid = (
            f"Over the scan's {self.valid} demonstrations (bumps {bumps.min():g}-{bumps.max():g} m, "
            f"durations {durations.min():g}-{durations.max():g} s, every other setting as configured)"
        )
        if self.valid < self.total:
            grid += f", {self.total - self.valid} more having failed"
        text = (
            f"{grid}: (a) holds in {self.a}, (b) in {self.b}, both together in {self.both} "
            f"({self.both_safe} of them with both fields keeping the safety radius), and both at the "
            f"paper's magnitudes in {self.both_magnitude}."
        )
        if self.both:
            text += (
                f" Where both hold, ratio (a) is at most {self.best_a_where_both:.3g}; its magnitude needs "
                f">= {MAGNITUDE_RATIO['procrustes']:.3g} (the paper's {PAPER_RATIO['procrustes']:.3g})."
            )
        if self.a_magnitude:
            text += (
                f" Where (a) reaches its magnitude ({self.a_magnitude} demonstrations), ratio (b) is at most "
                f"{self.best_b_where_a_magnitude:.3g}; (b) needs > 1, and >= {MAGNITUDE_RATIO['rmse']:.3g} "
                f"for its magnitude."
            )
        return text


def scan_categories(ratio_a, ratio_b, valid):
    """Per cell: 0 neither claim, 1 (a) only, 2 (b) only, 3 both, 4 both at the paper's
    magnitudes, 5 invalid."""
    ok = np.asarray(valid, dtype=bool)
    a, b = (ratio_a > 1) & ok, (ratio_b > 1) & ok
    mag = a & b & (ratio_a >= MAGNITUDE_RATIO["procrustes"]) & (ratio_b >= MAGNITUDE_RATIO["rmse"])
    cat = np.where(a & b, 3, np.where(a, 1, np.where(b, 2, 0)))
    cat = np.where(mag, 4, cat)
    return np.where(ok, cat, 5)


def scan_counts(ratio_a, ratio_b, valid, safe) -> ScanCounts:
    cat = scan_categories(ratio_a, ratio_b, valid)
    both = np.isin(cat, (3, 4))
    a_mag = (cat != 5) & (ratio_a >= MAGNITUDE_RATIO["procrustes"])
    return ScanCounts(
        total=int(cat.size),
        valid=int((cat != 5).sum()),
        a=int(np.isin(cat, (1, 3, 4)).sum()),
        b=int(np.isin(cat, (2, 3, 4)).sum()),
        both=int(both.sum()),
        both_magnitude=int((cat == 4).sum()),
        both_safe=int((both & safe).sum()),
        best_a_where_both=float(ratio_a[both].max()) if both.any() else math.nan,
        a_magnitude=int(a_mag.sum()),
        best_b_where_a_magnitude=float(ratio_b[a_mag].max()) if a_mag.any() else math.nan,
    )


def setup_markdown(s: Setup) -> list[str]:
    return [
        f"## {s.run}: {describe(s.setup)}",
        "",
        *_md_table(TABLE_HEADER, table_rows(s.table)),
        "",
        *_md_table(HEADER, [v.row() for v in s.verdicts]),
        "",
        together_sentence(s.verdicts),
        "",
        safety_sentence(s),
    ]


def samples_note(n_samples: int) -> str:
    return (
        f"Both metrics compare {n_samples} time-indexed samples of each path with the demonstration. "
        "The Procrustes distance (20) is a root *sum* of squares over the normalised samples, so its "
        "size grows with the number of samples; the paper does not give its count, so only the two "
        "fields' ratio is compared with the paper's. A claim holds at the paper's magnitude when "
        "log(ratio) >= 0.5 log(paper's ratio) (pipeline.verdicts.MAGNITUDE)."
    )


def conclusion(setups: list[Setup], scan: ScanCounts | None) -> str:
    """Whether both claims can be had together at the paper's magnitudes, over the set-ups shown
    and the scan's demonstrations."""
    mag = sum(s.verdict(BOTH_MAGNITUDE) == HOLDS for s in setups)
    n = len(setups)
    shown = "the set-up shown" if n == 1 else f"the {n} set-ups shown"
    if mag == 0 and (scan is None or scan.both_magnitude == 0):
        nor = f", nor in any of the scan's {scan.valid} demonstrations" if scan else ""
        return f"On this model the two claims do not hold together at the paper's magnitudes in {'' if n == 1 else 'any of '}{shown}{nor}."
    also = f" and in {scan.both_magnitude} of the scan's {scan.valid} demonstrations" if scan else ""
    return f"On this model the two claims hold together at the paper's magnitudes in {mag} of {shown}{also}."


def table1_markdown(setups: list[Setup], scan_text: str | None = None, scan: ScanCounts | None = None) -> str:
    """Table 1 and its verdict rows for each set-up (this run's first), then what they show together."""
    lines = ["# Table 1: comparison of imitation metrics (toy example)", ""]
    for s in setups:
        lines += [*setup_markdown(s), ""]
    lines += ["## Together", "", across_sentence(setups)]
    if scan_text:
        lines += ["", scan_text]
    lines += ["", conclusion(setups, scan)]
    lines += ["", samples_note(setups[0].n_samples)]
    return "\n".join(lines) + "\n"


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around each value: midpoints, and the end cells mirrored."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        half = 0.5 * (abs(v[0]) or 1.0)
        return np.array([v[0] - half, v[0] + half])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


CATEGORIES = [
    ("neither claim", "0.92"),
    ("(a) only", "#9ecae1"),
    ("(b) only", "#fdae6b"),
    ("(a) and (b)", "#74c476"),
    ("(a) and (b) at the paper's magnitudes", "#006d2c"),
    ("failed", "black"),
]


def scan_figure(
    bumps: np.ndarray,
    durations: np.ndarray,
    ratio_a: np.ndarray,
    ratio_b: np.ndarray,
    valid: np.ndarray,
    safe: np.ndarray,
    shipped: tuple[float, float],
    dpi: int,
) -> bytes:
    """The two claims' ratios over bump x duration and where the claims hold, as PNG bytes.

    Parameters
    ----------
    bumps : ndarray, shape (B,), m
    durations : ndarray, shape (T,), s
    ratio_a, ratio_b, valid, safe : ndarray, shape (B, T)
        The claims' ratios; 1 where the cell was computed; True where both fields keep the radius.
    shipped : (bump, duration)
        This run's own demonstration, marked with a star.
    """
    xe, ye = _edges(durations), _edges(bumps)
    ok = np.asarray(valid, dtype=bool)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), dpi=dpi, sharey=True)
    panels = [
        (ratio_a, "procrustes", "(a) procrustes_khatib / procrustes_fajen"),
        (ratio_b, "rmse", "(b) rmse_fajen / rmse_khatib"),
    ]
    for ax, (ratio, key, title) in zip(axes, panels):
        logr = np.where(ok & (ratio > 0), np.log10(np.where(ratio > 0, ratio, 1.0)), np.nan)
        # The colours span ratios 1/10 to 10, about twice the paper's effect on a log scale; the
        # straight path through the obstacle (bump 0) lies far beyond and is clipped.
        mesh = ax.pcolormesh(xe, ye, logr, cmap="RdBu_r", norm=TwoSlopeNorm(0.0, -1.0, 1.0), shading="flat")
        fig.colorbar(mesh, ax=ax, label="log10 ratio (clipped to +-1)", extend="both")
        if len(bumps) > 1 and len(durations) > 1:
            levels = sorted({0.0, math.log10(MAGNITUDE_RATIO[key])})
            ax.contour(durations, bumps, logr, levels=levels, colors="k", linestyles=["-", "--"][: len(levels)], linewidths=1.0)
        ax.set_title(
            f"{title}\nsolid: 1; dashed: {MAGNITUDE_RATIO[key]:.3g}, the paper's magnitude", fontsize=9
        )
    cat = scan_categories(ratio_a, ratio_b, valid)
    cmap = ListedColormap([c for _, c in CATEGORIES])
    ax = axes[2]
    ax.pcolormesh(xe, ye, cat, cmap=cmap, norm=BoundaryNorm(np.arange(-0.5, 6.5), cmap.N), shading="flat")
    unsafe = ok & ~np.asarray(safe, dtype=bool)
    for i, j in zip(*np.nonzero(unsafe)):
        ax.add_patch(Rectangle((xe[j], ye[i]), xe[j + 1] - xe[j], ye[i + 1] - ye[i], fill=False, hatch="xx", edgecolor="0.2", lw=0))
    handles = [Patch(facecolor=c, edgecolor="0.4", label=name) for name, c in CATEGORIES if name != "failed" or (~ok).any()]
    if unsafe.any():
        handles.append(Patch(facecolor="none", edgecolor="0.2", hatch="xx", label="a field enters the safety radius"))
    ax.set_title("where the claims hold", fontsize=9)
    for a in axes:
        a.plot(*shipped[::-1], marker="*", color="gold", mec="k", ms=14, ls="none", label="this run's set-up")
        a.set_xlabel("demonstration duration (s)")
    handles.append(axes[2].lines[-1])
    axes[0].set_ylabel("demonstration bump (m)")
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return _png(fig)


def _draw_scene(ax, obstacles: list[tuple[np.ndarray, float]], safety: float, point) -> None:
    """Each obstacle's body (filled) and safety ring (dashed) at each of its instants."""
    for i, (centres, radius) in enumerate(obstacles):
        moving = centres.shape[0] > 1
        if moving:
            ax.plot(centres[:, 0], centres[:, 1], color="0.4", lw=0.8, ls="-.")
        for s, centre in enumerate(centres):
            fade = 0.25 + 0.75 * s / max(1, centres.shape[0] - 1) if moving else 1.0
            first = s == centres.shape[0] - 1
            what = f"obstacle {i} {'from ' + point(centres[0]) + ' to ' if moving else ''}{point(centre)}"
            ax.plot(*centre, "ko", ms=4 if radius else 7, alpha=fade, label=what + (f", r {radius:g} m" if radius else "") if first else None)
            if radius:
                ax.add_patch(plt.Circle(centre, radius, color="0.3", alpha=0.35 * fade, lw=0))
            ring = dict(label=f"safety radius {safety:.3g} m") if first and i == 0 else {}
            ax.add_patch(plt.Circle(centre, radius + safety, color="k", fill=False, ls="--", lw=0.8, alpha=fade, **ring))


def figure4(
    demo: np.ndarray,
    paths: dict[str, np.ndarray],
    obstacles: list[tuple[np.ndarray, float]],
    safety: float,
    dpi: int,
    fields: dict[str, dict] | None = None,
    demonstrations: np.ndarray | None = None,
    title: str = "Toy example: obstacle avoidance with two potential fields",
) -> bytes:
    """The demonstration, the avoidance paths, start, goal and the obstacles, as PNG bytes.

    Parameters
    ----------
    demo : ndarray, shape (K, 2)
        The DMP's demonstration: the one demonstration, or the GMR mean of ``demonstrations``.
    paths : dict of name -> ndarray, shape (K_r, 2)
    obstacles : list of (centres, radius)
        Each obstacle's centre at S instants, shape (S, 2) m (S = 1 when it stands still), and its
        radius, m. A moving one is drawn at every instant, fading from its start.
    fields : dict of field name -> its parameters (train_cdmp.fields), shown in the legend
    demonstrations : ndarray, shape (M, K, 2), optional
        Several demonstrations, drawn thin beside their GMR mean ``demo``.
    """
    fields = fields or {}

    def label(title: str, name: str) -> str:
        return f"{title} ({field_parameters(fields[name])})" if fields.get(name) else title

    styles = {
        "none": dict(color="0.5", ls=":", label="DMP without obstacle"),
        "khatib": dict(color="tab:red", ls="-", label=label("Khatib field", "khatib")),
        "fajen": dict(color="tab:green", ls="-", label=label("Fajen field", "fajen")),
    }
    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=dpi)
    if demonstrations is None:
        ax.plot(demo[:, 0], demo[:, 1], color="tab:blue", lw=2.5, label="demonstration")
    else:
        for m, recorded in enumerate(demonstrations):
            ax.plot(recorded[:, 0], recorded[:, 1], color="tab:blue", lw=0.8, alpha=0.45,
                    label=f"{len(demonstrations)} demonstrations" if m == 0 else None)
        ax.plot(demo[:, 0], demo[:, 1], color="tab:blue", lw=2.5, label="their GMR mean (the DMP's demonstration)")
    for name, path in paths.items():
        ax.plot(path[:, 0], path[:, 1], lw=1.8, **styles[name])

    def point(p) -> str:
        return "(" + ", ".join(f"{c:.4g}" for c in np.round(p, 9) + 0.0) + ")"

    ax.plot(*demo[0], marker="s", color="k", mfc="white", ms=8, ls="none", label=f"start {point(demo[0])}")
    ax.plot(*demo[-1], marker="D", color="k", ms=7, ls="none", label=f"goal {point(demo[-1])}")
    if len(obstacles) == 1 and obstacles[0][0].shape[0] == 1 and obstacles[0][1] == 0:  # the paper's point
        obstacle = obstacles[0][0][0]
        ax.plot(*obstacle, "ko", ms=7, label=f"obstacle {point(obstacle)}")
        ax.add_patch(plt.Circle(obstacle, safety, color="k", fill=False, ls="--", lw=0.8, label=f"safety radius {safety:.3g} m"))
    else:
        _draw_scene(ax, obstacles, safety, point)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.set_title(title)
    # below the axes, so that it covers no path whatever the set-up
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    return _png(fig)
