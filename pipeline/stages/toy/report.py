"""Stage report for the toy: Table 1 with its verdict rows (CSV and Markdown), Figure 4, the scan
figure and report.md / report.html, in reports/<run>/.

Beside this run's own Table 1 it shows that of every companion set-up (report.setups): the runner
hands each one's evaluate artifact in as ``inputs["companion:<run name>"]``.

With several demonstrations (LASA's, or a recording's) Figure 4 shows them all beside their GMR
mean, the DMP's demonstration; the obstacles and the safety radius are those train-cdmp resolved.
A scan that does not apply (stages.toy.scan) leaves its section out, with one sentence saying why.

runs/<run>/report.h5 records the table, the verdict rows and the sha256 of every file written,
so a report file edited or deleted afterwards makes the stage stale.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline import provenance
from pipeline.store import Artifact, Data
from pipeline.config import Config
from pipeline.errors import LamicError
from pipeline.report import document, toy
from pipeline.stages.base import COMPANION, StageResult
from pipeline.stages.shared.scene import resolved_scene
from pipeline.stages.toy.evaluate import reference_path
from pipeline.verdicts import HEADER, from_json



def read_setup(run: str, evaluated: Artifact) -> toy.Setup:
    """One set-up's Table 1 from its evaluate artifact (metrics.h5)."""
    if any(key not in evaluated.attrs for key in ("verdicts", "setup", "metric_names")):
        raise LamicError(f"{evaluated.path}: written before verdict rows existed; rerun its evaluate stage")
    names = json.loads(evaluated.attrs["metric_names"])
    metrics = {name: float(evaluated.array(f"metrics/{name}", ())) for name in names}
    return toy.Setup(
        run=run,
        setup=json.loads(evaluated.attrs["setup"]),
        metrics=metrics,
        verdicts=[from_json(v) for v in json.loads(evaluated.attrs["verdicts"])],
        n_samples=int(evaluated.array("grid", (None,)).shape[0]),
    )


def _scan(config: Config, scan: Artifact) -> tuple[toy.ScanCounts | None, str, bytes | None]:
    if not scan.attrs.get("applicable", True):  # LASA or recorded demonstrations: no grid to show
        return None, str(scan.attrs["reason"]), None
    bumps = scan.array("bumps", (None,))
    durations = scan.array("durations", (None,))
    shape = (bumps.shape[0], durations.shape[0])
    grid = lambda name: scan.array(name, shape)  # noqa: E731
    ratio_a, ratio_b, valid = grid("grids/ratio_procrustes"), grid("grids/ratio_rmse"), grid("valid")
    safety = config.safety_radius
    safe = np.ones(shape, dtype=bool)
    for field in toy.FIELDS:
        safe &= grid(f"grids/min_obstacle_distance_{field}") >= safety
    counts = toy.scan_counts(ratio_a, ratio_b, valid, safe)
    figure = toy.scan_figure(
        bumps, durations, ratio_a, ratio_b, valid, safe, (config.demos.bump, config.demos.duration), config.report.dpi
    )
    return counts, counts.sentence(bumps, durations), figure


def run(config: Config, inputs: dict[str, Artifact], rng: np.random.Generator, reports: Path) -> StageResult:
    demos, cdmp, evaluated = inputs["demos"], inputs["train-cdmp"], inputs["evaluate"]
    dim = config.robot.dim
    names = cdmp.attrs["rollouts"].split(",")
    own = read_setup(config.run.name, evaluated)
    companions = [read_setup(key[len(COMPANION):], art) for key, art in inputs.items() if key.startswith(COMPANION)]
    setups = [own, *companions]

    counts, scan_text, scan_png = _scan(config, inputs["scan"]) if "scan" in inputs else (None, None, None)
    t, demo = reference_path(config, demos, cdmp)
    every = demos.array("x", (None, demos.array("t", (None,)).shape[0], dim))
    recorded = every[:, :, :2] if every.shape[0] > 1 else None  # beside their GMR mean
    paths = {}
    for name in names:
        steps = cdmp.array(f"rollouts/{name}/t", (None,)).shape[0]
        paths[name] = cdmp.array(f"rollouts/{name}/x", (steps, dim))
    scene = resolved_scene(config, cdmp, dim=2)
    safety = scene.safety
    # a moving obstacle at six instants of the motion; a static one once
    centres = scene.tracks(np.linspace(t[0], t[-1], 6))[0]
    still = [bool((centres[:, m] == centres[0, m]).all()) for m in range(scene.size)]
    obstacles = [(centres[:1, m] if still[m] else centres[:, m], float(scene.radii[m])) for m in range(scene.size)]
    fields = cdmp.config.get("train_cdmp", {}).get("fields", {})
    figure = toy.figure4(demo[:, :2], {k: v[:, :2] for k, v in paths.items()}, obstacles, safety, config.report.dpi, fields,
                         demonstrations=recorded, title=toy.figure_title(own.setup))

    blocks = [
        ("h", f"lamic report: {config.run.name}", 1),
        *provenance.report_block(config, provenance.files_read(inputs)),
        ("p", f"Toy example (Duan et al. 2020, §4.1) from {config.source}."),
        ("p", f"{toy.across_sentence(setups)} {toy.conclusion(setups, counts)}"),
    ]
    for s in setups:
        blocks += [
            ("h", f"Table 1, {s.run}"),
            ("p", f"Set-up: {toy.describe(s.setup)}."),
            ("table", toy.TABLE_HEADER, toy.table_rows(s.table)),
            ("h", f"The paper's claims, {s.run}", 3),
            ("table", HEADER, [v.row() for v in s.verdicts]),
            ("p", toy.together_sentence(s.verdicts)),
            ("p", toy.safety_sentence(s)),
        ]
    blocks.append(("p", toy.samples_note(own.n_samples)))
    files = {
        "table1.csv": toy.table1_csv(setups).encode(),
        "table1.md": toy.table1_markdown(setups, scan_text, counts).encode(),
        "fig4_toy.png": figure,
    }
    if scan_png is None and scan_text:  # the scan does not apply: its section is this sentence
        blocks.append(("p", scan_text))
    if scan_png is not None:
        blocks += [
            ("h", "The claims over bump and duration"),
            ("p", scan_text),
            (
                "figure",
                "fig_scan.png",
                "The two claims' ratios over the demonstration's bump and duration (this run's obstacle and fields), "
                "and where the claims hold; the star is this run's set-up.",
                scan_png,
            ),
        ]
        files["fig_scan.png"] = scan_png
    blocks += [
        ("h", "Figure 4"),
        ("figure", "fig4_toy.png", "Figure 4: " + ("the demonstration" if recorded is None else
                                                     f"the {recorded.shape[0]} demonstrations and their GMR mean") +
         ", both avoidance paths, start, goal and the obstacle.", figure),
    ]
    files["report.md"] = document.markdown(blocks).encode()
    files["report.html"] = document.html_page(f"lamic report: {config.run.name}", blocks).encode()
    units = {"rmse": "m", "procrustes": "1"}
    datasets = {
        f"table1/{s.run}/{key}": Data(np.float64(value), units[key.split("_")[0]])
        for s in setups
        for key, value in s.metrics.items()
        if key.split("_")[0] in units
    }
    verdicts = {s.run: [v.to_json() for v in s.verdicts] for s in setups}
    return StageResult(
        datasets=datasets,
        attrs={"verdicts": json.dumps(verdicts, sort_keys=True), "setups": ",".join(s.run for s in setups)},
        files=files,
        summary=toy.conclusion(setups, counts),
    )
