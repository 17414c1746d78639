"""Determinism (the same config twice gives the same results), what a seed change touches, and a
few guards of the security items: config paths are resolved and reported, no pickle anywhere."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.store import Artifact
from pipeline.core.crkr import Crkr
from tests.conftest import REPO, SMALL, lamic, run_shipped

ICUB = "configs/icub_transport.yaml"
STAGES = {"demos": "demos.h5", "fit": "gmm.h5", "fuse": "fused.h5", "train-cdmp": "cdmp.h5", "learn-hyper": "crkr.h5",
          "control": "control.h5", "evaluate": "metrics.h5", "report": "report.h5"}


def run_in(folder: Path, *extra: str) -> dict[str, str]:
    """Run the arm config in ``folder``; return each artifact's content hash."""
    run_shipped(folder, ICUB, *SMALL, *extra)
    return hashes(folder)


def hashes(folder: Path) -> dict[str, str]:
    """Each arm artifact's content hash in a working directory."""
    return {s: Artifact(folder / "runs" / "icub_transport" / f, s).content_hash() for s, f in STAGES.items()}


def without_provenance(text: str) -> str:
    """A report without its provenance block, whose date is the one thing that differs by design."""
    head, sep, rest = text.partition("Provenance")
    assert sep, "the report has no provenance block"
    return head + rest[rest.index("Made: ") + len("Made: 2026-01-01T00:00:00+00:00"):]


def test_the_same_config_twice_gives_identical_metrics_and_datasets(tmp_path, icub_run):
    first, second = hashes(icub_run), run_in(tmp_path / "b")  # the session's run is the first
    assert {s: h for s, h in first.items() if s != "report"} == {s: h for s, h in second.items() if s != "report"}
    reports = [icub_run / "reports" / "icub_transport", tmp_path / "b" / "reports" / "icub_transport"]
    assert (reports[0] / "metrics.json").read_bytes() == (reports[1] / "metrics.json").read_bytes()
    figures = sorted(p.name for p in reports[0].iterdir() if p.suffix != ".md" and p.suffix != ".html")
    assert figures and all((reports[0] / f).read_bytes() == (reports[1] / f).read_bytes() for f in figures)
    for page in ("report.md", "report.html"):
        assert without_provenance((reports[0] / page).read_text()) == without_provenance((reports[1] / page).read_text())


def test_a_seed_change_reaches_only_the_stochastic_stages_and_those_downstream(tmp_path, monkeypatch, icub_run):
    shutil.copytree(icub_run, tmp_path / "a")
    base = hashes(tmp_path / "a")
    monkeypatch.chdir(tmp_path / "a")
    status = lamic("status", "--config", ICUB, *SMALL, "--set", "run.seed=1").stdout.splitlines()
    reasons = {line.split()[0]: line.split(None, 2)[1:] for line in status}
    for stage in ("demos", "fit", "learn-hyper"):  # the stochastic ones
        assert reasons[stage][0] == "stale" and "run.seed changed (0 -> 1)" in reasons[stage][1]
    for stage in ("fuse", "train-cdmp", "control", "simulate", "evaluate", "report"):
        assert reasons[stage][0] == "stale" and reasons[stage][1].startswith("upstream ")
    other = run_in(tmp_path / "a", "--set", "run.seed=1")
    assert all(other[s] != base[s] for s in STAGES)  # new demonstrations change everything after them


def test_a_seed_change_on_the_toy_reruns_demos_only(tmp_path, monkeypatch):
    (tmp_path / "configs").mkdir()
    shutil.copy(REPO / "configs" / "toy.yaml", tmp_path / "configs")
    monkeypatch.chdir(tmp_path)
    assert lamic("run", "-c", "configs/toy.yaml", "-q", "--set", "report.setups=[]").exit_code == 0
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "runs" / "toy").glob("*.h5")}
    result = lamic("run", "-c", "configs/toy.yaml", "--set", "report.setups=[]", "--set", "run.seed=7")
    # the toy's one demonstration draws nothing: demos reruns, its content is unchanged, nothing else runs
    assert "demos        wrote" in result.stdout and result.stdout.count("fresh, skipped") == 4
    after = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "runs" / "toy").glob("*.h5")}
    assert [name for name in before if before[name] != after[name]] == ["demos.h5"]


def test_config_paths_are_resolved_and_reported(tmp_path, monkeypatch):
    (tmp_path / "configs").mkdir()
    text = (REPO / ICUB).read_text().replace("model: iCubGazeboV2_5", f"urdf: {REPO / 'tests' / 'data' / 'arm4.urdf'}")
    (tmp_path / ICUB).write_text(text)
    monkeypatch.chdir(tmp_path)
    out = lamic("status", "--config", ICUB, "--set", "demos={kind: file, path: ../recorded.csv}").stdout
    assert f"demos.path = {tmp_path / 'recorded.csv'} (read by demos)" in out
    assert f"robot.urdf = {REPO / 'tests' / 'data' / 'arm4.urdf'} (read by demos, fuse" in out


def test_no_pickle_anywhere_and_hdf5_is_read_only_through_the_store():
    sources = [p for folder in ("pipeline", "cli") for p in (REPO / folder).rglob("*.py")]
    for path in sources:
        text = path.read_text()
        assert not re.search(r"\bimport pickle\b|\bfrom pickle\b|allow_pickle=True|\.to_pickle|read_pickle", text), path
        if (REPO / "pipeline" / "store") not in path.parents:
            assert "h5py.File(" not in text, f"{path} reads HDF5 past pipeline.store"


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 60),
    ridge=st.floats(0.01, 5.0),
    bandwidth=st.floats(0.01, 2.0),
)
def test_crkr_variance_is_never_negative(seed, n, ridge, bandwidth):
    rng = np.random.default_rng(seed)
    policy = Crkr(2, 1, bandwidth=bandwidth, ridge=ridge, prior_mean=[0.0], capacity=n)
    for _ in range(n):
        policy.add(rng.uniform(-1, 1, 2), rng.standard_normal(1), float(rng.uniform(1e-3, 10)))
    _, variance = policy.predict(rng.uniform(-2, 2, (50, 2)))
    assert np.all(variance >= 0) and np.all(variance <= 1 + ridge + 1e-12)
