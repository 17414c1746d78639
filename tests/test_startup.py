"""A fast start (issue 13): what `lamic --help`, `lamic <command> --help` and `lamic status` import.

Each command runs in a fresh interpreter, which then lists the modules it loaded. No timing here
(the machine is shared and noisy): the start-up time follows from what is imported, and that is
what these tests pin. numpy, h5py, the pydantic config models, pinocchio, matplotlib, scipy,
pandas and numba are loaded only by the commands that need them, never with the CLI itself.

`lamic status` hashes every artifact of a run and of its companion runs; it does so through
h5py's low-level API (pipeline.store.lowlevel.Reader), and the last tests hold that reader to exactly
what h5py's high-level calls give.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from pipeline import store
from pipeline.experiments import runner
from pipeline.store import Data, write_artifact
from pipeline.store.hashing import content_hash
from pipeline.store.lowlevel import Reader, plain
from pipeline.config import load_config, section_dump
from pipeline.stages import TOY

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "h5py", "pydantic", "scipy", "pandas", "matplotlib", "pinocchio", "numba")
# pipeline modules a command loads only to compute: the runner, the store, the config models
# (pydantic), the stage modules, the numerical core, the reports, the robot models
COMPUTING = ("pipeline.experiments.runner", "pipeline.store", "pipeline.config", "pipeline.core", "pipeline.report",
             "pipeline.robots", "pipeline.experiments.compare", "pipeline.experiments.baseline", "pipeline.verdicts")

# Runs the CLI as the console script does, then prints, as its last line, the top-level
# packages and the pipeline modules the process has loaded.
_AUDIT = """
import sys
sys.argv = ["lamic", *sys.argv[1:]]
from cli.main import main
code = None
try:
    main()
except SystemExit as exit:
    code = exit.code
