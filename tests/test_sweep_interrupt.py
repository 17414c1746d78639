"""Ctrl-C of a sweep (issue 26): the terminal sends SIGINT to the whole foreground process group,
the sweep's workers included. The sweep says so in one line and exits 130; its workers neither
print a traceback nor go on writing: the cluster is shut down and the temp file of the write
that was under way is removed."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import psutil

from pipeline.store import HOLD_ENV, TMP_MARK
from tests.conftest import LAMIC, wait_for


def alive_in_group(group: int) -> list[str]:
    """The processes of process group ``group`` that still run (a zombie has ended)."""
    out = []
    for proc in psutil.process_iter(["pid", "status", "cmdline"]):
        try:
            if os.getpgid(proc.pid) == group and proc.info["status"] != psutil.STATUS_ZOMBIE:
                out.append(f"{proc.pid} {' '.join(proc.info['cmdline'] or [])}")
        except (ProcessLookupError, psutil.NoSuchProcess):
            pass
    return out


def ignores_sigint(pid: int) -> bool:
    """Whether process ``pid`` ignores SIGINT (its SigIgn mask in /proc, Linux)."""
    for line in open(f"/proc/{pid}/status").read().splitlines():
        if line.startswith("SigIgn:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGINT - 1) & 1)
    return False


def temp_files(root) -> list[str]:
    runs = [str(p) for sub in ("runs", "reports") if (root / sub).is_dir() for p in (root / sub).rglob(f"*{TMP_MARK}*")]
    cache = [str(p) for p in (root / "runs" / ".cache").glob("tmp-*")] if (root / "runs" / ".cache").is_dir() else []
    return runs + cache


def test_ctrl_c_of_a_sweep_is_one_line_exit_130_no_temp_file_and_no_process_left(workdir):
    marker = workdir / "held"
    args = ["sweep", "--config", "configs/toy.yaml", "--grid", "demos.bump=0.03,0.06", "--until", "demos",
            "--name", "ctrl", "--workers", "1"]
    proc = subprocess.Popen([*LAMIC, *args], cwd=workdir, env={**os.environ, HOLD_ENV: str(marker)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for(marker, proc, 120)  # a worker is half-way through writing a variant's demos.h5
        assert [p.name for p in (workdir / "runs" / "ctrl").glob(f"*/demos.h5{TMP_MARK}*")]
        children = psutil.Process(proc.pid).children(recursive=True)
        assert children and all(ignores_sigint(child.pid) for child in children)  # the workers leave Ctrl-C to lamic
        os.killpg(proc.pid, signal.SIGINT)  # as the terminal does: the sweep and its workers
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130
    assert err.splitlines() == ["lamic: interrupted; the sweep's workers were stopped and their unfinished writes removed; "
                                "run it again to go on"], err
    assert temp_files(workdir) == []
    assert not (workdir / "reports" / "ctrl" / "summary.csv").exists()
    deadline = time.monotonic() + 30  # the cluster's processes end with the sweep; give them a moment to be reaped
    while alive_in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert alive_in_group(proc.pid) == []


def test_ctrl_c_of_a_sweep_on_an_existing_cluster_says_its_running_tasks_may_finish(workdir, monkeypatch):
    """lamic cannot stop another cluster's workers: the line says what is left, not that it stopped them."""
    from pipeline.experiments import sweep_cluster
    from tests.conftest import lamic

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_cluster, "connect", interrupted)
    result = lamic("sweep", "--config", "configs/toy.yaml", "--grid", "demos.bump=0.03,0.06", "--until", "demos",
                   "--scheduler", "tcp://127.0.0.1:8786", "--quiet")
    assert result.exit_code == 130
    assert result.stderr == ("lamic: interrupted; the sweep stopped; tasks already running on the cluster at "
                             "tcp://127.0.0.1:8786 may still finish their variants; run it again to go on\n")
