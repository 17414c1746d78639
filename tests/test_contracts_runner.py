"""Contracts of the runner (pipeline/experiments/runner.py and the modules whose names it gives:
freshness, locks, companions, inputs, imports): why a stage is fresh or not, the lock, what
execute() refuses, and how pipeline_run and status run and report for the commands.

Every test works on its own copy of one toy run made once per module through the runner's API
(companions off and a one-point scan, so it takes about two seconds).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

from pipeline import __version__, progress, store
from pipeline.experiments import pipeline_run, runner
from pipeline.experiments.status import lines as status_lines
from pipeline.store import TMP_MARK, Artifact, publish, write_artifact
from pipeline.config import load_config, section_dump
from pipeline.errors import LamicError, StageOrderError
from tests.conftest import wait_for
from pipeline.stages import ARM

REPO = Path(__file__).resolve().parents[1]
BASE = ["report.setups=[]", "scan.bumps=[0.05]", "scan.durations=[0.2]"]
ORDER = ["demos", "train-cdmp", "evaluate", "scan", "report"]
OUTPUT = {"demos": "demos.h5", "train-cdmp": "cdmp.h5", "evaluate": "metrics.h5", "scan": "scan.h5", "report": "report.h5"}


def config(root: Path, *more: str, name: str = "toy.yaml"):
    return load_config(root / "configs" / name, [*BASE, *more])


def run_stages(root: Path, cfg, names=None) -> None:
    paths = runner.Paths(root, cfg.run.name)
    with runner.locked(paths):
        for stage in runner.pipeline_for(cfg).values():
            if names is None or stage.name in names:
                runner.execute(stage, cfg, paths, cfg.source)


def states(root: Path, cfg) -> dict[str, tuple[str, str]]:
    return {name: (s.state, s.reason) for name, s in runner.statuses(cfg, runner.Paths(root, cfg.run.name)).items()}


FRESH = ("fresh", "")


@pytest.fixture(scope="module")
def done(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("toy_run")
    (root / "configs").mkdir()
    shutil.copy(REPO / "configs" / "toy.yaml", root / "configs" / "toy.yaml")
    run_stages(root, config(root))
    return root


@pytest.fixture
def work(done, tmp_path) -> Path:
    root = tmp_path / "w"
    shutil.copytree(done, root)
    return root


def run_file(root: Path, stage: str) -> Path:
    return root / "runs" / "toy" / OUTPUT[stage]


# --- fresh --------------------------------------------------------------------------------------


def test_after_a_run_every_stage_is_fresh_in_pipeline_order_with_its_content_hash(work):
    cfg = config(work)
    got = runner.statuses(cfg, runner.Paths(work, "toy"))
    assert list(got) == ORDER == list(runner.pipeline_for(cfg))  # the toy has no fit or fuse
    for name, status in got.items():
        assert (status.state, status.reason, status.fresh) == ("fresh", "", True)
        assert status.content == Artifact(run_file(work, name), name).attrs["content_sha256"]


def test_touch_comments_blank_lines_and_key_order_change_nothing(work):
    for path in [*(work / "runs" / "toy").glob("*.h5"), *(work / "reports" / "toy").iterdir()]:
        os.utime(path, (time.time() + 100, time.time() + 100))
    source = work / "configs" / "toy.yaml"
    sections = source.read_text().split("\n\n")
    source.write_text("# a new comment\n\n\n" + "\n\n".join(reversed(sections)) + "\n# trailing comment\n")
    assert states(work, config(work)) == dict.fromkeys(ORDER, FRESH)


def test_an_explicit_default_is_the_same_config_as_an_omitted_one(work):
    assert states(work, config(work, "train_cdmp.kv=40.0")) != dict.fromkeys(ORDER, FRESH)  # kv is None by default
    assert states(work, config(work, "train_cdmp.fields.fajen.cutoff=false", "evaluate.n_samples=101")) == dict.fromkeys(ORDER, FRESH)


# --- config and seed ----------------------------------------------------------------------------


def test_a_config_change_names_every_changed_key_with_old_and_new_values(work):
    got = states(work, config(work, "train_cdmp.kp=401.0", "train_cdmp.alpha=4.5"))
    changed = "config changed: train_cdmp.alpha (4.0 -> 4.5), train_cdmp.kp (400.0 -> 401.0)"
    assert got == {
        "demos": FRESH,
        "train-cdmp": ("stale", changed),
        "evaluate": ("stale", "upstream train-cdmp is stale"),
        "scan": ("stale", changed),  # the scan reads train_cdmp too
        "report": ("stale", "upstream train-cdmp is stale"),
    }


@pytest.mark.parametrize(
    ("override", "reason"),
    [
        ("train_cdmp.kv=40.0", "train_cdmp.kv (null -> 40.0)"),
        ("train_cdmp.fields.fajen.cutoff=true", "train_cdmp.fields.fajen.cutoff (false -> true)"),
        ("train_cdmp.fields.khatib=null", 'train_cdmp.fields.khatib ({"eta": 0.12, "rho0": 0.15} -> null)'),
        ("obstacle.safety_radius=0.06", "obstacle.safety_radius (0.05 -> 0.06)"),
    ],
)
def test_a_key_added_removed_or_nested_is_named_by_its_dotted_path(work, override, reason):
    assert states(work, config(work, override))["train-cdmp"] == ("stale", f"config changed: {reason}")


def test_a_section_a_stage_does_not_read_leaves_it_fresh(work):
    got = states(work, config(work, "evaluate.n_samples=51"))
    assert got == {
        "demos": FRESH,
        "train-cdmp": FRESH,
        "evaluate": ("stale", "config changed: evaluate.n_samples (101 -> 51)"),
        "scan": ("stale", "config changed: evaluate.n_samples (101 -> 51)"),
        "report": ("stale", "upstream evaluate is stale"),
    }
    got = states(work, config(work, "scan.bumps=[0.04]"))
    assert got == {**dict.fromkeys(ORDER[:3], FRESH), "scan": ("stale", "config changed: scan.bumps ([0.05] -> [0.04])"),
                   "report": ("stale", "upstream scan is stale")}
    assert states(work, config(work, "report.dpi=100"))["report"] == ("stale", "config changed: report.dpi (120 -> 100)")


def test_a_seed_change_makes_only_stochastic_stages_stale(work):
    cfg = config(work, "run.seed=1")
    got = states(work, cfg)
    assert got == {
        "demos": ("stale", "run.seed changed (0 -> 1)"),  # demos is stochastic
        "train-cdmp": ("stale", "upstream demos is stale"),
        "evaluate": ("stale", "upstream demos is stale"),
        "scan": FRESH,  # draws nothing and reads no stochastic stage
        "report": ("stale", "upstream demos is stale"),
    }
    # The toy's demos draws no random numbers: rerun for seed 1 it gives the same content, so
    # nothing downstream needs to run again.
    before = runner.statuses(config(work), runner.Paths(work, "toy"))["demos"].content
    run_stages(work, cfg, {"demos"})
    assert Artifact(run_file(work, "demos"), "demos").attrs["seed"] == 1
    assert runner.statuses(cfg, runner.Paths(work, "toy"))["demos"].content == before
    assert states(work, cfg) == dict.fromkeys(ORDER, FRESH)
    assert states(work, config(work))["demos"] == ("stale", "run.seed changed (1 -> 0)")


def test_a_rerun_upstream_with_new_content_makes_its_consumer_stale(work):
    cfg = config(work, "demos.bump=0.06")
    run_stages(work, cfg, {"demos"})
    got = states(work, cfg)
    assert got["demos"] == FRESH
    assert got["train-cdmp"] == ("stale", "input demos.h5 changed since this stage ran")
    assert got["evaluate"] == ("stale", "config changed: demos.bump (0.05 -> 0.06)")  # evaluate reads demos too


# --- the artifact itself ------------------------------------------------------------------------


def test_a_missing_artifact_and_what_depends_on_it(work):
    run_file(work, "train-cdmp").unlink()
    got = runner.statuses(config(work), runner.Paths(work, "toy"))
    assert (got["train-cdmp"].state, got["train-cdmp"].reason) == ("missing", f"{run_file(work, 'train-cdmp')} does not exist")
    assert got["train-cdmp"].content == "" and not got["train-cdmp"].fresh
    assert (got["evaluate"].state, got["evaluate"].reason) == ("stale", "upstream train-cdmp is missing")
    assert (got["report"].state, got["report"].reason) == ("stale", "upstream train-cdmp is missing")
    assert got["demos"].fresh and got["scan"].fresh


def test_an_incomplete_artifact_says_so_without_its_path(work):
    with h5py.File(run_file(work, "train-cdmp"), "r+") as f:
        del f.attrs["complete"]
    got = states(work, config(work))
    assert got["train-cdmp"] == ("incomplete", "incomplete (the writer was interrupted); rerun stage train-cdmp")
    assert got["evaluate"] == ("stale", "upstream train-cdmp is incomplete")


@pytest.mark.parametrize("edit", ["data", "units", "add", "remove", "attr"])
def test_an_artifact_modified_after_it_was_written_is_stale_and_offers_no_content(work, edit):
    path = run_file(work, "train-cdmp")
    with h5py.File(path, "r+") as f:
        first = []
        f.visititems(lambda n, o: first.append(n) if isinstance(o, h5py.Dataset) and o.dtype.kind == "f" and o.size > 0 else None)
        target = first[0]
        if edit == "data":
            values = f[target][()]
            f[target][...] = values + 1.0
        elif edit == "units":
            f[target].attrs["units"] = "furlong"
        elif edit == "add":
            f.create_dataset("extra", data=[1.0]).attrs["units"] = "m"
        elif edit == "remove":
            del f[target]
        else:
            f.attrs["tau"] = 123.0
    status = runner.statuses(config(work), runner.Paths(work, "toy"))
    assert (status["train-cdmp"].state, status["train-cdmp"].reason) == ("stale", "cdmp.h5 was modified after it was written")
    assert status["train-cdmp"].content == ""
    assert (status["evaluate"].state, status["evaluate"].reason) == ("stale", "upstream train-cdmp is stale")


def test_an_artifact_of_another_lamic_version_is_stale_but_keeps_its_content(work):
    path = run_file(work, "scan")
    digest = Artifact(path, "scan").attrs["content_sha256"]
    with h5py.File(path, "r+") as f:
        f.attrs["lamic_version"] = "0.0.1"
    status = runner.statuses(config(work), runner.Paths(work, "toy"))["scan"]
    assert (status.state, status.reason, status.content) == ("stale", f"written by lamic 0.0.1, this is {__version__}", digest)


# --- report files -------------------------------------------------------------------------------


def test_a_missing_or_changed_report_file_makes_its_stage_stale(work):
    metrics = work / "reports" / "toy" / "metrics.json"
    assert Artifact(run_file(work, "evaluate"), "evaluate").files == {
        "metrics.json": hashlib.sha256(metrics.read_bytes()).hexdigest()  # relative to reports/<run>/
    }
    original = metrics.read_bytes()
    metrics.write_bytes(original + b" ")
    got = states(work, config(work))
    assert got["evaluate"] == ("stale", "reports/toy/metrics.json was changed after it was written")
    assert got["report"] == ("stale", "upstream evaluate is stale")
    metrics.unlink()
    assert states(work, config(work))["evaluate"] == ("stale", "reports/toy/metrics.json is missing")
    metrics.write_bytes(original)
    assert states(work, config(work)) == dict.fromkeys(ORDER, FRESH)
    (work / "reports" / "toy" / "table1.md").unlink()
    assert states(work, config(work))["report"] == ("stale", "reports/toy/table1.md is missing")


# --- execute ------------------------------------------------------------------------------------


def test_execute_refuses_a_stage_whose_input_is_missing_and_writes_nothing(work):
    cfg = config(work)
    run_file(work, "demos").unlink()
    before = run_file(work, "train-cdmp").read_bytes()
    stage = runner.pipeline_for(cfg)["train-cdmp"]
    with runner.locked(runner.Paths(work, "toy")), pytest.raises(StageOrderError) as err:
        runner.execute(stage, cfg, runner.Paths(work, "toy"), "CFG.yaml")
    assert str(err.value) == (
        f"stage train-cdmp needs demos, which is missing ({run_file(work, 'demos')} does not exist); "
        "run `lamic demos --config CFG.yaml` or `lamic run --config CFG.yaml` first"
    )
    assert run_file(work, "train-cdmp").read_bytes() == before


def test_execute_refuses_a_stage_whose_input_is_stale(work):
    cfg = config(work, "train_cdmp.kp=401.0")
    stage = runner.pipeline_for(cfg)["evaluate"]
    before = (work / "reports" / "toy" / "metrics.json").read_bytes()
    with pytest.raises(StageOrderError) as err:
        runner.execute(stage, cfg, runner.Paths(work, "toy"), "c.yaml")
    assert str(err.value).startswith(
        "stage evaluate needs train-cdmp, which is stale (config changed: train_cdmp.kp (400.0 -> 401.0)); "
    )
    assert (work / "reports" / "toy" / "metrics.json").read_bytes() == before


def test_execute_trusts_the_callers_statuses_of_the_moment(work):
    cfg = config(work)
    paths = runner.Paths(work, "toy")
    upstream = runner.statuses(cfg, paths)
    upstream["demos"] = runner.Status("demos", "stale", "said so by the caller")
    with pytest.raises(StageOrderError, match=r"needs demos, which is stale \(said so by the caller\)"):
        runner.execute(runner.pipeline_for(cfg)["train-cdmp"], cfg, paths, "c.yaml", upstream=upstream)


def test_execute_records_its_sections_inputs_seed_and_report_files(work):
    cfg = config(work)
    paths = runner.Paths(work, "toy")
    current = runner.statuses(cfg, paths)
    (work / "reports" / "toy" / "metrics.json").unlink()
    out, result = runner.execute(runner.pipeline_for(cfg)["evaluate"], cfg, paths, "c.yaml")
    art = Artifact(out, "evaluate")
    assert out == run_file(work, "evaluate")
    assert art.config == section_dump(cfg, ("obstacle", "demos", "evaluate")) and art.config["evaluate"] == {"n_samples": 101}
    assert art.inputs == {"demos.h5": current["demos"].content, "cdmp.h5": current["train-cdmp"].content}
    assert art.attrs["seed"] == 0
    metrics = work / "reports" / "toy" / "metrics.json"
    assert art.files == {"metrics.json": hashlib.sha256(metrics.read_bytes()).hexdigest()}
    assert metrics.read_bytes() == result.files["metrics.json"]
    # the same computation again: the same content, so its consumer stays fresh
    assert art.attrs["content_sha256"] == current["evaluate"].content
    assert states(work, cfg) == dict.fromkeys(ORDER, FRESH)


def test_a_rerun_with_other_content_makes_the_consumer_stale(work):
    cfg = config(work, "train_cdmp.kp=401.0")
    paths = runner.Paths(work, "toy")
    runner.execute(runner.pipeline_for(cfg)["train-cdmp"], cfg, paths, "c.yaml")
    got = states(work, cfg)
    assert got["train-cdmp"] == FRESH
    assert got["evaluate"] == ("stale", "input cdmp.h5 changed since this stage ran")
    assert Artifact(run_file(work, "train-cdmp"), "train-cdmp").config["train_cdmp"]["kp"] == 401.0


def _interrupt(seconds):
    raise KeyboardInterrupt


def test_an_interrupted_stage_publishes_none_of_its_report_files(work, monkeypatch):
    cfg = config(work, "evaluate.n_samples=51")  # other metrics than the run on disk
    metrics = work / "reports" / "toy" / "metrics.json"
    before = metrics.read_bytes()
    monkeypatch.setenv(store.HOLD_ENV, str(work / "held"))
    monkeypatch.setattr(publish.time, "sleep", _interrupt)  # Ctrl-C half-way through the artifact
    with pytest.raises(KeyboardInterrupt):
        runner.execute(runner.pipeline_for(cfg)["evaluate"], cfg, runner.Paths(work, "toy"), "c.yaml")
    assert Artifact(run_file(work, "evaluate"), "evaluate").config["evaluate"] == {"n_samples": 101}  # old artifact kept
    assert metrics.read_bytes() == before


# --- external files (arm: demos.path) -----------------------------------------------------------


def _arm_with_file(tmp_path: Path, csv: str = "demos.csv"):
    (tmp_path / "configs").mkdir(exist_ok=True)
    shutil.copy(REPO / "configs" / "icub_transport.yaml", tmp_path / "configs" / "arm.yaml")
    return load_config(tmp_path / "configs" / "arm.yaml", [f"demos={{kind: file, path: {csv}}}", "run.name=arm", "report.seeds=[]"])


def _model_input(cfg) -> dict[str, str]:
    """What a stage that reads the robot records of robot.model: the URDF it resolves to in the
    icub-models wheel, and that file's hash."""
    model = runner.model_file(cfg)
    return {str(model): hashlib.sha256(model.read_bytes()).hexdigest()}


