"""Bad configs (issue 12, classes 7 and 9): values that validated and then crashed a stage, and YAML
that exhausted the stack or the memory, or echoed itself back by the megabyte.

Every case is refused by config validation (pipeline.config), before any stage runs: exit 2, one
line on stderr naming the file (or the --set) and the key, no traceback, a short line, and every
file of the working folder (configs, and the real demos artifacts of a toy and an arm run) as it
was. `lamic status` validates without running anything; a few cases use `lamic run --until demos`,
which would write demos.h5 had the config been accepted.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from pipeline import config as config_module
from pipeline.config import MAX_DEPTH, MAX_NODES, MAX_SAMPLES, MAX_SEED, MAX_STEPS, load_config
from pipeline.errors import LamicError
from tests.conftest import LAMIC, REPO, lamic

TOY = "configs/toy.yaml"
ICUB = "configs/icub_transport.yaml"
SHIPPED = (TOY, ICUB, "configs/toy_straight.yaml")
MAX_LINE = 300  # characters of stderr a refusal may print


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A folder with the shipped configs and the demos artifacts of the toy and the arm."""
    root = tmp_path_factory.mktemp("configs")
    (root / "configs").mkdir()
    for name in SHIPPED:
        shutil.copy(REPO / name, root / name)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        results = [lamic("demos", "--config", name, "--quiet") for name in (TOY, ICUB)]
    finally:
        os.chdir(cwd)
    assert all(r.exit_code == 0 for r in results), [r.stderr for r in results]
    return root


@pytest.fixture
def work(done, tmp_path, monkeypatch) -> Path:
    work = tmp_path / "work"
    shutil.copytree(done, work)
    monkeypatch.chdir(work)
    return work


def snapshot(root: Path) -> dict[str, str]:
    """Every file and folder under ``root``: sha256 of files, "dir" for folders."""
    out = {}
    for path in sorted(root.rglob("*")):
        key = str(path.relative_to(root))
        out[key] = "dir" if path.is_dir() else hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else "other"
    return out


def check_refusal(stderr: str, exit_code: int, names: tuple[str, ...]) -> str:
    assert exit_code == 2, stderr
    assert "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lamic: error: "), stderr[:2000]
    assert len(stderr) < MAX_LINE, stderr[:2000]
    for name in names:
        assert name in lines[0], lines[0]
    return lines[0]


def refused(work: Path, args: list[str], *names: str) -> str:
    """Run ``lamic *args`` in ``work``: refused in one short line naming ``names``, nothing changed."""
    before = snapshot(work)
    result = lamic(*args)
    line = check_refusal(result.stderr, result.exit_code, names)
    assert snapshot(work) == before
    return line


def sets(*items: str) -> list[str]:
    return [a for item in items for a in ("--set", item)]


# --- class 7: sizes, seeds and values that validated and then crashed ------------------------------

