"""Sweeps on Dask (issue 16): variants as runs, reruns that compute nothing, a real cluster, a
killed sweep resumed, a failing variant, and shared stages computed once through the cache."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from pipeline.experiments import cache
from pipeline.config import load_config
from tests import test_sweep_cluster
from tests.conftest import LAMIC, REPO, SMALL, TOY_CONFIGS

TOY_GRID = ["--grid", "demos.bump=0.03,0.06", "--grid", "demos.duration=0.2,0.3"]
TOY_SWEEP = ["sweep", "--config", "configs/toy.yaml", *TOY_GRID, "--until", "evaluate", "--name", "t4"]


def lamic_process(root: Path, *args: str, **kwargs) -> subprocess.CompletedProcess:
    """`lamic ARGS` as a process in ``root`` (Dask's workers are processes; so is the CLI here)."""
    return subprocess.run([*LAMIC, *args], cwd=root, capture_output=True, text=True, timeout=600, **kwargs)


@pytest.fixture
def root(tmp_path) -> Path:
    (tmp_path / "configs").mkdir()
    for name in (*TOY_CONFIGS, "icub_transport.yaml"):
        shutil.copy(REPO / "configs" / name, tmp_path / "configs" / name)
    return tmp_path


def metrics(root: Path, sweep: str) -> dict[str, dict]:
    """Every variant's metrics.json, by variant."""
    return {p.parent.name: json.loads(p.read_text())["metrics"] for p in sorted((root / "reports" / sweep).glob("*/metrics.json"))}


def test_a_toy_sweep_on_two_workers_writes_its_runs_and_summary_and_a_rerun_computes_nothing(root):
    first = lamic_process(root, *TOY_SWEEP, "--workers", "2")
    assert first.returncode == 0, first.stderr
    variants = sorted(p.name for p in (root / "runs" / "t4").iterdir())
    assert variants == ["bump_0p03-duration_0p2-s0", "bump_0p03-duration_0p3-s0", "bump_0p06-duration_0p2-s0", "bump_0p06-duration_0p3-s0"]
    for name in variants:
        assert (root / "runs" / "t4" / name / "metrics.h5").is_file()
        resolved = load_config(root / "runs" / "t4" / name / "config.yaml")
        assert resolved.run.name == f"t4/{name}" and resolved.report.setups == []
    table = pd.read_csv(root / "reports" / "t4" / "summary.csv")
    assert len(table) == 4 and set(table["variant"]) == set(variants)
    assert table["ratio_procrustes"].notna().all()
    assert (root / "reports" / "t4" / "summary.html").is_file()
    again = lamic_process(root, *TOY_SWEEP, "--workers", "2")
    assert again.returncode == 0, again.stderr
    assert "0 stages computed, 0 reused from the stage cache" in again.stdout
    assert again.stdout.count("fresh, nothing to do") == 4


def test_a_dry_run_lists_the_variants_and_computes_nothing(root):
    result = lamic_process(root, *TOY_SWEEP, "--dry-run")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "4 variants, 4 with stages to compute"
    assert "t4/bump_0p03-duration_0p2-s0: demos (missing); train-cdmp (missing); evaluate (missing)" in result.stdout
    assert not (root / "runs" / "t4").exists() or not any((root / "runs" / "t4").iterdir())


def test_a_sweep_over_seeds_alone_names_its_variants_by_the_seed(root):
    result = lamic_process(root, "sweep", "--config", "configs/toy.yaml", "--seeds", "0,3", "--name", "replicates",
                           "--until", "demos", "--dry-run")
    assert result.returncode == 0, result.stderr
    assert "replicates/s0: demos (missing)" in result.stdout and "replicates/s3: demos (missing)" in result.stdout


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def tls_files(folder: Path) -> dict[str, str]:
    """A user's TLS credentials for a cluster, as files: one self-signed certificate that is also
    its own CA (distributed's Security.temporary(), written out)."""
    from distributed import Security

    made = Security.temporary()
    files = {"ca": made.tls_ca_file, "cert": made.tls_client_cert, "key": made.tls_client_key}
    for name, text in files.items():
        (folder / f"{name}.pem").write_text(text)
        (folder / f"{name}.pem").chmod(0o600)
    return {name: str(folder / f"{name}.pem") for name in files}


def test_a_sweep_on_a_real_tls_cluster_gives_the_local_clusters_results(root, tmp_path_factory):
    """--scheduler tls://: the user's certificates from dask's configuration (here its
    DASK_DISTRIBUTED__COMM__TLS__* environment variables), as README.md says."""
    local = lamic_process(root, *TOY_SWEEP, "--workers", "2")
    assert local.returncode == 0, local.stderr
    other = tmp_path_factory.mktemp("cluster")
    shutil.copytree(root / "configs", other / "configs")
    tls = tls_files(tmp_path_factory.mktemp("tls"))
    credentials = ["--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"], "--tls-key", tls["key"]]
    port = _free_port()
    dask = str(Path(sys.executable).parent / "dask")  # the `dask` command of this environment
    started = []
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    try:
        # --no-dashboard leaves the scheduler's HTTP server on :8787 (all interfaces): a free loopback port instead
        started.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--protocol", "tls",
                                         *credentials, "--no-dashboard", "--dashboard-address", "127.0.0.1:0"], **quiet))
        address = f"tls://127.0.0.1:{port}"
        for _ in range(2):
            started.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard", *credentials], **quiet))
        from dask.distributed import Client, Security

        security = Security(tls_ca_file=tls["ca"], tls_client_cert=tls["cert"], tls_client_key=tls["key"], require_encryption=True)
        with Client(address, security=security, timeout="60s") as client:
            client.wait_for_workers(2, timeout=60)
        without = lamic_process(other, *TOY_SWEEP, "--scheduler", address,
                                env={k: v for k, v in os.environ.items() if not k.startswith("DASK_DISTRIBUTED__COMM__TLS")})
        assert without.returncode == 2 and "a tls:// scheduler needs your certificates" in without.stderr, without.stderr
        user = {"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": tls["ca"], "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": tls["cert"],
                "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": tls["key"]}
        remote = lamic_process(other, *TOY_SWEEP, "--scheduler", address, env={**os.environ, **user})
        assert remote.returncode == 0, remote.stderr
        assert f"on {address}" in remote.stdout
    finally:
        for proc in reversed(started):
            proc.terminate()
        for proc in started:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    assert all(proc.poll() is not None for proc in started)
    assert metrics(other, "t4") == metrics(root, "t4") and len(metrics(root, "t4")) == 4