def test_a_config_path_is_an_input_of_the_stages_that_read_it(tmp_path):
    cfg = _arm_with_file(tmp_path)
    path = (tmp_path / "configs" / "demos.csv").resolve()
    stages = runner.pipeline_for(cfg)
    assert list(stages) == [s.name for s in ARM]
    assert runner.external_files(stages["demos"], cfg) == {"demos.path": path}
    assert all(runner.external_files(s, cfg) == {} for name, s in stages.items() if name not in ("demos",))
    paths = runner.Paths(tmp_path, "arm")
    with pytest.raises(LamicError) as err:
        runner.execute(stages["demos"], cfg, paths, "c.yaml")
    assert str(err.value) == f"{cfg.source}: demos.path: {path} does not exist"
    path.mkdir()  # there, but no file to read
    with pytest.raises(LamicError) as err:
        runner.execute(stages["demos"], cfg, paths, "c.yaml")
    assert str(err.value) == f"{cfg.source}: demos.path: {path} cannot be read"
    assert not (paths.runs / "demos.h5").exists()


def test_execute_records_the_hash_of_a_config_file_it_reads(tmp_path, monkeypatch):
    """The stage itself is replaced by a stub: what is checked is what the runner records around it."""
    import pipeline.stages.shared.demos as demos_stage
    from pipeline.stages import StageResult

    cfg = _arm_with_file(tmp_path)
    csv = tmp_path / "configs" / "demos.csv"
    csv.write_text("t,q\n0,0\n")
    seen = {}

    def stub(config, inputs, rng, reports):
        seen["inputs"] = dict(inputs)
        return StageResult(datasets={"t": store.Data([0.0, 1.0], "s")})

    monkeypatch.setattr(demos_stage, "run", stub)
    paths = runner.Paths(tmp_path, "arm")
    stage = runner.pipeline_for(cfg)["demos"]
    with runner.locked(paths):
        out, _ = runner.execute(stage, cfg, paths, "c.yaml")
    assert seen["inputs"] == {}  # a file is no artifact input of the stage
    assert Artifact(out, "demos").inputs == {str(csv.resolve()): hashlib.sha256(csv.read_bytes()).hexdigest(), **_model_input(cfg)}
    assert runner.stage_status(stage, cfg, paths, {}).fresh
    csv.write_text("t,q\n0,1\n")
    assert runner.stage_status(stage, cfg, paths, {}).reason == f"input file {csv.resolve()} changed or is missing"