# (config, overrides, fragments of the line): every size a stage allocates from config values
SIZES = {
    # the toy's demonstration: duration / dt + 1 samples
    "toy samples, dt 1e-300": (TOY, ["demos.dt=1e-300"], ["demos: duration / dt + 1 = ", "samples; at most 100,000 allowed"]),
    "toy samples, dt 1e-7": (TOY, ["demos.dt=1e-7"], ["demos: duration / dt + 1 = 2,000,001 samples", "at most 100,000"]),
    "toy samples, long": (TOY, ["demos.duration=1000"], ["demos: duration / dt + 1 = 1,000,001 samples", "at most 100,000"]),
    # its CDMP rollouts: the movement / train_cdmp.dt steps
    "toy steps, dt 1e-300": (TOY, ["train_cdmp.dt=1e-300"], ["train_cdmp.dt: 0.2 s / 1e-300 s = 2e+299 integration steps", "at most 20,000"]),
    "toy steps, dt 1e-6": (TOY, ["train_cdmp.dt=1e-6"], ["train_cdmp.dt: ", "= 200,000 integration steps", "at most 20,000"]),
    "toy steps, smallest dt": (TOY, ["train_cdmp.dt=5e-324"], ["train_cdmp.dt: ", "= inf integration steps"]),
    # the scan's paths and rollouts
    "scan samples": (TOY, ["scan.durations=[0.1, 1000]"], ["scan.durations: 1000 s / demos.dt + 1 = 1,000,001 samples"]),
    "scan all samples": (TOY, ["scan.durations=[10]", "scan.bumps=" + str([i / 100 for i in range(100)])],
                         ["scan.bumps: 100 bumps x", "= 1,000,100 samples; at most 1,000,000"]),
    "scan steps": (TOY, ["scan.durations=[0.2, 30]", "demos.dt=0.01"], ["train_cdmp.dt (scan.durations): 30 s", "30,000 integration steps"]),
    # the arm's synthetic demonstrations
    "arm samples, dt 1e-300": (ICUB, ["demos.dt=1e-300"], ["demos.synthetic: duration (1 + 2 duration_spread) / dt + 1 = ", "at most 100,000"]),
    "arm all samples": (ICUB, ["demos.count=1000", "demos.duration=100", "train_cdmp.dt=1"],
                        ["demos.synthetic: count x (duration (1 + 2 duration_spread) / dt + 1) = 1000 x", "at most 1,000,000"]),
    "arm steps": (ICUB, ["train_cdmp.dt=1e-6"], ["train_cdmp.dt: 9.28 s / 1e-06 s = 9,280,000 integration steps", "at most 20,000"]),
    "arm learn-hyper rollouts": (ICUB, ["train_cdmp.dt=0.000476"], ["train_cdmp.dt: learn-hyper's rollouts of 400 x", "GiB of arrays; at most 4 GiB"]),
    "GMM": (ICUB, ["fit.components=1000", "demos.count=200"], ["fit.components: EM of 1000 components on", "GiB of arrays; at most 4 GiB"]),
    "CrKR": (ICUB, ["learn_hyper.runs=100", "learn_hyper.initial=10000", "learn_hyper.trials=10000"],
             ["learn_hyper: the CrKR factors of 100 runs x (initial + trials = 20,000 samples)^2 / 2", "at most 4 GiB"]),
    "CrKR, trials": (ICUB, ["learn_hyper.trials=100000"], ["learn_hyper.trials: Input should be less than or equal to 10000"]),
    "LQT": (ICUB, ["control.horizon=80", "train_cdmp.dt=0.01"], ["control.horizon: the LQT gains of", "(horizon 80 x 7 joints)^2", "at most 4 GiB"]),
    "LQT, horizon": (ICUB, ["control.horizon=200"], ["control.horizon: Input should be less than or equal to 80"]),
    "simulate steps": (ICUB, ["simulate.dt=1e-4", "simulate.push_window=10"],
                       ["simulate.dt: (9.28 s + 50 push windows of 10 s) / 0.0001 s", "integration steps per controller; at most 5,000,000"]),
}


@pytest.mark.parametrize("case", list(SIZES))
def test_every_size_a_stage_allocates_is_bounded_at_validation(case, work):
    config, overrides, fragments = SIZES[case]
    refused(work, ["status", "-c", config, *sets(*overrides)], config, *fragments)


# (config, key, the largest accepted value, the bound's message): the counts that size arrays
COUNTS = [
    (ICUB, "demos.count", 1000, "demos.synthetic.count"),
    (ICUB, "fit.components", 1000, "fit.components"),
    (ICUB, "fit.max_iter", 100_000, "fit.max_iter"),
    (ICUB, "train_cdmp.n_basis", 500, "train_cdmp.n_basis"),
    (TOY, "train_cdmp.n_basis", 500, "train_cdmp.n_basis"),
    (ICUB, "learn_hyper.runs", 100, "learn_hyper.runs"),
    (ICUB, "learn_hyper.initial", 10_000, "learn_hyper.initial"),
    (ICUB, "learn_hyper.trials", 10_000, "learn_hyper.trials"),
    (ICUB, "learn_hyper.landscape", 400, "learn_hyper.landscape"),
    (ICUB, "learn_hyper.heldout", 10_000, "learn_hyper.heldout"),
    (ICUB, "learn_hyper.probe_every", 10_000, "learn_hyper.probe_every"),
    (ICUB, "control.horizon", 80, "control.horizon"),
    (ICUB, "control.pushes", 1000, "control.pushes"),
    (TOY, "evaluate.n_samples", 100_000, "evaluate.n_samples"),
    (TOY, "report.dpi", 600, "report.dpi"),
]


