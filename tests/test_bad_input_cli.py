"""Bad input at the CLI's edges: `lamic compare`'s two file formats, `lamic demos --from` with
`--set`, and refusals that used to print numpy warnings or tracebacks before their one line.

Every refusal: exit status 2, exactly one short line on stderr, starting ``lamic: error: `` and
naming the file and the key path, no traceback, and (for compare) nothing on stdout.
"""

from __future__ import annotations

import copy
import csv
import errno
import json
import math
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from cli.guard import MAX_ERROR, guarded as _guarded
from pipeline.experiments import baseline as baseline_rule
from pipeline.experiments import compare
from pipeline.errors import LamicError
from tests.conftest import LAMIC, REPO, lamic

SHIPPED = REPO / "reports" / "baseline" / "toy.json"
ICUB = "configs/icub_transport.yaml"


def refused(result, name: str, *fragments: str, stdout_empty: bool = True) -> str:
    """The one line of a refusal, checked; ``name`` (a file) and every fragment must be in it."""
    stderr = result.stderr
    assert result.exit_code == 2, (result.exit_code, result.stdout[-500:], stderr[-2000:], result.exception)
    assert "Traceback" not in stderr and "Warning" not in stderr, stderr[-2000:]
    lines = stderr.strip("\n").splitlines()
    assert len(lines) == 1, stderr[-2000:]
    line = lines[0]
    assert line.startswith("lamic: error: "), line
    assert len(stderr) < 500, line
    assert name in line, line
    for fragment in fragments:
        assert fragment in line, (fragment, line)
    if stdout_empty:
        assert result.stdout == "", result.stdout
    return line


# --- compare: both formats, every level ---------------------------------------------------------


def good_baseline() -> dict:
    """The shipped toy baseline, as `lamic baseline` wrote it."""
    return json.loads(SHIPPED.read_text())


def good_metrics() -> dict:
    """A metrics file as evaluate writes it, within the shipped baseline everywhere."""
    metrics = {name: entry["mean"] for name, entry in good_baseline()["metrics"].items()}
    verdict = {"claim": "c", "n": 101, "op": ">", "statistic": "s", "threshold": 1.0, "unit": "", "value": 1.1, "verdict": "holds"}
    return {"metrics": metrics, "verdicts": [verdict], "flags": []}


M = "goal_error_fajen"  # a metric of both
DEEP = 100_000


def at(*keys, value):
    """An edit setting data[k1][k2]... = value (deleting the key if value is DELETE)."""

    def edit(data):
        node = data
        for key in keys[:-1]:
            node = node[key]
        if value is DELETE:
            del node[keys[-1]]
        else:
            node[keys[-1]] = copy.deepcopy(value)
        return data

    return edit


DELETE = object()
BIG = int("9" * 401)  # beyond the float range: float(BIG) overflows


def raw(text):
    """An edit replacing the whole file with ``text`` (str) or bytes."""
    return lambda data: text


# A JSON text with an integer literal of 401 (or 5000) digits; json.dumps writes such ints as they are.
def with_literal(*keys, literal: str):
    def edit(data):
        at(*keys, value="@@LITERAL@@")(data)
        return json.dumps(data).replace('"@@LITERAL@@"', literal)

    return edit


# Malformed in either file (the file's own level): (id, edit, fragments of the line)
FILE_LEVEL = [
    ("not JSON", raw("{not json"), ["not a readable JSON file"]),
    ("empty", raw(""), ["not a readable JSON file"]),
    ("truncated", raw('{"metrics": {"a": 1'), ["not a readable JSON file"]),
    ("a list", raw("[1, 2]"), ["expected a JSON object"]),
    ("a string", raw('"metrics"'), ["expected a JSON object"]),
    ("null", raw("null"), ["expected a JSON object"]),
    ("a number", raw("5"), ["expected a JSON object"]),
    ("deep arrays", raw('{"metrics": ' + "[" * DEEP + "]" * DEEP + "}"), ["nested more than"]),
    ("deep objects", raw('{"a": ' * DEEP + "1" + "}" * DEEP), ["nested more than"]),
    ("unclosed deep", raw("[" * DEEP), ["not a readable JSON file"]),
    ("nested 100 below recursion", raw('{"metrics": {}, "params": ' + '{"a": ' * 100 + "1" + "}" * 100 + "}"), ["params.a.a", "nested more than 64"]),
    ("huge", raw('{"metrics": {}, "params": {"pad": "' + "x" * (11 * 1024 * 1024) + '"}}'), ["bytes", "at most"]),
    ("not UTF-8", raw(b'{"metrics": {"r\xe9": 1}}'), ["not UTF-8"]),
    ("UTF-16", raw('{"metrics": {}}'.encode("utf-16")), ["not UTF-8"]),
    ("duplicate key", raw('{"metrics": {"a": 1.0, "a": 2.0}}'), ["'a'", "twice"]),
    ("5000-digit integer", raw('{"metrics": {"a": 1' + "0" * 5000 + "}}"), ["more than", "digits"]),
]