def test_a_changed_or_missing_config_file_makes_its_reader_stale(tmp_path):
    cfg = _arm_with_file(tmp_path)
    csv = tmp_path / "configs" / "demos.csv"
    csv.write_text("t,q\n0,0\n")
    stage = runner.pipeline_for(cfg)["demos"]
    paths = runner.Paths(tmp_path, "arm")
    write_artifact(
        paths.output(stage), stage="demos", config=section_dump(cfg, stage.sections),
        inputs={str(csv.resolve()): hashlib.sha256(csv.read_bytes()).hexdigest(), **_model_input(cfg)}, seed=cfg.run.seed,
        datasets={"t": store.Data([0.0, 1.0], "s")}, attrs=runner.code_attrs(stage),
    )
    assert runner.stage_status(stage, cfg, paths, {}) == runner.Status("demos", "fresh", "", Artifact(paths.output(stage), "demos").attrs["content_sha256"])
    csv.write_text("t,q\n0,1\n")
    status = runner.stage_status(stage, cfg, paths, {})
    assert (status.state, status.reason) == ("stale", f"input file {csv.resolve()} changed or is missing")
    csv.unlink()
    assert runner.stage_status(stage, cfg, paths, {}).reason == f"input file {csv.resolve()} changed or is missing"


def test_a_section_whose_keys_changed_names_the_keys_added_and_removed(tmp_path):
    """Synthetic demonstrations replaced by a file: the keys of one kind go, those of the other come."""
    (tmp_path / "configs").mkdir()
    shutil.copy(REPO / "configs" / "icub_transport.yaml", tmp_path / "configs" / "arm.yaml")
    synthetic = load_config(tmp_path / "configs" / "arm.yaml", ["run.name=arm", "report.seeds=[]"])
    stage = runner.pipeline_for(synthetic)["demos"]
    paths = runner.Paths(tmp_path, "arm")
    write_artifact(paths.output(stage), stage="demos", config=section_dump(synthetic, stage.sections), inputs=_model_input(synthetic),
                   seed=0, datasets={"t": store.Data([0.0, 1.0], "s")}, attrs=runner.code_attrs(stage))
    assert runner.stage_status(stage, synthetic, paths, {}).fresh
    recorded = load_config(tmp_path / "configs" / "arm.yaml", ["run.name=arm", "report.seeds=[]", "demos={kind: file, path: d.csv, dt: 0.02}"])
    status = runner.stage_status(stage, recorded, paths, {})
    path = json.dumps(str((tmp_path / "configs" / "d.csv").resolve()))
    assert (status.state, status.reason) == ("stale", (
        "config changed: demos.count (5 -> null), demos.deviation (0.06 -> null), demos.duration (8.0 -> null), "
        "demos.duration_spread (0.08 -> null), demos.end ([-1.3, 0.2, 0.7, 1.0, 0.0, 0.0, 0.0] -> null), "
        'demos.kind ("synthetic" -> "file"), demos.margin (0.02 -> 0.0), demos.noise (0.001 -> null), '
        f"demos.path (null -> {path}), demos.start ([-0.3, 0.9, 0.0, 0.5, 0.0, 0.0, 0.0] -> null), "
        "demos.velocity_noise (0.005 -> null), demos.via ([-0.827, 0.893, 0.222, 0.787, -0.009, 0.039, 0.0] -> null), "
        "demos.via_at (0.5 -> null), demos.warp (0.1 -> null)"
    ))