@pytest.mark.parametrize(("config", "key", "largest", "loc"), COUNTS, ids=[f"{c.split('/')[-1]}:{k}" for c, k, *_ in COUNTS])
def test_every_count_has_an_upper_bound(config, key, largest, loc, work):
    cfg = load_config(config, [f"{key}={largest}"])
    value = cfg
    for part in key.split("."):
        value = getattr(value, part)
    assert value == largest
    for beyond in (largest + 1, 2**64, 10**30):
        refused(work, ["status", "-c", config, "--set", f"{key}={beyond}"], config, f"{loc}: Input should be less than or equal to {largest}")


def test_the_size_bounds_hold_exactly_at_the_bound():
    cfg = load_config(TOY, ["demos.duration=0.2", f"demos.dt={0.2 / (MAX_SAMPLES - 1)!r}", "scan.durations=[0.2]", "scan.bumps=[0.0]",
                            f"train_cdmp.dt={0.2 / MAX_STEPS!r}"])
    assert cfg.demos.n_samples == MAX_SAMPLES
    with pytest.raises(LamicError, match="demos: duration / dt"):
        load_config(TOY, ["demos.duration=0.2", f"demos.dt={0.2 / MAX_SAMPLES!r}", "scan.durations=[0.2]"])
    with pytest.raises(LamicError, match="train_cdmp.dt: 0.2 s"):
        load_config(TOY, [f"train_cdmp.dt={math.nextafter(0.2 / MAX_STEPS, 0.0)!r}"])
    # the shipped configs lie far inside every bound
    for name in SHIPPED:
        load_config(REPO / name)


SEEDS = {
    "2^64": (TOY, "run.seed=18446744073709551616", "run.seed: Input should be less than or equal to 9223372036854775807"),
    "2^63": (TOY, "run.seed=9223372036854775808", "run.seed: Input should be less than or equal to 9223372036854775807"),
    "2^100": (TOY, f"run.seed={2**100}", "run.seed: Input should be less than or equal to"),
    "20000 bits": (TOY, "run.seed=0x" + "f" * 5000, "(got an integer of 20,000 bits)"),
    "-1": (TOY, "run.seed=-1", "run.seed: Input should be greater than or equal to 0"),
    "-2^64": (TOY, f"run.seed={-2**64}", "run.seed: Input should be greater than or equal to 0"),
    "float": (TOY, "run.seed=1e19", "run.seed: Input should be a valid integer"),
    "arm 2^64": (ICUB, "run.seed=18446744073709551616", "run.seed: Input should be less than or equal to 9223372036854775807"),
    "report seed 2^64": (ICUB, "report.seeds=[0, 18446744073709551616]", "report.seeds.1: Input should be less than or equal to"),
}


@pytest.mark.parametrize("case", list(SEEDS))
def test_a_seed_is_an_int64_at_least_0(case, work):
    config, item, fragment = SEEDS[case]
    refused(work, ["status", "-c", config, "--set", item], config, fragment)


def test_a_seed_beyond_int64_never_reaches_a_stage(work):
    # demos would store the seed in demos.h5's attributes, which hold no 2^64
    refused(work, ["run", "-c", TOY, "--until", "demos", "--force", "--set", "run.seed=18446744073709551616"], TOY, "run.seed")
    assert load_config(TOY, [f"run.seed={MAX_SEED}"]).run.seed == 2**63 - 1


