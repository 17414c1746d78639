"""Bad input, case by case: exit 2, one line on stderr naming the file and the key or sample, no
traceback, and every existing artifact byte-for-byte unchanged.

Each case runs in a copy of a finished toy or arm run (the arm at a small learn-hyper size), so a
rejected command has real artifacts to damage.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import pandas as pd
import pytest

from tests.conftest import SMALL, lamic, tree_hashes

TOY = "configs/toy.yaml"
ICUB = "configs/icub_transport.yaml"


@pytest.fixture(scope="module")
def toy_run(toy_done):
    return toy_done


@pytest.fixture(scope="module")
def arm_run(icub_copy):
    root = icub_copy
    # the small learn-hyper size becomes the config's own, so that every stage is fresh
    text = (root / ICUB).read_text()
    for item in SMALL[1::2]:
        key, value = item.removeprefix("learn_hyper.").split("=")
        text = text.replace(f"\n  {key}: ", f"\n  {key}: {value}  # was ", 1)
    (root / ICUB).write_text(text)
    return root


def in_copy(run: Path, tmp_path: Path, monkeypatch) -> Path:
    work = tmp_path / "work"
    shutil.copytree(run, work)
    monkeypatch.chdir(work)
    return work


def demos_csv(work: Path, path: Path, edit=None) -> Path:
    """One demonstration of the run's demos.h5 as the documented CSV, optionally edited."""
    with h5py.File(work / "runs" / "icub_transport" / "demos.h5") as f:
        t, q = f["t"][()], f["q"][0]
        names = json.loads(f.attrs["joint_names"])
    frame = pd.DataFrame(q, columns=names)
    frame.insert(0, "t", t)
    frame.insert(0, "demo", "d0")
    (edit(frame) if edit else frame).to_csv(path, index=False)
    return path


def demos_h5(work: Path, path: Path, edit) -> Path:
    shutil.copy(work / "runs" / "icub_transport" / "demos.h5", path)
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


def truncated_copy(source: Path, path: Path) -> Path:
    path.write_bytes(source.read_bytes()[:300])
    return path


def write(path: Path, text: str) -> None:
    path.write_text(text)