# --- companions ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def with_companion(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("toy_companion")
    (root / "configs").mkdir()
    text = (REPO / "configs" / "toy.yaml").read_text()
    (root / "configs" / "toy.yaml").write_text(text.replace("setups: [toy_straight.yaml]", "setups: [other.yaml]"))
    (root / "configs" / "other.yaml").write_text(text.replace("name: toy ", "name: toy_other ").replace("bump: 0.05", "bump: 0.08"))
    other = load_config(root / "configs" / "other.yaml", ["report.setups=[]"])
    run_stages(root, other, {"demos", "train-cdmp", "evaluate"})
    run_stages(root, companion_config(root))
    return root


def companion_config(root: Path, *more: str):
    return load_config(root / "configs" / "toy.yaml", ["scan.bumps=[0.05]", "scan.durations=[0.2]", *more])


def test_a_companion_has_no_companions_of_its_own(with_companion):
    cfg = companion_config(with_companion)
    (other,) = runner.companions(cfg)
    assert (other.run.name, other.report.setups) == ("toy_other", [])  # other.yaml itself names toy_straight.yaml
    assert "setups: [toy_straight.yaml]" in (with_companion / "configs" / "other.yaml").read_text()
    assert runner.companions(other) == []


def test_an_arm_run_seed_is_no_companion_of_itself(tmp_path):
    arm = load_config(REPO / "configs" / "icub_transport.yaml", ["report.seeds=[3, 0, 7]", "run.name=arm"])
    assert [(c.run.name, c.run.seed, c.report.seeds) for c in runner.companions(arm)] == [("arm-seed3", 3, []), ("arm-seed7", 7, [])]
    assert runner.seed_variant(arm, 0) is arm