def test_a_sweep_killed_half_way_computes_only_the_missing_variants_when_rerun(root, tmp_path_factory):
    grid = ["--grid", "demos.bump=0.02,0.04,0.06", "--grid", "demos.duration=0.2,0.3"]
    args = ["sweep", "--config", "configs/toy.yaml", *grid, "--until", "evaluate", "--name", "k6", "--workers", "1"]
    proc = subprocess.Popen([*LAMIC, *args], cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(list((root / "reports" / "k6").glob("*/metrics.json"))) < 2:
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its cluster's processes, at once
        proc.wait()
    done = {p.parent.name for p in (root / "reports" / "k6").glob("*/metrics.json")}
    assert 2 <= len(done) < 6
    rerun = lamic_process(root, *args)
    assert rerun.returncode == 0, rerun.stderr
    lines = {line.split("] ", 1)[1].split(":", 1)[0]: line for line in rerun.stdout.splitlines() if line.startswith("[")}
    assert len(lines) == 6
    for run, line in lines.items():
        if run.split("/")[1] in done:
            assert "fresh, nothing to do" in line, line
        else:
            assert "computed" in line and "evaluate" in line, line
    whole = tmp_path_factory.mktemp("whole")
    shutil.copytree(root / "configs", whole / "configs")
    assert lamic_process(whole, *args).returncode == 0
    assert metrics(root, "k6") == metrics(whole, "k6") and len(metrics(whole, "k6")) == 6


DASHBOARD_PORT = test_sweep_cluster.DASHBOARD_PORT
dashboard_port_busy = test_sweep_cluster.dashboard_port_busy  # the fixture: port 8787 held, as another cluster would


def test_a_failing_variant_is_reported_the_others_complete_and_the_sweep_exits_1(root, dashboard_port_busy):
    # with 8787 busy (another sweep's cluster), as on the machine where Dask's warning about it
    # was stderr's last line: lamic's summary must be, and nothing of a dashboard may reach stderr
    # a margin that every rollout leaves at its first step: a valid config whose variant fails as it runs
    # (an invalid one is refused before the cluster starts: tests/test_sweep_validation.py)
    args = ["sweep", "--config", "configs/toy.yaml", "--grid", "train_cdmp.divergence_margin=1.0,1e-6,2.0", "--until", "evaluate",
            "--name", "bad", "--workers", "2"]
    result = lamic_process(root, *args)
    assert result.returncode == 1
    assert "lamic: variant bad/divergence_margin_1em06-s0 failed: train-cdmp: " in result.stderr and "diverged" in result.stderr
    assert result.stderr.strip().splitlines()[-1] == "lamic: 1 of 3 variants failed"
    assert str(DASHBOARD_PORT) not in result.stderr and "Warning" not in result.stderr, result.stderr
    assert sorted(metrics(root, "bad")) == ["divergence_margin_1-s0", "divergence_margin_2-s0"]
    table = pd.read_csv(root / "reports" / "bad" / "summary.csv")
    failed = table[table["variant"] == "divergence_margin_1em06-s0"]
    assert len(table) == 3 and failed["status"].item() == "failed" and "diverged" in failed["error"].item()


def test_an_arm_sweep_of_obstacle_positions_computes_demos_fit_and_fuse_once(root):
    args = ["sweep", "--config", "configs/icub_transport.yaml", "--grid", "obstacle.position.0=0.29,0.33",
            "--grid", "obstacle.position.2=0.71,0.75", *SMALL, "--until", "train-cdmp", "--name", "obs", "--workers", "2"]
    result = lamic_process(root, *args)
    assert result.returncode == 0, result.stderr
    computed = {}
    for record in cache.Cache(root).entries().values():
        computed[record["stage"]] = computed.get(record["stage"], 0) + 1
    assert computed == {"demos": 1, "fit": 1, "fuse": 1, "train-cdmp": 4}
    assert "7 stages computed, 9 reused from the stage cache" in result.stdout
    runs = lamic_process(root, "runs", "--csv")
    assert runs.returncode == 0, runs.stderr
    from io import StringIO

    table = pd.read_csv(StringIO(runs.stdout))
    assert sorted(table["run"]) == sorted(f"obs/{p.name}" for p in (root / "runs" / "obs").iterdir())
