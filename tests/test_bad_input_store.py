"""The run store under bad input: freshness that a copied run folder or another icub-models wheel
cannot fool, a run lock that never follows a symlink nor truncates a file that is not lamic's, and
damaged artifacts and report files that are one line, never a traceback, a crash or a hang.

Every refusal is checked the same way (``refused``): exit status 2, exactly one line on stderr,
which names the file, no traceback, and nothing under runs/ and reports/ changed (file bytes, and
the kind of every entry that is no regular file). Each case runs in its own copy of one finished
toy run (or of an arm run up to fuse, for the model file), made once per module.
"""

from __future__ import annotations

import errno
import hashlib
import os
import re
import shutil
import signal
import socket
import stat
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np
import pytest

from pipeline.experiments import runner
from pipeline.store import TMP_MARK, Artifact, integrity
from pipeline.store.userblock import USERBLOCK
from pipeline.config import load_config
from tests.conftest import lamic, run_shipped, tree_hashes

TOY = "configs/toy.yaml"
ICUB = "configs/icub_transport.yaml"
NO_SEEDS = ("--set", "report.seeds=[]")
MODEL = "iCubGazeboV2_5"


@pytest.fixture(scope="module")
def toy_run(toy_done) -> Path:
    return toy_done


def in_copy(run: Path, tmp_path: Path, monkeypatch) -> Path:
    work = tmp_path / "work"
    shutil.copytree(run, work, symlinks=True)
    monkeypatch.chdir(work)
    return work