def test_a_companion_rerun_with_other_content_makes_the_report_stale(with_companion, tmp_path):
    root = tmp_path / "w"
    shutil.copytree(with_companion, root)
    cfg = companion_config(root)
    assert states(root, cfg) == dict.fromkeys(ORDER, FRESH)
    report = Artifact(run_file(root, "report"), "report")
    other = runner.statuses(runner.companions(cfg)[0], runner.Paths(root, "toy_other"))["evaluate"]
    assert report.inputs["companion:toy_other"] == other.content
    other_file = root / "configs" / "other.yaml"
    other_file.write_text(other_file.read_text().replace("bump: 0.08", "bump: 0.07"))
    assert states(root, cfg)["report"] == ("stale", "companion run toy_other: evaluate is stale")
    run_stages(root, runner.companions(cfg)[0], {"demos", "train-cdmp", "evaluate"})
    assert states(root, cfg)["report"] == ("stale", "companion run toy_other: evaluate changed since this stage ran")
    shutil.rmtree(root / "runs" / "toy_other")
    with pytest.raises(StageOrderError, match="needs companion run toy_other, whose evaluate is missing"):
        runner.execute(runner.pipeline_for(cfg)["report"], cfg, runner.Paths(root, "toy"), "c.yaml")


def test_a_recorded_companion_the_config_no_longer_names_makes_the_report_stale(work):
    cfg = config(work)
    path = run_file(work, "report")
    art = Artifact(path, "report")
    write_artifact(path, stage="report", config=art.config, inputs={**art.inputs, "companion:ghost": "0" * 64},
                   seed=0, datasets={}, files=art.files, attrs={"code": art.attrs["code"]})
    assert states(work, cfg)["report"] == ("stale", "its companion runs changed")