# Malformed metrics files (the NEW side, and any side by side)
METRICS_CASES = [
    ("metrics a number", at("metrics", value=5), ["'metrics' must be an object"]),
    ("metrics a list", at("metrics", value=[1.0]), ["'metrics' must be an object"]),
    ("metrics null", at("metrics", value=None), ["'metrics' must be an object"]),
    ("value a string", at("metrics", M, value="0.1"), [f"metric '{M}'", "finite number"]),
    ("value true", at("metrics", M, value=True), [f"metric '{M}'"]),
    ("value null", at("metrics", M, value=None), [f"metric '{M}'"]),
    ("value a list [value, unit]", at("metrics", M, value=[0.1, "m"]), [f"metric '{M}'"]),
    ("value an object", at("metrics", M, value={"value": 0.1}), [f"metric '{M}'"]),
    ("value NaN", at("metrics", M, value=math.nan), [f"metric '{M}'", "finite"]),
    ("value Infinity", at("metrics", M, value=math.inf), [f"metric '{M}'", "finite"]),
    ("value -Infinity", at("metrics", M, value=-math.inf), [f"metric '{M}'", "finite"]),
    ("value 1e400", with_literal("metrics", M, literal="1e400"), [f"metric '{M}'", "finite"]),
    ("value 401 digits", at("metrics", M, value=BIG), [f"metric '{M}'", "too large for a float"]),
    ("value -401 digits", at("metrics", M, value=-BIG), [f"metric '{M}'", "too large for a float"]),
    ("name empty", at("metrics", "", value=1.0), ["metrics", "metric name"]),
    ("name with a newline", at("metrics", "a\nb", value=1.0), ["metrics", "metric name", "a\\nb"]),
    ("name with an escape", at("metrics", "\x1b[31mred", value=1.0), ["metric name"]),
    ("name too long", at("metrics", "x" * 300, value=1.0), ["metric name", "1 to 200"]),
    ("verdicts a number", at("verdicts", value=5), ["verdicts", "expected a list"]),
    ("verdicts an object", at("verdicts", value={"a": 1}), ["verdicts", "expected a list"]),
    ("flags a string", at("flags", value="x"), ["flags", "expected a list"]),
    ("params a number", at("params", value=5), ["params", "expected an object"]),
    ("params a list", at("params", value=[1]), ["params", "expected an object"]),
    ("unknown key tolerances: 5", at("tolerances", value=5), ["tolerances", "not a key of a metrics file"]),
    ("unknown key tolerances: {default: 5}", at("tolerances", value={"default": 5}), ["tolerances", "not a key"]),
    ("flat: a string", raw('{"rmse": "high"}'), ["metric 'rmse'"]),
    ("flat: 401 digits", raw('{"rmse": ' + "9" * 401 + "}"), ["metric 'rmse'", "too large"]),
    ("flat: an object", raw('{"tolerances": {"default": 5}}'), ["metric 'tolerances'"]),
]