FLOATS = {
    # lengths, angles and times beyond +-1e6: limits of 1e308 made core.dmp walk 10^300 ulps
    "limits 1e308": (TOY, ["robot.lower=[-1e308, -1e308]", "robot.upper=[1e308, 1e308]"], "robot.lower.0: -1e+308 is beyond +-1e+06"),
    "duration 1e308": (TOY, ["demos.duration=1e308"], "demos.duration: 1e+308 is beyond +-1e+06"),
    "arm duration 1e308": (ICUB, ["demos.duration=1e308"], "demos.synthetic.duration: 1e+308 is beyond"),
    "obstacle 1e308": (TOY, ["obstacle.position=[1e308, 0.0]"], "obstacle.position.0: 1e+308 is beyond"),
    "bump 1e308": (TOY, ["demos.bump=1e308"], "demos.bump: 1e+308 is beyond"),
    "start 1e308": (TOY, ["demos.start=[-1e308, 0.0]"], "demos.start.0: -1e+308 is beyond"),
    "region 1e308": (ICUB, ["learn_hyper.region=[1e308, 0, 0]"], "learn_hyper.region.0: 1e+308 is beyond"),
    "base 1e308": (ICUB, ["robot.base_xyz=[0, 1e308, 0]"], "robot.base_xyz.1: 1e+308 is beyond"),
    "locked 1e308": (ICUB, ["robot.locked={torso_yaw: 1e308}"], "robot.locked.torso_yaw: 1e+308 is beyond"),
    "posture 1e308": (ICUB, ["demos.via=[1e308, 0, 0, 0, 0, 0, 0]"], "demos.synthetic.via.0: 1e+308 is beyond"),
    "push window 1e308": (ICUB, ["control.push_window=1e308"], "control.push_window: 1e+308 is beyond"),
    "scan duration 1e308": (TOY, ["scan.durations=[0.2, 1e308]"], "scan.durations.1: 1e+308 is beyond"),
    "dt 1e308": (TOY, ["train_cdmp.dt=1e308"], "train_cdmp.dt: 1e+308 is beyond"),
    # a movement too short to differentiate: velocities of 1e300 m/s
    "duration 1e-300": (TOY, ["demos.duration=1e-300", "demos.dt=1e-303", "scan.durations=[0.2]"], "demos.duration: a movement lasts at least 0.001 s"),
    "scan duration 1e-300": (TOY, ["scan.durations=[1e-300, 0.2]"], "scan.durations.0: a movement lasts at least 0.001 s"),
    # not finite, as YAML writes it
    "nan": (TOY, ["demos.dt=.nan"], "demos.dt: Input should be a finite number"),
    "inf": (TOY, ["demos.duration=.inf"], "demos.duration: Input should be a finite number"),
    "-inf": (TOY, ["train_cdmp.kp=-.inf"], "train_cdmp.kp: Input should be a finite number"),
    "NaN in a list": (TOY, ["scan.bumps=[0.0, .NaN]"], "scan.bumps.1: Input should be a finite number"),
    "inf in a mapping": (ICUB, ["robot.locked={torso_yaw: .Inf}"], "robot.locked.torso_yaw: Input should be a finite number"),
    "inf gain": (ICUB, ["control.sensitivity=[1, .inf]"], "control.sensitivity.1: Input should be a finite number"),
    "1e400": (TOY, ["train_cdmp.fields.fajen.gamma=1e400"], "train_cdmp.fields.fajen.gamma: Input should be a finite number"),
    # a degenerate motion: no length, nothing to compare shapes of (metrics divided by zero)
    "goal at the start": (TOY, ["demos.goal=[0.0, 0.0]"], "demos: goal lies 0 m from start; at least 1e-06 m needed"),
    "goal 1e-300 from the start": (TOY, ["demos.goal=[1e-300, 0.0]"], "demos: goal lies 1e-300 m from start"),
    "3-D goal at the start": (TOY, ["robot.dim=3", "demos.start=[0, 0, 0]", "demos.goal=[0, 0, 0]", "obstacle.position=[0.3, 0, 0.1]"],
                              "demos: goal lies 0 m from start"),
    "arm: one posture": (ICUB, ["demos.via=[-0.3, 0.9, 0.0, 0.5, 0.0, 0.0, 0.0]", "demos.end=[-0.3, 0.9, 0.0, 0.5, 0.0, 0.0, 0.0]"],
                         "demos.start, via and end are one posture"),
}


@pytest.mark.parametrize("case", list(FLOATS))
def test_every_float_is_finite_and_of_a_sane_magnitude(case, work):
    config, overrides, fragment = FLOATS[case]
    refused(work, ["status", "-c", config, *sets(*overrides)], config, fragment)


@pytest.mark.parametrize("case", ["limits 1e308", "goal at the start", "duration 1e308"])
def test_a_value_that_crashed_a_stage_never_reaches_one(case, work):
    config, overrides, fragment = FLOATS[case]
    refused(work, ["run", "-c", config, "--until", "train-cdmp", "--force", *sets(*overrides)], config, fragment)