def test_a_set_up_with_this_runs_name_is_refused(work):
    (work / "configs" / "twin.yaml").write_text((work / "configs" / "toy.yaml").read_text())
    cfg = load_config(work / "configs" / "toy.yaml", ["report.setups=[twin.yaml]", *BASE[1:]])
    with pytest.raises(LamicError) as err:
        runner.execute(runner.pipeline_for(cfg)["report"], cfg, runner.Paths(work, "toy"), "c.yaml")
    assert str(err.value) == f"{cfg.source}: report.setups: {work / 'configs' / 'twin.yaml'} has this run's name 'toy'"


# --- the lock -----------------------------------------------------------------------------------


def test_the_lock_refuses_a_second_holder_naming_the_first_and_is_released_on_exit(tmp_path):
    paths = runner.Paths(tmp_path, "toy")
    paths.runs.mkdir(parents=True)
    (paths.runs / ".lock").write_text("123456789012")  # a longer pid left by an earlier holder
    with runner.locked(paths):
        assert (paths.runs / ".lock").read_text() == str(os.getpid())
        with pytest.raises(LamicError) as err:
            with runner.locked(paths):
                pytest.fail("a second holder got the lock")
        assert str(err.value) == f"{paths.runs}: in use by lamic process {os.getpid()}; wait for it to finish"
    with runner.locked(paths):  # released
        pass