E = f"metrics.{M}"
BASELINE_CASES = [
    ("unknown key tolerances: 5", at("tolerances", value=5), ["tolerances", "not a key of a baseline file"]),
    ("unknown key tolerances: {default: 5}", at("tolerances", value={"default": 5}), ["tolerances", "not a key of a baseline file"]),
    ("made a number", at("made", value=5), ["made", "expected an object"]),
    ("made a list", at("made", value=[]), ["made", "expected an object"]),
    ("made.configs a string", at("made", "configs", value="c.yaml"), ["made.configs", "list of strings"]),
    ("made.seeds strings", at("made", "seeds", value=["0"]), ["made.seeds", "list of integers"]),
    ("made.seeds booleans", at("made", "seeds", value=[True]), ["made.seeds"]),
    ("made.commit a number", at("made", "commit", value=5), ["made.commit"]),
    ("made.machine a list", at("made", "machine", value=["cpu"]), ["made.machine"]),
    ("made.machine.cpu a number", at("made", "machine", "cpu", value=5), ["made.machine"]),
    ("made.date null", at("made", "date", value=None), ["made.date"]),
    ("made unknown key", at("made", "tolerances", value=5), ["made.tolerances", "not a key"]),
    ("rule a number", at("rule", value=5), ["rule", "expected a string"]),
    ("params a string", at("params", value="kp=400"), ["params", "expected an object"]),
    ("no metrics", at("metrics", value={}), ["metrics", "at least one metric"]),
    ("entry a number", at("metrics", M, value=5), [E, "expected an object"]),
    ("entry a list", at("metrics", M, value=[0.1, 0.2]), [E, "expected an object"]),
    ("entry null", at("metrics", M, value=None), [E, "expected an object"]),
    ("entry unknown key", at("metrics", M, "tolerances", value={"default": 5}), [f"{E}.tolerances", "not a key of a baseline metric"]),
    *[(f"entry without {key}", at("metrics", M, key, value=DELETE), [E, f"missing '{key}'"]) for key in ("mean", "std", "n", "better", "tolerance", "gated")],
    ("mean a string", at("metrics", M, "mean", value="0.1"), [f"{E}.mean", "finite number"]),
    ("mean true", at("metrics", M, "mean", value=True), [f"{E}.mean"]),
    ("mean null", at("metrics", M, "mean", value=None), [f"{E}.mean"]),
    ("mean NaN", at("metrics", M, "mean", value=math.nan), [f"{E}.mean", "finite"]),
    ("mean Infinity", at("metrics", M, "mean", value=math.inf), [f"{E}.mean", "finite"]),
    ("mean 401 digits", at("metrics", M, "mean", value=BIG), [f"{E}.mean", "too large for a float"]),
    ("std negative", at("metrics", M, "std", value=-1.0), [E, "std and tolerance must be >= 0"]),
    ("std an object", at("metrics", M, "std", value={"default": 5}), [f"{E}.std"]),
    ("tolerance negative", at("metrics", M, "tolerance", value=-1e-300), [E, ">= 0"]),
    ("tolerance an object", at("metrics", M, "tolerance", value={"default": 5}), [f"{E}.tolerance", "finite number"]),
    ("tolerance a list", at("metrics", M, "tolerance", value=[0.1]), [f"{E}.tolerance"]),
    ("tolerance 401 digits", at("metrics", M, "tolerance", value=BIG), [f"{E}.tolerance", "too large"]),
    ("tolerance -Infinity", at("metrics", M, "tolerance", value=-math.inf), [f"{E}.tolerance"]),
    ("n zero", at("metrics", M, "n", value=0), [E, "n a positive integer"]),
    ("n a float", at("metrics", M, "n", value=10.0), [E, "n a positive integer"]),
    ("n true", at("metrics", M, "n", value=True), [E, "n a positive integer"]),
    ("n a string", at("metrics", M, "n", value="10"), [E, "n a positive integer"]),
    ("n 401 digits", at("metrics", M, "n", value=BIG), [f"{E}.n", "401 digits", "at most"]),
    ("gated 1", at("metrics", M, "gated", value=1), [E, "gated must be true or false"]),
    ("gated a string", at("metrics", M, "gated", value="true"), [E, "gated must be true or false"]),
    ("better up", at("metrics", M, "better", value="up"), [f"{E}.better", "lower, higher, none"]),
    ("better a number", at("metrics", M, "better", value=5), [f"{E}.better"]),
    ("better a list", at("metrics", M, "better", value=["lower"]), [f"{E}.better"]),
    ("better a long string", at("metrics", M, "better", value="x" * 100_000), [f"{E}.better"]),
    ("scale exp", at("metrics", M, "scale", value="exp"), [f"{E}.scale", "linear, log"]),
    ("scale an object", at("metrics", M, "scale", value={"default": "log"}), [f"{E}.scale"]),
    ("log scale, mean 1000", lambda d: at("metrics", M, value={**d["metrics"][M], "scale": "log", "mean": 1000.0})(d), [f"{E}.mean", "log scale"]),
    ("log scale, tolerance 1000", lambda d: at("metrics", M, value={**d["metrics"][M], "scale": "log", "tolerance": 1000.0})(d), [f"{E}.tolerance", "log scale"]),
    ("deterministic a string", at("metrics", M, "deterministic", value="yes"), [f"{E}.deterministic"]),
    ("k a string", at("metrics", M, "k", value="2.1"), [f"{E}.k"]),
    ("k Infinity", at("metrics", M, "k", value=math.inf), [f"{E}.k", "finite"]),
    ("metric name with a newline", lambda d: at("metrics", "a\nb", value=d["metrics"][M])(d), ["metric name", "a\\nb"]),
    ("metric name empty", lambda d: at("metrics", "", value=d["metrics"][M])(d), ["metric name"]),
]