def test_a_round_trip_and_the_magnitude_bound_itself_are_accepted():
    assert load_config(ICUB, ["demos.end=[-0.3, 0.9, 0.0, 0.5, 0.0, 0.0, 0.0]"]).demos.end[0] == -0.3
    assert load_config(TOY, ["robot.lower=[-1e6, -1e6]", "robot.upper=[1e6, 1e6]"]).robot.upper == [1e6, 1e6]
    assert load_config(TOY, ["demos.goal=[1e-6, 0.0]"]).demos.goal == [1e-6, 0.0]


# --- class 9: YAML ---------------------------------------------------------------------------------


def nested(depth: int, leaf: str = "1") -> str:
    return "[" * depth + leaf + "]" * depth


def nested_mapping(depth: int) -> str:
    return "{a: " * depth + "1" + "}" * depth


def laughs(levels: int, root: str = "run: {name: toy, seed: *a%d}") -> str:
    """The billion laughs: level i is a list of 9 aliases of level i - 1, 9^levels values in all."""
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join([*lines, root % (levels - 1)]) + "\n"


def flow_laughs(levels: int) -> str:
    """The billion laughs as one flow value, for a --set."""
    items = ["&a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    items += [f"&a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "[" + ", ".join(items) + "]"


def with_text(work: Path, name: str, text: str) -> str:
    (work / name).write_text(text)
    return name


FILES = {
    "5000 deep sequence": lambda w: with_text(w, "bad.yaml", f"run: {{name: toy, seed: {nested(5000)}}}\n"),
    "5000 deep mapping": lambda w: with_text(w, "bad.yaml", f"run: {nested_mapping(5000)}\n"),
    "101 deep": lambda w: with_text(w, "bad.yaml", f"run: {{name: toy, seed: {nested(MAX_DEPTH)}}}\n"),
    "deep through aliases": lambda w: with_text(
        w, "bad.yaml", "\n".join(["m0: &m0 [1]"] + [f"m{i}: &m{i} [*m{i - 1}]" for i in range(1, 150)]) + "\n"),
    "a chain of merges": lambda w: with_text(
        w, "bad.yaml", "\n".join(["m0: &m0 {k0: 0}"] + [f"m{i}: &m{i} {{<<: *m{i - 1}, k{i}: {i}}}" for i in range(1, 300)]) + "\n"),
    "laughs 5": lambda w: with_text(w, "bad.yaml", laughs(5)),
    "laughs 9": lambda w: with_text(w, "bad.yaml", laughs(9)),
    "laughs 12": lambda w: with_text(w, "bad.yaml", laughs(12)),
    "laughs in a mapping": lambda w: with_text(
        w, "bad.yaml", laughs(9).replace("[lol, lol, lol, lol, lol, lol, lol, lol, lol]", "{a: 1, b: 2, c: 3, d: 4, e: 5, f: 6, g: 7, h: 8, i: 9}")),
    "a cycle": lambda w: with_text(w, "bad.yaml", "run: &r {name: toy, seed: [*r]}\n"),
    "merge of a scalar": lambda w: with_text(w, "bad.yaml", "run: {<<: 1, name: toy}\n"),
    "duplicate key": lambda w: with_text(w, "bad.yaml", (w / TOY).read_text() + "\nrun: {name: toy}\n"),
    "duplicate key in a merge": lambda w: with_text(w, "bad.yaml", "run: {<<: {seed: 1, seed: 2}, name: toy}\n"),
    "a sequence as a key": lambda w: with_text(w, "bad.yaml", "? [1, 2]\n: 3\n"),
    "a mapping as a key": lambda w: with_text(w, "bad.yaml", "run: {? {a: 1} : 2}\n"),
    "a number as a section": lambda w: with_text(w, "bad.yaml", (w / TOY).read_text() + "\n1: 2\n"),
    "a number as a key": lambda w: with_text(w, "bad.yaml", (w / TOY).read_text().replace("evaluate:\n", "evaluate:\n  7: 2\n")),
    "a 5000-digit integer": lambda w: with_text(w, "bad.yaml", (w / TOY).read_text().replace("  seed: 0 ", "  seed: " + "7" * 5000 + " ")),
    "a 13th month": lambda w: with_text(w, "bad.yaml", (w / TOY).read_text().replace("name: toy ", "name: 2001-13-45 ")),
    "a long string": lambda w: with_text(w, "bad.yaml", (w / TOY).read_text().replace("name: toy ", f"name: {'x' * 100_000} ")),
    "a long tag": lambda w: with_text(w, "bad.yaml", (w / ICUB).read_text().replace("kind: synthetic", f"kind: {'t' * 100_000}")),
    "a long key": lambda w: with_text(w, "bad.yaml", (w / TOY).read_text().replace("evaluate:\n", f"evaluate:\n  {'k' * 1000}: 1\n")),
    "a long list": lambda w: with_text(w, "bad.yaml", (w / TOY).read_text().replace("  bump: 0.05\n", f"  bump: [{', '.join(['0.5'] * 9000)}]\n")),
    "a 2 MB file": lambda w: with_text(w, "bad.yaml", (w / TOY).read_text() + "#" + "x" * (2 << 20) + "\n"),
    "not UTF-8": lambda w: (w / "bad.yaml").write_bytes((w / TOY).read_bytes().replace(b"# The paper", b"# The caf\xe9 paper")) and "bad.yaml",
    "a directory": lambda w: (w / "bad.yaml").mkdir() or "bad.yaml",
}
FRAGMENTS = {
    "5000 deep sequence": "line 1 column ", "5000 deep mapping": "values nested more than 100 levels deep",
    "101 deep": "values nested more than 100 levels deep", "deep through aliases": "more than 100 levels deep (aliases expanded)",
    "a chain of merges": "not valid YAML: more than", "laughs 5": "more than 10,000 values (aliases expanded)",
    "laughs 9": "more than 10,000 values", "laughs 12": "more than 10,000 values", "laughs in a mapping": "more than 10,000 values",
    "a cycle": "alias *r lies inside its own anchor", "merge of a scalar": "expected a mapping or list of mappings for merging",
    "duplicate key": "duplicate key 'run'", "duplicate key in a merge": "duplicate key 'seed'",
    "a sequence as a key": "a key must be a plain name, not a sequence", "a mapping as a key": "a key must be a plain name, not a mapping",
    "a number as a section": "bad.yaml: 1: Keys should be strings (got 1)", "a number as a key": "evaluate.7: Keys should be strings",
    "a 5000-digit integer": "line 8 column 9: not valid YAML: int '777", "a 13th month": "timestamp '2001-13-45': month must be in 1..12",
    "a long string": "run.name: a run name is", "a long tag": "demos: Input tag", "a long key": "evaluate.kkkk",
    "a long list": "demos.bump: Input should be a valid number (got [0.5, 0.5", "a 2 MB file": "bytes; at most 1,048,576 allowed",
    "not UTF-8": "not UTF-8 text (byte 0xe9 on line 1)", "a directory": "cannot read config: it is a directory",
}


@pytest.mark.parametrize("case", list(FILES))
def test_a_bad_yaml_file_is_one_short_line(case, work):
    name = FILES[case](work)
    refused(work, ["status", "-c", name], name, FRAGMENTS[case])


def test_deep_nesting_and_alias_bombs_are_refused_without_running_a_stage(work):
    shipped = (work / TOY).read_text()
    for text in (f"x: {nested(5000)}\n", laughs(9, root="x: *a%d")):
        (work / TOY).write_text(f"{shipped}\n{text}")
        refused(work, ["run", "-c", TOY, "--until", "demos", "--force"], TOY, "not valid YAML")


OVERRIDES = {
    "5000 deep": (f"run.seed={nested(5000)}", "--set run.seed: line 1 column 101: not valid YAML: values nested more than 100"),
    "5000 deep mapping": (f"robot.locked={nested_mapping(5000)}", "--set robot.locked: line 1 column "),
    "101 deep": (f"run.seed={nested(MAX_DEPTH)}", "--set run.seed: "),
    "a key of 5000 parts": ("run." + ".".join(["a"] * 5000) + "=1", "--set run.a.a.a"),
    "laughs 5": (f"run.seed={flow_laughs(5)}", "--set run.seed: line 1 column "),
    "laughs 9": (f"run.seed={flow_laughs(9)}", "more than 10,000 values (aliases expanded)"),
    "a cycle": ("run.seed=&a [*a]", "--set run.seed: line 1 column 5: not valid YAML: alias *a lies inside its own anchor"),
    "a long value": (f"run.name={'n' * 100_000}", "run.name: a run name is 1-64 letters"),
    "a long key": (f"train_cdmp.{'k' * 100_000}=1", "train_cdmp.kkkk"),
    "a long item": (f"{'k' * 100_000}", "expected section.key=value"),
    "a long path": (f"run.{'k' * 100_000}.a=1", "Extra inputs are not permitted"),
    "through a value": (f"run.name.{'k' * 100_000}=1", "run.name is not a section"),
    "a long list": (f"scan.bumps=[{', '.join(['0.1'] * 9000)}]", "scan.bumps: List should have at most 100 items"),
    "a 5000-digit integer": ("run.seed=" + "7" * 5000, "--set run.seed: line 1 column 1: not valid YAML: int"),
    "a sequence as a key": ("run={? [1]: 2}", "--set run: line 1 column 4: not valid YAML: a key must be a plain name"),
}


@pytest.mark.parametrize("case", list(OVERRIDES))
def test_a_bad_set_value_is_one_short_line(case, work):
    item, fragment = OVERRIDES[case]
    refused(work, ["status", "-c", TOY, "--set", item], fragment)


def test_merge_keys_work_and_an_explicit_key_wins(work):
    text = (work / TOY).read_text()
    for old, new in [
        ("\ntrain_cdmp:\n  n_basis: 30 ", "\ntrain_cdmp:\n  <<: [{n_basis: 12, kv: 7.5}, {kv: 9.0, n_basis: 13}]\n  n_basis: 30 "),
        ("\n    khatib:\n", "\n    khatib: &khatib\n"),
        ("\nevaluate:\n  n_samples: 101 ", "\nevaluate:\n  <<: {n_samples: 51}\n  "),
        ("\nreport:\n", "\nreport:\n  <<: {dpi: 90}\n"),
    ]:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    (work / "merged.yaml").write_text(text)
    cfg = load_config(work / "merged.yaml")
    assert cfg.train_cdmp.n_basis == 30  # the mapping's own key over the merged ones
    assert cfg.train_cdmp.kv == 7.5  # merged: the first mapping of the list wins
    assert cfg.evaluate.n_samples == 51  # merged
    assert cfg.report.dpi == 120  # own key
    assert load_config(work / "merged.yaml", ["evaluate.n_samples=7"]).evaluate.n_samples == 7
    before = snapshot(work)
    result = lamic("status", "-c", "merged.yaml")
    assert result.exit_code == 0, result.stderr
    assert snapshot(work) == before


def test_the_yaml_bounds_are_exact():
    # MAX_DEPTH levels are read: each bracket is one, the number in them another
    with pytest.raises(LamicError, match="Input should be a valid number"):
        load_config(TOY, [f"demos.bump={nested(MAX_DEPTH - 1)}"])
    with pytest.raises(LamicError, match="nested more than 100 levels"):
        load_config(TOY, [f"demos.bump={nested(MAX_DEPTH)}"])
    # MAX_NODES values are read, aliases expanded
    flat = "[" + ", ".join(["0"] * (MAX_NODES - 1)) + "]"
    with pytest.raises(LamicError, match="List should have at most 100 items"):
        load_config(TOY, [f"scan.bumps={flat}"])
    with pytest.raises(LamicError, match="more than 10,000 values"):
        load_config(TOY, [f"scan.bumps={flat[:-1]}, 0]"])
    assert config_module.parse_yaml("a: =\n=: b\n", "x") == {"a": "=", "=": "b"}


@pytest.mark.spawns
def test_a_fifo_is_refused_at_once(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    proc = subprocess.run([*LAMIC, "status", "-c", str(fifo)], cwd=REPO, capture_output=True, text=True, timeout=60)
    check_refusal(proc.stderr, proc.returncode, (str(fifo), "not a regular file"))


def test_a_device_is_refused_without_reading_it():
    if not Path("/dev/null").exists():
        pytest.skip("no /dev/null")
    result = lamic("status", "-c", "/dev/null")
    check_refusal(result.stderr, result.exit_code, ("/dev/null", "not a regular file"))