@contextmanager
def deadline(seconds: float = 60.0):
    """Fail, rather than hang the suite, if the block takes longer (a FIFO opened for reading)."""

    def expired(signum, frame):
        raise TimeoutError(f"the command did not finish in {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def snapshot(root: Path) -> dict[str, str]:
    """tree_hashes, and the kind of every entry under runs/ and reports/ that is no regular file
    (a FIFO, a directory or a symlink replaced by a file is a change too)."""
    out = {}
    for sub in ("runs", "reports"):
        for path in sorted((root / sub).rglob("*")):
            mode = path.lstat().st_mode
            if not stat.S_ISREG(mode):
                out[str(path.relative_to(root))] = f"mode {stat.S_IFMT(mode):o}" + (f" -> {os.readlink(path)}" if stat.S_ISLNK(mode) else "")
    try:
        out.update(tree_hashes(root))
    except PermissionError:  # an unreadable file (not as root): its mode stands for it
        pass
    return out


def refused(args: list[str], *names: str) -> str:
    """Run lamic in-process: exit 2, one stderr line naming ``names``, no traceback, nothing
    under runs/ or reports/ changed, and no temp file left. Returns the line."""
    root = Path.cwd()
    before = snapshot(root)
    with deadline():
        result = lamic(*args)
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lamic: error: "), result.stderr
    assert "Traceback" not in result.stderr
    for name in names:
        assert name in lines[0], (name, lines[0])
    after = snapshot(root)
    for new in set(after) - set(before):  # only a new run folder's lock, taken before the refusal
        assert new.endswith("/.lock") and (root / new).read_text() == str(os.getpid()), new
        del after[new]
    assert after == before
    assert not [p for sub in ("runs", "reports") for p in (root / sub).rglob(f"*{TMP_MARK}*")]
    return lines[0]


def status(*args: str) -> dict[str, str]:
    """`lamic status` in-process, which must finish, exit 0 and say nothing on stderr: each
    stage's state and reason, by stage."""
    with deadline():
        result = lamic("status", *args)
    assert result.exit_code == 0 and result.stderr == "", (result.stdout, result.stderr)
    out = {}
    for line in result.stdout.splitlines():
        name, _, rest = line.partition(" ")
        if not rest.startswith("= "):  # not a "robot.urdf = <path> (read by ...)" line
            out[name] = " ".join(rest.split())
    return out


# --------------------------------------------------------------------------------------------
# 3a. Report files are recorded relative to their run.


@pytest.mark.parametrize(("stage", "output"), [("evaluate", "metrics.h5"), ("report", "report.h5")])
def test_report_files_are_recorded_relative_to_the_run_s_report_folder(toy_run, stage, output):
    files = Artifact(toy_run / "runs" / "toy" / output, stage).files
    assert files and all(not Path(rel).is_absolute() and Path(rel).parts[0] != "reports" and "toy" not in Path(rel).parts for rel in files)
    for rel, digest in files.items():
        assert hashlib.sha256((toy_run / "reports" / "toy" / rel).read_bytes()).hexdigest() == digest
    if stage == "evaluate":
        assert files.keys() == {"metrics.json"}
    else:  # the manifest lists every report file the stage wrote, and nothing else
        assert files.keys() == {p.name for p in (toy_run / "reports" / "toy").iterdir()} - {"metrics.json"}


# --------------------------------------------------------------------------------------------
# 3b. A run folder copied or moved under another name belongs to the other run.


def _copy(work: Path, *subs: str) -> None:
    for sub in subs:
        shutil.copytree(work / sub / "toy", work / sub / "toy2", symlinks=True)


def _move(work: Path) -> None:
    for sub in ("runs", "reports"):
        (work / sub / "toy").rename(work / sub / "toy2")


def _one_artifact(work: Path) -> None:
    (work / "runs" / "toy2").mkdir()
    shutil.copy2(work / "runs" / "toy" / "demos.h5", work / "runs" / "toy2" / "demos.h5")


COPIES = {
    "cp -a runs/toy": lambda w: _copy(w, "runs"),
    "cp -a runs/toy and reports/toy": lambda w: _copy(w, "runs", "reports"),
    "mv runs/toy and reports/toy": _move,
    "symlink runs/toy2 -> toy": lambda w: os.symlink("toy", w / "runs" / "toy2"),
    "one artifact copied": _one_artifact,
}
NAMING = {
    "--set run.name": lambda w: [TOY, "--set", "run.name=toy2"],
    "a config named toy2": lambda w: ["configs/toy2.yaml"],
}


def _toy2_config(work: Path) -> None:
    text = (work / TOY).read_text()
    renamed = re.sub(r"(?m)^(\s+name:\s*)toy(\s|$)", r"\1toy2\2", text, count=1)
    assert renamed != text
    (work / "configs" / "toy2.yaml").write_text(renamed)


@pytest.mark.parametrize("naming", list(NAMING))
@pytest.mark.parametrize("copy", list(COPIES))
def test_a_run_folder_copied_under_another_name_is_stale_as_the_other_run_s(toy_run, tmp_path, monkeypatch, copy, naming):
    work = in_copy(toy_run, tmp_path, monkeypatch)
    _toy2_config(work)
    COPIES[copy](work)
    config = NAMING[naming](work)
    states = status("-c", *config)
    assert states["demos"] == "stale artifact demos.h5 belongs to run toy, not toy2: a run folder copied or renamed"
    for stage, output in (("train-cdmp", "cdmp.h5"), ("evaluate", "metrics.h5"), ("report", "report.h5")):
        if copy == "one artifact copied":
            assert states[stage].startswith("missing"), states
        else:
            assert states[stage] == f"stale artifact {output} belongs to run toy, not toy2: a run folder copied or renamed"
    refused(["train-cdmp", "-c", *config], "needs demos, which is stale", "demos.h5 belongs to run toy, not toy2")
    if copy == "one artifact copied":
        return
    refused(["evaluate", "-c", *config], "needs demos, which is stale", "belongs to run toy, not toy2")


def test_a_copied_run_once_rerun_is_fresh_and_its_original_untouched(toy_run, tmp_path, monkeypatch):
    work = in_copy(toy_run, tmp_path, monkeypatch)
    _copy(work, "runs", "reports")
    original = {k: v for k, v in tree_hashes(work).items() if "/toy/" in k}
    result = lamic("run", "-c", TOY, "--set", "run.name=toy2", "--quiet")
    assert result.exit_code == 0, result.stderr
    assert set(status("-c", TOY, "--set", "run.name=toy2").values()) == {"fresh"}
    assert Artifact(work / "runs" / "toy2" / "report.h5", "report").run == "toy2"
    assert {k: v for k, v in tree_hashes(work).items() if "/toy/" in k} == original
    assert set(status("-c", TOY).values()) == {"fresh"}


# --------------------------------------------------------------------------------------------
# 3c. The model file robot.model resolves to is a hashed input, like robot.urdf.


def _wheel(root: Path) -> Path:
    return root / "wheel" / MODEL / "model.urdf"


def _serve_wheel(monkeypatch, root: Path) -> None:
    """icub_models, as another installed wheel would resolve robot.model: to root/wheel/<model>."""
    import icub_models

    real = icub_models.get_model_file
    monkeypatch.setattr(icub_models, "get_model_file", lambda name: str(_wheel(root)) if name == MODEL else real(name))


@pytest.fixture(scope="module")
def arm_wheel(tmp_path_factory) -> Path:
    import icub_models

    root = tmp_path_factory.mktemp("wheel")
    _wheel(root).parent.mkdir(parents=True)
    shutil.copy(icub_models.get_model_file(MODEL), _wheel(root))
    with pytest.MonkeyPatch.context() as mp:
        _serve_wheel(mp, root)
        run_shipped(root, ICUB, "--until", "fuse", *NO_SEEDS)
    return root


def _limit(joint: str, which: str, value: float):
    def edit(path: Path) -> None:
        text = path.read_text()
        block = re.search(rf'<joint name="{joint}" type="revolute">.*?</joint>', text, re.S)
        changed = re.sub(rf'{which}="[^"]*"', f'{which}="{value}"', block.group(0), count=1)
        path.write_text(text.replace(block.group(0), changed))

    return edit


def _other_model(path: Path) -> None:
    import icub_models

    shutil.copy(icub_models.get_model_file("iCubGazeboV2_7"), path)


WHEELS = {
    "r_elbow upper limit": _limit("r_elbow", "upper", 1.7),
    "r_shoulder_pitch lower limit": _limit("r_shoulder_pitch", "lower", -1.5),
    "another iCub's file": _other_model,
    "one byte more": lambda p: p.write_bytes(p.read_bytes() + b"\n"),
    "no model file": lambda p: p.unlink(),
}


def test_the_resolved_model_file_is_recorded_by_its_hash(arm_wheel):
    import icub_models

    cfg = load_config(arm_wheel / ICUB, ["report.seeds=[]"])
    demos = runner.pipeline_for(cfg)["demos"]
    assert runner.model_file(cfg) == Path(icub_models.get_model_file(MODEL))  # the installed wheel's
    art = Artifact(arm_wheel / "runs" / "icub_transport" / "demos.h5", "demos")
    assert art.inputs == {str(_wheel(arm_wheel)): hashlib.sha256(_wheel(arm_wheel).read_bytes()).hexdigest()}
    assert runner.input_files(demos, cfg) == {"robot.model": Path(icub_models.get_model_file(MODEL))}
    assert runner.input_files(runner.pipeline_for(cfg)["fit"], cfg) == {}  # fit reads no robot


@pytest.mark.parametrize("wheel", list(WHEELS))
def test_another_icub_models_wheel_makes_the_stages_that_read_the_robot_stale(arm_wheel, tmp_path, monkeypatch, wheel):
    in_copy(arm_wheel, tmp_path, monkeypatch)
    _serve_wheel(monkeypatch, arm_wheel)  # the wheel the run was made with, installed as it was
    model = _wheel(arm_wheel)
    config = ["-c", ICUB, *NO_SEEDS]
    before = status(*config)
    assert [before[s] for s in ("demos", "fit", "fuse")] == ["fresh"] * 3
    installed = model.read_bytes()
    try:
        WHEELS[wheel](model)  # another version of the wheel, at the same place
        after = status(*config)
        assert after["demos"] == f"stale input file {model} changed or is missing"
        assert after["fit"] == after["fuse"] == "stale upstream demos is stale"
        refused(["fit", *config], "needs demos, which is stale", f"input file {model} changed or is missing")
        if wheel == "no model file":
            refused(["demos", *config], f"robot.model: {model} does not exist")
    finally:
        model.write_bytes(installed)
    assert [status(*config)[s] for s in ("demos", "fit", "fuse")] == ["fresh"] * 3


# --------------------------------------------------------------------------------------------
# 4. The run lock: never through a symlink, never truncating a file that is not lamic's.


def _victim(work: Path) -> Path:
    path = work / "victim.txt"
    path.write_text("a file that is not lamic's\n")
    return path


def _socket(path: Path) -> None:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.bind(str(path))
    except OSError as err:  # a path too long for a socket address
        pytest.skip(f"cannot bind a socket at {path}: {err}")
    finally:
        sock.close()


LOCKS = {
    "symlink to another file": lambda w, lock: os.symlink(_victim(w), lock),
    "symlink to nowhere": lambda w, lock: os.symlink(w / "nowhere.txt", lock),
    "symlink to /dev/null": lambda w, lock: os.symlink("/dev/null", lock),
    "hard link to another file": lambda w, lock: os.link(_victim(w), lock),
    "FIFO": lambda w, lock: os.mkfifo(lock),
    "directory": lambda w, lock: lock.mkdir(),
    "socket": lambda w, lock: _socket(lock),
    "a file holding no pid": lambda w, lock: lock.write_text("my notes\n"),
    "a file larger than a pid": lambda w, lock: lock.write_text("7" * 100),
}


@pytest.mark.parametrize("kind", list(LOCKS))
def test_a_lock_that_is_not_lamic_s_is_refused_and_left_alone(toy_run, tmp_path, monkeypatch, kind):
    work = in_copy(toy_run, tmp_path, monkeypatch)
    lock = work / "runs" / "toy" / ".lock"
    lock.unlink()
    LOCKS[kind](work, lock)
    victim = work / "victim.txt"
    kept = victim.read_bytes() if victim.exists() else None
    line = refused(["run", "-c", TOY], "runs/toy/.lock")
    assert "remove it" in line
    assert (victim.read_bytes() if victim.exists() else None) == kept  # never truncated nor written
    assert not (work / "nowhere.txt").exists()  # never created through the symlink


def test_a_lock_left_by_an_earlier_holder_is_taken_and_holds_this_pid(toy_run, tmp_path, monkeypatch):
    work = in_copy(toy_run, tmp_path, monkeypatch)
    lock = work / "runs" / "toy" / ".lock"
    lock.write_text("4194304")
    paths = runner.Paths(work, "toy")
    with runner.locked(paths):
        assert lock.read_text() == str(os.getpid())


# --------------------------------------------------------------------------------------------
# 5. Damaged files are one line: an artifact or a report file.


def _signature(sig: bytes, nth: int = 0):
    """Overwrite the nth HDF5 structure signature ``sig`` (a B-tree, a heap, a symbol table node)."""

    def damage(path: Path) -> None:
        data = bytearray(path.read_bytes())
        at = -1
        for _ in range(nth + 1):
            at = data.index(sig, at + 1)
        data[at:at + 4] = b"\xff\xfe\xfd\xfc"
        path.write_bytes(bytes(data))

    return damage


def _object_header(name: str):
    """Overwrite the start of the object header of dataset ``name`` (version, message count)."""

    def damage(path: Path) -> None:
        with h5py.File(path, "r") as f:
            at = f.userblock_size + h5py.h5o.get_info(f[name].id).addr
        data = bytearray(path.read_bytes())
        data[at:at + 8] = b"\xff" * 8
        path.write_bytes(bytes(data))

    return damage


def _attribute_message(key: str):
    """Overwrite the bytes after an attribute's name in its header message (its type and shape)."""

    def damage(path: Path) -> None:
        data = bytearray(path.read_bytes())
        at = data.index(key.encode() + b"\0") + len(key) + 1
        at += -at % 8  # the name is padded to 8 bytes
        data[at:at + 12] = b"\xff" * 12
        path.write_bytes(bytes(data))

    return damage


def _set_attr(key: str, value, dataset: str | None = None):
    def damage(path: Path) -> None:
        with h5py.File(path, "r+") as f:
            (f[dataset] if dataset else f).attrs[key] = value

    return damage


def _replace(make):
    def damage(path: Path) -> None:
        path.unlink()
        make(path)

    return damage


def _chr_device(path: Path) -> None:
    os.symlink("/dev/zero", path)


# damage of runs/toy/cdmp.h5 (stage train-cdmp, read by evaluate)
ARTIFACT_DAMAGE = {
    "flipped B-tree signature": _signature(b"TREE"),
    "flipped local heap signature": _signature(b"HEAP"),
    "flipped symbol table signature": _signature(b"SNOD", 1),
    "flipped global heap (string attributes)": _signature(b"GCOL"),
    "flipped object header": _object_header("dmp/weights"),
    "flipped attribute message (content_sha256)": _attribute_message("content_sha256"),
    "flipped attribute message (seed)": _attribute_message("seed"),
    "array as complete": _set_attr("complete", np.array([True, True])),
    "array as schema": _set_attr("schema", np.array([1, 1])),
    "array as stage": _set_attr("stage", np.array([b"train-cdmp", b"x"])),
    "array as seed": _set_attr("seed", np.array([0, 1])),
    "array as content_sha256": _set_attr("content_sha256", np.array([b"ab", b"cd"])),
    "array as config": _set_attr("config", np.array([1.0, 2.0])),
    "array as lamic_version": _set_attr("lamic_version", np.arange(3)),
    "array as run": _set_attr("run", np.arange(3)),
    "number as inputs": _set_attr("inputs", 5),
    "text as seed": _set_attr("seed", "zero"),
    "invalid JSON as config": _set_attr("config", "{"),
    "JSON list as inputs": _set_attr("inputs", "[1, 2]"),
    "array as units": _set_attr("units", np.arange(2), "dmp/goal"),
    "truncated": lambda p: p.write_bytes(p.read_bytes()[:2000]),
    "empty": lambda p: p.write_bytes(b""),
    "not HDF5": lambda p: p.write_bytes(b"\x00garbage" * 1000),
    "directory": _replace(lambda p: p.mkdir()),
    "FIFO": _replace(os.mkfifo),
    "socket": _replace(_socket),
    "symlink to a character device": _replace(_chr_device),
    "unreadable": "unreadable",
}
# damage of reports/toy/metrics.json (listed by evaluate's metrics.h5, read by report)
REPORT_DAMAGE = {
    "directory": _replace(lambda p: p.mkdir()),
    "FIFO": _replace(os.mkfifo),
    "socket": _replace(_socket),
    "symlink to a character device": _replace(_chr_device),
    "unreadable": "unreadable",
    "truncated": lambda p: p.write_bytes(p.read_bytes()[:10]),
}


def _unreadable(path: Path, monkeypatch) -> None:
    """chmod 000; as root, which reads such a file anyway, the OS's refusal is simulated instead:
    os.open of that file fails with EACCES, as it would for another user."""
    if os.geteuid() != 0:
        path.chmod(0)
        return
    real = os.open

    target = os.path.abspath(path)

    def refusing(file, flags, *args, **kwargs):
        if not isinstance(file, int) and os.path.abspath(os.fsdecode(file)) == target:
            raise PermissionError(errno.EACCES, "Permission denied", os.fsdecode(file))
        return real(file, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", refusing)


def _damage(path: Path, kind, monkeypatch) -> None:
    if kind == "unreadable":
        _unreadable(path, monkeypatch)
    else:
        kind(path)


@pytest.fixture
def restore_modes(tmp_path):
    yield
    for path in tmp_path.rglob("*"):  # so that tmp_path can be removed (not as root)
        if not path.is_symlink():
            try:
                path.chmod(0o755)
            except OSError:
                pass


@pytest.mark.parametrize("kind", list(ARTIFACT_DAMAGE))
def test_a_damaged_artifact_is_one_line_and_status_never_blocks(toy_run, tmp_path, monkeypatch, restore_modes, kind):
    work = in_copy(toy_run, tmp_path, monkeypatch)
    path = work / "runs" / "toy" / "cdmp.h5"
    _damage(path, ARTIFACT_DAMAGE[kind], monkeypatch)
    states = status("-c", TOY)
    assert states["train-cdmp"].split()[0] in ("incomplete", "stale"), states
    assert "cdmp.h5" in states["train-cdmp"]
    assert states["evaluate"] == f"stale upstream train-cdmp is {states['train-cdmp'].split()[0]}"
    assert states["demos"] == "fresh"
    line = refused(["evaluate", "-c", TOY], "needs train-cdmp", "cdmp.h5")
    if states["train-cdmp"].startswith("incomplete"):
        assert "damaged" in line or "not a readable HDF5 file" in line


@pytest.mark.parametrize("kind", list(REPORT_DAMAGE))
def test_a_damaged_report_file_is_one_line_and_status_never_blocks(toy_run, tmp_path, monkeypatch, restore_modes, kind):
    work = in_copy(toy_run, tmp_path, monkeypatch)
    path = work / "reports" / "toy" / "metrics.json"
    _damage(path, REPORT_DAMAGE[kind], monkeypatch)
    states = status("-c", TOY)
    assert states["evaluate"].startswith("stale reports/toy/metrics.json"), states
    assert states["report"] == "stale upstream evaluate is stale"
    refused(["report", "-c", TOY], "needs evaluate, which is stale", "reports/toy/metrics.json")


@pytest.mark.parametrize("kind", ["flipped object header", "array as seed", "not HDF5", "FIFO", "socket", "unreadable"])
def test_a_damaged_artifact_is_replaced_by_rerunning_its_stage(toy_run, tmp_path, monkeypatch, restore_modes, kind):
    work = in_copy(toy_run, tmp_path, monkeypatch)
    path = work / "runs" / "toy" / "cdmp.h5"
    _damage(path, ARTIFACT_DAMAGE[kind], monkeypatch)
    with deadline():
        result = lamic("train-cdmp", "-c", TOY, "--force", "--quiet")
    assert result.exit_code == 0, result.stderr
    monkeypatch.undo()  # os.open as it is, for the checks
    monkeypatch.chdir(work)
    assert status("-c", TOY)["train-cdmp"] == "fresh"


@pytest.mark.parametrize(("where", "stage"), [("runs/toy/cdmp.h5", "train-cdmp"), ("reports/toy/metrics.json", "evaluate"),
                                              ("reports/toy/table1.md", "report")])
def test_a_directory_in_the_place_of_an_output_is_refused_before_anything_is_published(toy_run, tmp_path, monkeypatch, where, stage):
    work = in_copy(toy_run, tmp_path, monkeypatch)
    (work / where).unlink()
    (work / where).mkdir()
    (work / where / "inside").write_text("kept")
    refused([stage, "-c", TOY, "--force"], where, "remove the directory")


def test_an_artifact_that_crashes_or_hangs_hdf5_is_damaged_not_a_crash_or_a_hang(toy_run, tmp_path, monkeypatch):
    """A file lamic did not write as it is (its user block's digest does not match) is parsed in
    a forked copy first: the copy's crash, or its hang past SANDBOX_SECONDS, is one line."""
    work = in_copy(toy_run, tmp_path, monkeypatch)
    path = work / "runs" / "toy" / "cdmp.h5"
    with h5py.File(path, "r+") as f:  # edited: its bytes are no longer those lamic wrote
        f.attrs["note"] = "edited"
    real = integrity._sandbox_read
    ours = lambda p: Path(p).resolve() == path  # noqa: E731
    monkeypatch.setattr(integrity, "_sandbox_read", lambda p: os.kill(os.getpid(), signal.SIGSEGV) if ours(p) else real(p))
    line = refused(["evaluate", "-c", TOY], "cdmp.h5: damaged (HDF5 crashed reading it (SIGSEGV))")
    assert "(HDF5 crashed reading it (SIGSEGV)); rerun stage train-cdmp)" in line
    monkeypatch.setattr(integrity, "SANDBOX_SECONDS", 0.5)
    monkeypatch.setattr(integrity, "_sandbox_read", lambda p: os.kill(os.getpid(), signal.SIGSTOP) if ours(p) else real(p))
    refused(["evaluate", "-c", TOY], "cdmp.h5: damaged (HDF5 did not finish reading it in 0.5 s)")
    monkeypatch.setattr(integrity, "_sandbox_read", real)
    assert status("-c", TOY)["train-cdmp"] == "stale cdmp.h5 was modified after it was written"


def test_an_artifact_as_lamic_wrote_it_is_parsed_without_a_sandbox(toy_run, tmp_path, monkeypatch):
    monkeypatch.setattr(integrity, "_sandboxed", lambda p: pytest.fail(f"{p} was sandboxed"))
    for output, stage in (("demos.h5", "demos"), ("cdmp.h5", "train-cdmp"), ("report.h5", "report")):
        art = Artifact(toy_run / "runs" / "toy" / output, stage)
        assert art.content_hash() == art.attrs["content_sha256"]
    # and the patch is the one the readers call: an edited copy is sandboxed
    edited = tmp_path / "demos.h5"
    shutil.copy(toy_run / "runs" / "toy" / "demos.h5", edited)
    with h5py.File(edited, "r+") as f:
        f.attrs["note"] = "edited"
    with pytest.raises(pytest.fail.Exception, match="demos.h5 was sandboxed"):
        Artifact(edited, "demos")


def test_single_byte_flips_across_an_artifact_s_metadata_are_a_status_line_never_a_crash(toy_run, tmp_path, monkeypatch):
    """A sample of single-byte flips outside the raw data of metrics.h5: each is fresh (a byte
    nothing reads), stale (modified, or a provenance attribute changed) or incomplete (damaged),
    and the consumer refuses it in one line."""
    work = in_copy(toy_run, tmp_path, monkeypatch)
    path = work / "runs" / "toy" / "metrics.h5"
    original = path.read_bytes()
    with h5py.File(path, "r") as f:
        raw = []
        f.visititems(lambda n, o: raw.append((f.userblock_size + o.id.get_offset(), o.id.get_storage_size()))
                     if isinstance(o, h5py.Dataset) and o.id.get_offset() is not None else None)
    metadata = [i for i in range(USERBLOCK, len(original)) if not any(a <= i < a + n for a, n in raw)]
    for at in metadata[:: max(1, len(metadata) // 24)]:
        flipped = bytearray(original)
        flipped[at] ^= 0xFF
        path.write_bytes(bytes(flipped))
        state = status("-c", TOY)["evaluate"]
        assert state.split()[0] in ("fresh", "stale", "incomplete"), (at, state)
        if state.startswith("incomplete"):
            assert "metrics.h5: " in state, (at, state)
        if state != "fresh":
            refused(["report", "-c", TOY], "needs evaluate, which is", TOY)