def write_case(path: Path, data) -> Path:
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


@pytest.fixture
def pair(tmp_path):
    new = write_case(tmp_path / "new.json", good_metrics())
    base = write_case(tmp_path / "base.json", good_baseline())
    return tmp_path, new, base


def test_the_good_files_compare_cleanly(pair):
    """The validation refuses nothing the pipeline writes: evaluate's format, the shipped
    baselines, and a baseline as pipeline.experiments.baseline.document builds it."""
    tmp_path, new, base = pair
    result = lamic("compare", str(new), str(base))
    assert result.exit_code == 0 and result.stderr == "", result.stderr
    assert set(line.split()[-1] for line in result.stdout.splitlines()[1:] if not line.startswith("params")) == {"within"}
    for shipped in sorted((REPO / "reports" / "baseline").glob("*.json")):
        assert compare.read_baseline(shipped)
        assert lamic("compare", str(shipped), str(shipped), str(new)).exit_code == 0
    samples = {s: {"final_cost_mean": 1.0 + 0.1 * s, "min_obstacle_distance": 0.05, "learned_gamma": 3.0} for s in range(4)}
    built = write_case(tmp_path / "built.json", baseline_rule.document(samples, ["c.yaml"], {"fit": {"components": 5}}, "abc"))
    assert set(compare.read_baseline(built)) == {"final_cost_mean", "min_obstacle_distance", "learned_gamma"}


@pytest.mark.parametrize("case", FILE_LEVEL + METRICS_CASES, ids=lambda c: c[0])
def test_a_malformed_metrics_file_is_refused_naming_file_and_key(pair, case):
    _, new, base = pair
    _, edit, fragments = case
    write_case(new, edit(good_metrics()))
    refused(lamic("compare", str(new), str(base)), f"lamic: error: {new}: ", *fragments)


@pytest.mark.parametrize("case", FILE_LEVEL + BASELINE_CASES, ids=lambda c: c[0])
def test_a_malformed_baseline_is_refused_naming_file_and_key(pair, case):
    _, new, base = pair
    _, edit, fragments = case
    write_case(base, edit(good_baseline()))
    refused(lamic("compare", str(new), str(base)), f"lamic: error: {base}: ", *fragments)


SIDE_BY_SIDE = [c for c in FILE_LEVEL if c[0] in ("not JSON", "deep arrays", "huge", "not UTF-8")] + [
    c for c in METRICS_CASES if c[0] in ("value 401 digits", "value NaN", "unknown key tolerances: 5", "verdicts a number", "name with a newline")
] + [("baseline: " + c[0], c[1], c[2], "baseline") for c in BASELINE_CASES
     if c[0] in ("unknown key tolerances: {default: 5}", "tolerance an object", "mean 401 digits", "log scale, mean 1000", "n 401 digits", "made a number")]


@pytest.mark.parametrize("case", SIDE_BY_SIDE, ids=lambda c: c[0])
def test_side_by_side_validates_every_file_the_same_way(pair, case):
    tmp_path, new, base = pair
    middle = tmp_path / "middle.json"
    make = good_baseline if len(case) == 4 else good_metrics
    write_case(middle, case[1](make()))
    refused(lamic("compare", str(new), str(middle), str(base)), f"lamic: error: {middle}: ", *case[2])