print(repr((code, sorted({m.split(".")[0] for m in sys.modules}), sorted(m for m in sys.modules if m.startswith("pipeline")))))
"""


def run_audited(*args: str, cwd: Path = REPO) -> tuple[int, str, set[str], set[str]]:
    """Run ``lamic *args`` in a fresh interpreter: exit code, stdout, top-level packages loaded,
    pipeline modules loaded."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONSTARTUP"}
    proc = subprocess.run([sys.executable, "-c", _AUDIT, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    *out, last = proc.stdout.splitlines()
    code, packages, modules = ast.literal_eval(last)
    return code, "\n".join(out), set(packages), set(modules)


def computing(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if m.startswith(COMPUTING))


def test_importing_the_cli_loads_no_numerics_and_no_config_models():
    code = "import sys, cli.main; print(repr(sorted(sys.modules)))"
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    loaded = set(ast.literal_eval(proc.stdout.strip()))
    assert sorted(m for m in HEAVY if m in loaded) == []
    assert computing(loaded) == []
    assert "importlib.metadata" not in loaded  # pipeline.__version__ is looked up on first use


def test_help_loads_no_numerics_and_no_config_models():
    code, out, packages, modules = run_audited("--help")
    assert code == 0 and "status" in out and "learn-hyper" in out
    assert sorted(m for m in HEAVY if m in packages) == []
    assert computing(modules) == []


@pytest.mark.parametrize("command", ["run", "status", "learn-hyper", "demos", "compare", "baseline"])
def test_a_command_s_help_loads_no_numerics(command):
    code, out, packages, modules = run_audited(command, "--help")
    assert code == 0 and "Usage" in out
    # pydantic is typer's own: it builds the options' validators with it
    assert sorted(m for m in HEAVY if m in packages and m != "pydantic") == []
    assert computing(modules) == []


def test_version_loads_no_numerics():
    code, out, packages, modules = run_audited("--version")
    assert code == 0 and out.startswith("lamic ")
    assert sorted(m for m in HEAVY if m in packages) == []
    assert computing(modules) == []


def test_status_loads_the_store_and_the_config_but_no_stage_core_robot_or_plotting(tmp_path):
    (tmp_path / "configs").mkdir()
    for name in ("toy.yaml", "toy_straight.yaml"):
        shutil.copy(REPO / "configs" / name, tmp_path / "configs" / name)
    config = load_config(tmp_path / "configs" / "toy.yaml")
    demos = TOY[0]
    write_artifact(
        tmp_path / "runs" / config.run.name / demos.output,
        stage=demos.name,
        config=section_dump(config, demos.sections),
        inputs={},
        seed=config.run.seed,
        datasets={"t": Data(np.linspace(0.0, 1.0, 5), "s"), "x": Data(np.ones((5, 2)), "m"), "n": Data(np.int64(5), "1")},
        attrs=runner.code_attrs(demos),
    )
    code, out, packages, modules = run_audited("status", "--config", "configs/toy.yaml", cwd=tmp_path)
    lines = out.splitlines()
    assert code == 0 and lines[0] == "demos        fresh"
    assert [line.split()[:2] for line in lines[1:]] == [[s.name, "missing"] for s in TOY[1:]]
    # what status needs: the config models, the store and its numerics
    assert {"numpy", "h5py", "pydantic"} <= packages
    assert {"pipeline.config", "pipeline.experiments.runner", "pipeline.store"} <= modules
    # and nothing else: no stage module, no numerical core, no robot model, no plotting
    assert sorted(m for m in ("scipy", "pandas", "matplotlib", "pinocchio", "numba") if m in packages) == []
    assert sorted(m for m in modules if m.startswith(("pipeline.stages.", "pipeline.core", "pipeline.report", "pipeline.robots"))) == [
        "pipeline.stages.base"
    ]


# --------------------------------------------------------------------------------------------
# The low-level reader `lamic status` hashes with gives what h5py's high-level calls give.


def _high_level(path: Path) -> tuple[dict, dict]:
    """The attributes and datasets as pipeline.store read them before the low-level reader."""
    with h5py.File(path, "r") as f:
        attrs = {k: plain(v) for k, v in f.attrs.items()}
        arrays = {}

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                arrays[name] = (obj[()], plain(obj.attrs.get("units", "")))

        f.visititems(visit)
    return attrs, arrays


def _low_level(path: Path) -> tuple[dict, dict]:
    with h5py.File(path, "r") as f:
        return Reader(f).attrs(), Reader(f).datasets()


def _same(a, b) -> bool:
    if isinstance(a, h5py.Empty) or isinstance(b, h5py.Empty):
        return isinstance(a, h5py.Empty) and isinstance(b, h5py.Empty) and a.dtype == b.dtype
    if isinstance(a, (np.ndarray, np.generic)) or isinstance(b, (np.ndarray, np.generic)):
        if type(a) is not type(b) or a.dtype != b.dtype or np.shape(a) != np.shape(b):
            return False
        if a.dtype.kind == "O":  # strings as Python objects: compare them, not their addresses
            return np.asarray(a).tolist() == np.asarray(b).tolist()
        return np.asarray(a).tobytes() == np.asarray(b).tobytes()
    return type(a) is type(b) and (a == b or (a != a and b != b))  # NaN == NaN here


def _assert_same_reads(path: Path) -> None:
    (attrs, arrays), (fast_attrs, fast_arrays) = _high_level(path), _low_level(path)
    assert list(fast_attrs) == list(attrs)
    for key in attrs:
        assert _same(fast_attrs[key], attrs[key]), key
    assert list(fast_arrays) == list(arrays)
    for name in arrays:
        assert _same(fast_arrays[name][0], arrays[name][0]), name
        assert _same(fast_arrays[name][1], arrays[name][1]), name


@pytest.mark.parametrize("track_order", [False, True])
def test_the_low_level_reader_reads_every_kind_of_value_as_h5py_does(tmp_path, track_order):
    path = tmp_path / "odd.h5"
    with h5py.File(path, "w", track_order=track_order) as f:
        for key, value in {
            "z_first": "text", "non_ascii": "héllo, wörld", "int": 7, "float": 0.5, "nan": float("nan"),
            "bool": True, "np_bool": np.bool_(False), "f32": np.float32(1.5), "big_endian": np.array(7, dtype=">i4"),
            "uint": np.uint16(3), "complex": 1 + 2j, "fixed_bytes": np.bytes_(b"abc"), "array": np.arange(3),
            "strings": ["a", "b"], "empty": h5py.Empty("f8"), "ü": 1,
        }.items():
            f.attrs[key] = value
        f.create_dataset("scalar", data=3.0).attrs["units"] = "m"
        f.create_dataset("int_scalar", data=np.int64(4)).attrs["units"] = np.bytes_(b"fixed")
        f.create_dataset("vector", data=np.arange(5.0)).attrs["units"] = "rad"
        f.create_dataset("big_endian", data=np.arange(5, dtype=">f4")).attrs["units"] = b"s"
        f.create_dataset("empty_rows", data=np.zeros((0, 3))).attrs["units"] = "1"
        f.create_dataset("booleans", data=np.array([True, False]))
        f.create_dataset("byte_strings", data=np.array([b"a", b"bc"]))
        f.create_dataset("complex", data=np.array([1 + 1j]))
        f.create_dataset("null", data=h5py.Empty("f8"))
        f.create_dataset("g/h/chunked", data=np.arange(100.0).reshape(10, 10), chunks=(3, 3), compression="gzip").attrs["units"] = "m"
        f.create_dataset("array_units", data=np.ones(2)).attrs["units"] = np.array([1, 2])
        f["hard"] = f["scalar"]  # one object under two names: visited once
        f["soft"] = h5py.SoftLink("/vector")  # a link, not an object: not visited
    _assert_same_reads(path)


def test_the_content_hash_and_attributes_of_a_written_artifact_are_those_h5py_reads(tmp_path):
    path = tmp_path / "a.h5"
    write_artifact(
        path, stage="demos", config={"demos": {"dt": 0.001}}, inputs={"up.h5": "abc"}, seed=3,
        datasets={"t": Data(np.linspace(0.0, 1.0, 4), "s"), "g/x": Data(np.arange(8.0).reshape(4, 2), "m"),
                  "n": Data(np.int64(5), "1"), "v": Data(np.float64(2.5), "m/s")},
        attrs={"share": 0.25, "count": 3, "ok": True, "rule": "d_min >= r", "nan": float("nan")},
        files={"reports/x/a.png": "00"},
    )
    _assert_same_reads(path)
    attrs, arrays = _high_level(path)
    art = store.Artifact(path, "demos")
    assert art.content_hash() == content_hash(attrs, arrays) == art.attrs["content_sha256"]