def drop_complete(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        del f.attrs["complete"]


def start_of_hand(work: Path) -> list[float]:
    with h5py.File(work / "runs" / "icub_transport" / "cdmp.h5") as f:
        return f["reference/x"][0].tolist()


def then(*steps):
    """Run the set-up steps (already evaluated) and hand back the last: the command's arguments."""
    return steps[-1]


def reshape(f: h5py.File) -> None:
    q = f["q"][()]
    del f["q"]
    f.create_dataset("q", data=q[:, :, :6])


# (run, command arguments or a callable building them, fragment that must appear)
CASES = {
    # -- configs
    "malformed YAML": ("toy", lambda w: then(write(w / TOY, "run: [toy\n"), ["run", "-c", TOY]), "not valid YAML"),
    "empty config": ("toy", lambda w: then(write(w / TOY, ""), ["run", "-c", TOY]), "the config is empty"),
    "unknown key": ("toy", ["run", "-c", TOY, "--set", "train_cdmp.gain=1"], "train_cdmp.gain: Extra inputs are not permitted"),
    "wrong type": ("toy", ["run", "-c", TOY, "--set", "train_cdmp.kp=[1]"], "train_cdmp.kp: Input should be a valid number"),
    "NaN": ("toy", ["run", "-c", TOY, "--set", "obstacle.safety_radius=.nan"], "obstacle.safety_radius: Input should be a finite number"),
    "infinity": ("toy", ["run", "-c", TOY, "--set", "train_cdmp.fields.fajen.gamma=.inf"], "fajen.gamma: Input should be a finite number"),
    "zero dt": ("toy", ["run", "-c", TOY, "--set", "train_cdmp.dt=0"], "train_cdmp.dt: Input should be greater than 0"),
    "negative duration": ("toy", ["run", "-c", TOY, "--set", "demos.duration=-0.2"], "demos.duration: Input should be greater than 0"),
    "zero gain": ("toy", ["run", "-c", TOY, "--set", "train_cdmp.kp=0"], "train_cdmp.kp: Input should be greater than 0"),
    "negative eta": ("toy", ["run", "-c", TOY, "--set", "train_cdmp.fields.khatib.eta=-1"], "khatib.eta: Input should be greater than or equal to 0"),
    "negative rho0": ("toy", ["run", "-c", TOY, "--set", "train_cdmp.fields.khatib.rho0=-1"], "khatib.rho0: Input should be greater than 0"),
    "one time step": ("toy", ["run", "-c", TOY, "--set", "demos.dt=0.2"], "duration / dt must give at least 2 time steps"),
    "object tag": ("toy", lambda w: then(write(w / TOY, "run: !!python/object/apply:os.getcwd []\n"), ["run", "-c", TOY]), "could not determine a constructor"),
    "duplicate key": ("toy", lambda w: then(write(w / TOY, (w / TOY).read_text() + "\nrun: {name: toy}\n"), ["run", "-c", TOY]), "duplicate key 'run'"),
    "run name with ..": ("toy", ["run", "-c", TOY, "--set", "run.name=../toy"], "run.name: a run name is"),
    "run name with two /": ("toy", ["run", "-c", TOY, "--set", "run.name=a/b/c"], "run.name: a run name is"),
    "run name from /": ("toy", ["run", "-c", TOY, "--set", "run.name=/b"], "run.name: a run name is"),
    "inverted limits": ("toy", ["run", "-c", TOY, "--set", "robot.lower=[1.0, 1.0]", "--set", "robot.upper=[0.0, 2.0]"], "limits inverted"),
    "obstacle on the start (toy)": ("toy", ["run", "-c", TOY, "--set", "obstacle.position=[0.0, 0.0]"], "the motion would start in collision"),
    "zero GMM components": ("arm", ["fit", "-c", ICUB, "--set", "fit.components=0"], "fit.components: Input should be greater than or equal to 1"),
    "zero horizon": ("arm", ["control", "-c", ICUB, "--set", "control.horizon=0"], "control.horizon: Input should be greater than or equal to 1"),
    "zero trials": ("arm", ["learn-hyper", "-c", ICUB, "--set", "learn_hyper.trials=0"], "learn_hyper.trials: Input should be greater than or equal to 1"),
    "H larger than the samples": ("arm", ["fit", "-c", ICUB, "--set", "fit.components=500", "--force"], "too few for 500 components"),
    # -- robots
    "unknown model": ("arm", ["demos", "-c", ICUB, "--force", "--set", "robot.model=iCubMars"], "unknown model 'iCubMars'; valid models:"),
    "unknown joint": ("arm", ["demos", "-c", ICUB, "--force", "--set", "robot.locked={r_thumb_x: 0.1}"], "unknown joint 'r_thumb_x'; valid joints:"),
    "unknown frame": ("arm", ["demos", "-c", ICUB, "--force", "--set", "robot.frame=r_claw"], "unknown frame 'r_claw'; valid frames:"),
    "URDF missing": ("arm", ["demos", "-c", ICUB, "--force", "--set", "robot.model=null", "--set", "robot.urdf=gone.urdf"], "robot.urdf:"),
    "not a URDF": ("arm", lambda w: then(write(w / "configs" / "x.urdf", "hello"), ["demos", "-c", ICUB, "--force", "--set", "robot.model=null", "--set", "robot.urdf=x.urdf"]), "is not a readable URDF"),
    "obstacle on the start (arm)": ("arm", lambda w: ["train-cdmp", "-c", ICUB, "--force", "--set", f"obstacle.position={json.dumps(start_of_hand(w))}"], "the motion would start in collision"),
    # -- recorded demonstrations, CSV
    "CSV empty": ("arm", lambda w: then(write(w / "d.csv", ""), ["demos", "-c", ICUB, "--from", "d.csv"]), "d.csv: the file is empty"),
    "CSV missing column": ("arm", lambda w: then(demos_csv(w, w / "d.csv", lambda f: f.drop(columns=["r_elbow"])), ["demos", "-c", ICUB, "--from", "d.csv"]), "missing column(s) r_elbow"),
    "CSV NaN": ("arm", lambda w: then(demos_csv(w, w / "d.csv", lambda f: f.assign(r_elbow=f["r_elbow"].where(f.index != 9))), ["demos", "-c", ICUB, "--from", "d.csv"]), "demo d0, sample 9 (row 11): r_elbow is not a finite number"),
    "CSV time not increasing": ("arm", lambda w: then(demos_csv(w, w / "d.csv", lambda f: f.assign(t=f["t"].where(f.index != 4, 0.0))), ["demos", "-c", ICUB, "--from", "d.csv"]), "demo d0, sample 4 (row 6): time 0 s is not after"),
    "CSV joint beyond its limit": ("arm", lambda w: then(demos_csv(w, w / "d.csv", lambda f: f.assign(r_elbow=f["r_elbow"].where(f.index != 30, 3.0))), ["demos", "-c", ICUB, "--from", "d.csv"]), "demo d0, sample 30 (row 32): joint r_elbow = 3 rad is not inside its limits"),
    "CSV single sample": ("arm", lambda w: then(demos_csv(w, w / "d.csv", lambda f: f.iloc[:1]), ["demos", "-c", ICUB, "--from", "d.csv"]), "demo d0 has 1 sample(s)"),
    # -- recorded demonstrations and artifacts, HDF5
    "HDF5 demos of another dimension": ("arm", lambda w: then(demos_h5(w, w / "d.h5", reshape), ["demos", "-c", ICUB, "--from", "d.h5"]), "dataset 'q' has shape"),
    "HDF5 truncated": ("arm", lambda w: then(truncated_copy(w / "runs/icub_transport/demos.h5", w / "d.h5"), ["demos", "-c", ICUB, "--from", "d.h5"]), "not a readable HDF5 file"),
    "HDF5 wrong schema": ("arm", lambda w: then(demos_h5(w, w / "d.h5", lambda f: f.attrs.__setitem__("schema", 99)), ["demos", "-c", ICUB, "--from", "d.h5"]), "schema 99"),
    "HDF5 missing dataset": ("arm", lambda w: then(demos_h5(w, w / "d.h5", lambda f: f.__delitem__("qd")), ["demos", "-c", ICUB, "--from", "d.h5"]), "dataset 'qd' is missing"),
    "upstream artifact missing": ("toy", lambda w: then((w / "runs/toy/cdmp.h5").unlink(), ["evaluate", "-c", TOY]), "needs train-cdmp, which is missing"),
    "upstream artifact incomplete": ("toy", lambda w: then(drop_complete(w / "runs/toy/cdmp.h5"), ["evaluate", "-c", TOY]), "needs train-cdmp, which is incomplete"),
    "run folder unwritable": ("toy", lambda w: then(write(w / "runs" / "blocked", "a file in the run folder's place"), ["run", "-c", TOY, "--set", "run.name=blocked"]), "runs/blocked: cannot create the run folder"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_exit_2_and_changes_nothing(case, toy_run, arm_run, tmp_path, monkeypatch):
    which, args, fragment = CASES[case]
    work = in_copy(toy_run if which == "toy" else arm_run, tmp_path, monkeypatch)
    if callable(args):
        args = args(work)
    before = tree_hashes(work)
    result = lamic(*[str(a) for a in args])
    assert result.exit_code == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lamic: error: "), result.stderr
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in result.stderr
    # the line names a file: the config, the input file or the run folder
    assert any(name in lines[0] for name in (TOY, ICUB, ".csv", ".h5", "runs/")), lines[0]
    assert tree_hashes(work) == before


def test_there_are_at_least_thirty_cases():
    assert len(CASES) >= 30