@pytest.mark.parametrize("side", ["new", "base", "middle"])
@pytest.mark.parametrize("what", ["directory", "missing", "fifo"])
def test_a_path_that_is_no_file_is_refused(pair, side, what):
    tmp_path, new, base = pair
    bad = tmp_path / f"{what}.json"
    if what == "directory":
        bad.mkdir()
    elif what == "fifo":
        os.mkfifo(bad)  # reading it would block forever
    args = {"new": [bad, base], "base": [new, bad], "middle": [new, bad, base]}[side]
    fragment = {"directory": "directory", "missing": "file not found", "fifo": "not a regular file"}[what]
    refused(lamic("compare", *map(str, args)), f"lamic: error: {bad}: ", fragment)


def test_compare_reads_params_only_from_a_valid_file(tmp_path):
    """params() (the params table, also called on its own) checks the file as compare does."""
    path = write_case(tmp_path / "m.json", {"metrics": {}, "params": {"fit": 5}, "tolerances": 5})
    with pytest.raises(LamicError, match="tolerances: not a key of a metrics file"):
        compare.params(path)


# --- demos --from with --set ------------------------------------------------------------------


@pytest.fixture(scope="module")
def arm_demos(tmp_path_factory):
    """A folder with the shipped arm config and its synthetic demonstrations, as demos.h5 and as
    the documented CSV."""
    root = tmp_path_factory.mktemp("from")
    (root / "configs").mkdir()
    shutil.copy(REPO / ICUB, root / ICUB)
    here = Path.cwd()
    os.chdir(root)  # in-process, so that `make mutants` runs these tests too
    try:
        result = lamic("demos", "-c", ICUB, "-q")
    finally:
        os.chdir(here)
    assert result.exit_code == 0, result.stderr
    shutil.copy(root / "runs" / "icub_transport" / "demos.h5", root / "d.h5")
    with h5py.File(root / "d.h5") as f:
        t, q, names = f["t"][()], f["q"][()], json.loads(f.attrs["joint_names"])
    with open(root / "d.csv", "w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(["demo", "t", *names])
        for m in range(q.shape[0]):
            out.writerows([f"d{m}", repr(float(t[k])), *map(repr, q[m, k].tolist())] for k in range(t.shape[0]))
    shutil.rmtree(root / "runs")
    return root


@pytest.fixture
def work(arm_demos, tmp_path, monkeypatch):
    root = tmp_path / "work"
    shutil.copytree(arm_demos, root)
    monkeypatch.chdir(root)
    return root


def written(run: str = "icub_transport") -> tuple[dict, int]:
    """The demos section the artifact records and its samples per demonstration."""
    with h5py.File(Path("runs") / run / "demos.h5") as f:
        return json.loads(f.attrs["config"])["demos"], f["t"].shape[0]


@pytest.mark.parametrize("source", ["d.h5", "d.csv"])
@pytest.mark.parametrize(
    ("sets", "expected"),
    [
        (["demos.dt=0.01"], {"dt": 0.01, "margin": 0.02}),
        (["demos.dt=0.01", "demos.margin=0.01"], {"dt": 0.01, "margin": 0.01}),
        (["demos.margin=0.03", "demos.dt=0.04"], {"dt": 0.04, "margin": 0.03}),
        (["demos.dt=0.05", "demos.dt=0.01"], {"dt": 0.01, "margin": 0.02}),  # in order: the last wins
        ([" demos.dt = 0.01"], {"dt": 0.01, "margin": 0.02}),
        ([], {"dt": 0.02, "margin": 0.02}),  # the config's dt and margin: a kind switch keeps the keys both kinds have
    ],
    ids=["dt", "dt and margin", "margin then dt", "dt twice", "spaces", "none"],
)
def test_from_then_each_set_in_order(work, source, sets, expected):
    args = ["demos", "-c", ICUB, "--from", source]
    for item in sets:
        args += ["--set", item]
    result = lamic(*args)
    assert result.exit_code == 0, result.stderr
    demos, samples = written()
    assert demos == {"kind": "file", "path": str(work / source), **expected}
    assert abs(samples - (8.0 / expected["dt"] + 1)) <= 1  # the synthetic demonstrations last about 8 s on the common grid


def test_set_before_from_on_the_command_line_is_the_same(work):
    assert lamic("demos", "-c", ICUB, "--set", "demos.dt=0.01", "--from", "d.h5").exit_code == 0
    assert written()[0]["dt"] == 0.01


def test_a_set_margin_with_from_is_enforced(work):
    """Today's defect: --set demos.margin=0.5 was dropped, the import passed unchecked."""
    refused(lamic("demos", "-c", ICUB, "--from", "d.h5", "--set", "demos.margin=0.5"), "d.h5", "margin", "0.5", stdout_empty=False)
    assert not (work / "runs" / "icub_transport" / "demos.h5").exists()


def test_a_set_of_another_section_composes_with_from(work):
    assert lamic("demos", "-c", ICUB, "--from", "d.h5", "--set", "run.name=imported", "--set", "demos.dt=0.01").exit_code == 0
    assert written("imported")[0]["dt"] == 0.01


@pytest.mark.parametrize(
    "item",
    ["demos.kind=synthetic", "demos.kind=file", "demos.path=other.csv", "demos={kind: synthetic}",
     "demos={kind: file, path: d.csv, dt: 0.01}", " demos . kind =toy"],
)
def test_a_set_that_undoes_from_is_a_conflict(work, item):
    line = refused(lamic("demos", "-c", ICUB, "--from", "d.h5", "--set", item), "--from d.h5", "conflicts with --from", stdout_empty=False)
    assert repr(item) in line
    assert not (work / "runs").exists()


def test_the_demos_help_says_the_order():
    text = " ".join(lamic("demos", "--help").stdout.replace("│", " ").split())
    assert "--from applies first, then each --set in order" in text
    assert "a --set of demos, demos.kind or demos.path would undo --from and is refused" in text


# --- quiet refusals: numpy warnings and input exceptions --------------------------------------


@pytest.fixture(scope="module")
def toy_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy")
    (root / "configs").mkdir()
    for name in ("toy.yaml", "toy_straight.yaml"):
        shutil.copy(REPO / "configs" / name, root / "configs" / name)
    return root


@pytest.mark.parametrize(
    "sets",
    [["train_cdmp.alpha=1e300"], ["demos.bump=1e300"], ["demos.goal=[1e308, -1e308]"]],
    ids=["alpha overflows the basis widths", "bump overflows the coupling", "goal overflows the velocities"],
)
@pytest.mark.spawns
def test_a_refusal_after_numpy_warnings_is_one_line(toy_root, sets):
    """Real refusals that printed numpy's RuntimeWarnings (two lines each) before their line, in a
    fresh interpreter under Python's own warning filters."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"} | {"PYTHONPATH": str(REPO)}  # this checkout's cli
    args = [*LAMIC, "run", "-c", "configs/toy.yaml", "-q", "--force", "--set", "run.name=warn"]
    for item in sets:
        args += ["--set", item]
    proc = subprocess.run(args, cwd=toy_root, env=env, capture_output=True, text=True, timeout=300)
    result = SimpleNamespace(exit_code=proc.returncode, stderr=proc.stderr, stdout=proc.stdout, exception=None)
    line = refused(result, "lamic: error: ", stdout_empty=False)
    if "encountered" in line:  # the warnings behind the refusal, in brackets at its end
        assert line.endswith(")") and "(numpy: " in line and line.count(" encountered in ") <= 2


def guarded_app(body):
    """A one-command app whose command, guarded as every lamic command is, runs ``body``."""
    app = typer.Typer()

    def command(config: Path = typer.Option(Path("c.yaml"), "--config")):
        body()

    command.__name__ = "probe_command"
    app.command()(_guarded(command))
    return app


def invoke(body):
    return CliRunner().invoke(guarded_app(body), [])


def overflow_then(error):
    def body():
        np.exp(np.array([1000.0]))
        np.log(np.array([-1.0]))
        for _ in range(1000):  # one line of code, one warning
            np.array([1.0]) / np.array([0.0])
        if error is not None:
            raise error

    return body


@pytest.mark.filterwarnings("default::RuntimeWarning")  # Python's own filter, as the CLI runs
def test_a_refusal_carries_its_numerical_warnings_on_its_line():
    result = invoke(overflow_then(LamicError("c.yaml: fit.tol: the fit diverged")))
    line = refused(result, "c.yaml: fit.tol: the fit diverged")
    assert line == ("lamic: error: c.yaml: fit.tol: the fit diverged "
                    "(numpy: overflow encountered in exp; invalid value encountered in log; +1 more)")


@pytest.mark.filterwarnings("default::RuntimeWarning")
def test_a_refusal_by_exit_2_drops_the_warnings():
    def body():
        np.exp(np.array([1000.0]))
        typer.echo("lamic: error: c.yaml: refused", err=True)
        raise typer.Exit(2)

    refused(invoke(body), "c.yaml: refused")


@pytest.mark.filterwarnings("default::RuntimeWarning")
@pytest.mark.parametrize("code", [0, 1])
def test_a_command_that_completes_shows_its_warnings_afterwards(code):
    def body():
        np.exp(np.array([1000.0]))
        typer.echo("result")
        if code:
            raise typer.Exit(1)

    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("default")
        result = invoke(body)
    assert result.exit_code == code and result.stdout == "result\n" and "error" not in result.stderr
    assert [str(w.message) for w in shown] == ["overflow encountered in exp"]
    assert shown[0].category is RuntimeWarning and shown[0].filename == __file__


def test_warnings_the_filters_turn_into_errors_still_raise():
    """The caller's filters are kept: under -W error (here the suite's error::RuntimeWarning) a
    warning raises where it arises, it is not held back."""
    result = invoke(overflow_then(None))
    assert isinstance(result.exception, RuntimeWarning) and result.exit_code == 1


def test_warnings_the_filters_ignore_stay_ignored():
    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("ignore")
        result = invoke(overflow_then(LamicError("c.yaml: refused")))
    assert refused(result, "c.yaml: refused") == "lamic: error: c.yaml: refused" and shown == []


def _open_directory():
    with open(REPO / "tests", encoding="utf-8") as fh:
        fh.read()


def _recurse(depth=0):
    return _recurse(depth + 1)


@pytest.mark.parametrize(
    ("raise_it", "fragments"),
    [
        (lambda: _open_directory(), [f"{REPO / 'tests'}: Is a directory"]),
        (lambda: (_ for _ in ()).throw(PermissionError(errno.EACCES, "Permission denied", "runs/toy/demos.h5")), ["runs/toy/demos.h5: Permission denied"]),
        (lambda: (_ for _ in ()).throw(OSError(errno.ENOSPC, "No space left on device")), ["probe: c.yaml", "No space left on device"]),
        (lambda: b"\xff".decode("utf-8"), ["probe: c.yaml: not UTF-8 text"]),
        (lambda: _recurse(), ["probe: c.yaml", "nested too deeply"]),
        (lambda: (_ for _ in ()).throw(MemoryError()), ["probe: c.yaml", "out of memory"]),
        (lambda: math.exp(1000.0), ["probe: the computation left the floating-point range", "math range error", "c.yaml"]),
        (lambda: float(10**400), ["floating-point range", "OverflowError"]),
    ],
    ids=["IsADirectoryError", "PermissionError", "ENOSPC", "UnicodeDecodeError", "RecursionError", "MemoryError", "math.exp", "int to float"],
)
def test_an_input_exception_is_one_line_naming_the_input(raise_it, fragments):
    refused(invoke(raise_it), "lamic: error: ", *fragments)


def test_a_bug_keeps_its_traceback():
    result = invoke(lambda: {}["missing"])
    assert result.exit_code == 1 and isinstance(result.exception, KeyError)


def test_an_error_message_is_one_printable_line_however_long():
    result = invoke(lambda: (_ for _ in ()).throw(LamicError("c.yaml: key 'a\nb\rc\x1b[2J': " + "x" * 50_000)))
    assert result.exit_code == 2 and len(result.stderr.splitlines()) == 1
    line = result.stderr.rstrip("\n")
    assert line.startswith("lamic: error: c.yaml: key 'a\\nb\\rc\\x1b[2J': xxx") and line.isprintable()
    assert len(line) == len("lamic: error: ") + MAX_ERROR and line.endswith("…")  # a backstop: cut to MAX_ERROR characters


@pytest.mark.spawns
def test_the_cli_module_still_loads_no_numpy():
    code = "import sys, cli.main; print(sorted(m for m in ('numpy', 'h5py', 'pydantic') if m in sys.modules))"
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.stdout.strip() == "[]", proc.stderr