def test_the_lock_is_released_when_its_holder_dies_and_the_next_holder_cleans_its_temp_files(tmp_path):
    paths = runner.Paths(tmp_path, "toy")
    marker = tmp_path / "held"
    code = (
        "import time\nfrom pathlib import Path\nfrom pipeline.experiments import runner\n"
        f"p = runner.Paths(Path({str(tmp_path)!r}), 'toy')\n"
        "with runner.locked(p):\n"
        "    (p.runs / 'demos.h5.tmp-1').write_text('half')\n"
        "    p.reports.mkdir(parents=True, exist_ok=True)\n"
        "    (p.reports / 'metrics.json.tmp-1').write_text('half')\n"
        f"    Path({str(marker)!r}).touch()\n"
        "    time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stderr=subprocess.PIPE)
    try:
        wait_for(marker, proc)
        with pytest.raises(LamicError, match=f"in use by lamic process {proc.pid}; wait for it to finish"):
            with runner.locked(paths):
                pass
        # a refused command removes nothing: those temp files are the holder's work in progress
        assert (paths.runs / "demos.h5.tmp-1").exists() and (paths.reports / "metrics.json.tmp-1").exists()
    finally:
        proc.kill()
        proc.wait(timeout=30)
    with runner.locked(paths):
        assert not (paths.runs / "demos.h5.tmp-1").exists()
        assert not (paths.reports / "metrics.json.tmp-1").exists()


def test_the_lock_holder_removes_temp_files_in_runs_and_reports_and_nothing_else(tmp_path):
    paths = runner.Paths(tmp_path, "toy")
    paths.runs.mkdir(parents=True)
    paths.reports.mkdir(parents=True)
    strays = [paths.runs / f"cdmp.h5{TMP_MARK}4242", paths.reports / f"metrics.json{TMP_MARK}17", paths.reports / f"fig4_toy.png{TMP_MARK}9"]
    keep = [paths.runs / "cdmp.h5", paths.reports / "metrics.json", paths.reports / "notes.txt", tmp_path / "runs" / f"x.h5{TMP_MARK}1"]
    for path in [*strays, *keep]:
        path.write_text("x")
    with runner.locked(paths):
        assert [p for p in strays if p.exists()] == []
        assert all(p.exists() for p in keep)  # another run's folder is not this holder's


def test_the_lock_needs_no_reports_folder_and_says_when_the_run_folder_cannot_be_made(tmp_path):
    paths = runner.Paths(tmp_path, "toy")
    with runner.locked(paths):
        assert (paths.runs / ".lock").exists() and not paths.reports.exists()
    (tmp_path / "blocked").write_text("a file where runs/ should be")
    bad = runner.Paths(tmp_path / "blocked", "toy")
    with pytest.raises(LamicError, match="cannot create the run folder"):
        with runner.locked(bad):
            pass


# --- running for the commands (pipeline_run, status), without typer ------------------------------


def test_run_pipeline_reports_each_stage_numbered_and_recomputes_only_the_stale(work, monkeypatch):
    monkeypatch.setattr(progress, "enabled", True)
    events = []
    cfg = config(work, "evaluate.n_samples=51")
    pipeline_run.run_pipeline(cfg, runner.Paths(work, "toy"), "c.yaml", force=False, quiet=True, report=events.append, until="evaluate")
    assert progress.enabled is False  # quiet: no progress bars
    assert [(e.stage, e.number, e.total, e.depth, e.out) for e in events] == [
        ("demos", 1, 3, 0, None), ("train-cdmp", 2, 3, 0, None), ("evaluate", 3, 3, 0, run_file(work, "evaluate")),
    ]
    assert events[2].seconds > 0 and events[2].summary and events[2].warnings == ()
    after = states(work, cfg)
    assert after["evaluate"] == FRESH and after["scan"] == ("stale", "config changed: evaluate.n_samples (101 -> 51)")  # past --until
    with pytest.raises(LamicError, match=r"^--until fit: not a stage of the toy pipeline; its stages are demos, train-cdmp, evaluate, scan, report$"):
        pipeline_run.run_pipeline(cfg, runner.Paths(work, "toy"), "c.yaml", force=False, quiet=True, report=events.append, until="fit")


def test_run_says_whether_it_ran_to_the_end_and_a_named_stage_runs_alone(work):
    events = []
    source = work / "configs" / "toy.yaml"
    for until, whole in ((None, True), ("report", True), ("scan", False)):
        paths, got = pipeline_run.run(source, BASE, force=False, quiet=True, report=events.append, until=until, root=work)
        assert (paths, got) == (runner.Paths(work, "toy"), whole)
    assert all(e.out is None for e in events) and len(events) == 5 + 5 + 4
    events.clear()
    pipeline_run.run_named_stage("scan", source, BASE, force=False, quiet=True, report=events.append, root=work)
    assert events == [pipeline_run.StageDone("scan")]  # fresh, and no [k/N] outside a run
    with pytest.raises(LamicError, match=rf"^{source}: stage fit is not part of the toy pipeline; its stages are demos, "):
        pipeline_run.run_named_stage("fit", source, BASE, force=False, quiet=True, report=events.append, root=work)


def test_run_pipeline_reports_a_companion_run_before_the_stage_that_reads_it(with_companion, tmp_path):
    root = tmp_path / "w"
    shutil.copytree(with_companion, root)
    other = root / "configs" / "other.yaml"
    text = other.read_text()
    scan = text[text.index("scan:\n"):text.index("\n\n", text.index("scan:\n"))]
    other.write_text(text.replace(scan, "scan:\n  bumps: [0.05]\n  durations: [0.2]"))  # its scan and report are stale
    events = []
    pipeline_run.run_pipeline(companion_config(root), runner.Paths(root, "toy"), "c.yaml", force=False, quiet=True, report=events.append)
    shown = [(type(e).__name__, getattr(e, "stage", getattr(e, "run", None)), e.depth) for e in events]
    assert shown == [
        *(("StageDone", name, 0) for name in ORDER[:4]),
        ("CompanionStart", "toy_other", 0),
        *(("StageDone", name, 1) for name in ORDER),
        ("RunResumes", "toy", 0),
        ("StageDone", "report", 0),
    ]
    assert events[4] == pipeline_run.CompanionStart("toy_other", 1, 1, "report", 0)
    assert [e.stage for e in events if isinstance(e, pipeline_run.StageDone) and e.out is not None] == ["scan", "report"]  # the companion's
    assert [e.number for e in events[5:10]] == [1, 2, 3, 4, 5] and events[-1].number == 5


def test_status_lines_name_each_stage_s_state_and_an_import(work):
    source = work / "configs" / "toy.yaml"
    assert status_lines(source, BASE, work) == [f"{name:<12} fresh" for name in ORDER]
    got = status_lines(source, [*BASE, "train_cdmp.kp=401.0"], work)
    assert got[:2] == ["demos        fresh", "train-cdmp   stale      config changed: train_cdmp.kp (400.0 -> 401.0)"]
    (work / "runs" / "toy" / runner.IMPORT).write_text(json.dumps({"overrides": ["demos.kind=toy"]}))
    *_, hint = status_lines(source, ["run.name=toy"], work)
    assert hint == (f"demos imported by `lamic demos --from` ({work / 'runs' / 'toy' / 'import.json'}); "
                    f"`lamic demos --config {source} --set run.name=toy --no-import` returns to the config's demos")
