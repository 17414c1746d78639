"""A sweep validated before its cluster starts (issue 26): seed ranges counted against a bound
through the one seed-range parser (sweep and baseline), every variant's config, a key given twice,
and ``until`` a stage of the base config's pipeline. Each refusal is one line, exit 2, with no
cluster started and nothing written."""

from __future__ import annotations

import tracemalloc

import pytest

from pipeline.errors import LamicError
from pipeline.experiments import seed_range, sweep, sweep_command
from tests.conftest import REPO, lamic, tree_hashes

TOY = "configs/toy.yaml"


def refused(workdir, *args: str) -> str:
    """The one line of a refused command that started no cluster and wrote nothing."""
    result = lamic(*args)
    assert result.exit_code == 2, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert tree_hashes(workdir) == {} and not (workdir / "runs").exists() and not (workdir / "reports").exists()
    return lines[0]


# --- Seeds --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "seeds"), [("0-4", (0, 1, 2, 3, 4)), ("0,2,7", (0, 2, 7)), ("3, 0-1", (3, 0, 1)),
                                             ("7", (7,)), ("5-5", (5,)), ([2, 0], (2, 0))])
def test_the_seed_range_parser_includes_both_ends_of_a_range(text, seeds):
    assert seed_range.parse(text, "--seeds", most=10) == seeds


@pytest.mark.parametrize(("text", "message"), [
    ("4-0", "the range 4-0 runs backwards; write it 0-4"), ("a-b", "expected seeds such as 0-4 or 0,2,7"),
    ("-1", "expected seeds such as 0-4 or 0,2,7"), ("1e3", "expected seeds such as 0-4 or 0,2,7"),
    ("٣", "expected seeds such as 0-4 or 0,2,7"), ("1" * 5000, "expected seeds such as 0-4 or 0,2,7"),
    ("0-11", "expected 1 to 10 distinct seeds"), ("0-3,2", "seed 2 is given twice"),
    ("9223372036854775808", "a seed is an integer from 0 to 9223372036854775807"),
])
def test_the_seed_range_parser_refuses_what_is_no_seed_range_in_one_line(text, message):
    with pytest.raises(LamicError) as caught:
        seed_range.parse(text, "--seeds", most=10)
    assert str(caught.value) == f"--seeds {text!r}: {message}"


def test_a_huge_seed_range_is_counted_not_listed_by_sweep_and_baseline():
    from pipeline.experiments import baseline

    toy = REPO / "configs" / "toy.yaml"
    tracemalloc.start()
    try:
        with pytest.raises(LamicError, match="^--seeds '0-2000000': expected 1 to 100,000 distinct seeds$"):
            sweep_command.plan_for(None, toy, [], [], "0-2000000", "huge", [], None)
        with pytest.raises(LamicError, match="^--seeds '0-2000000': expected 2 to 100 distinct seeds$"):
            baseline.seed_list("0-2000000")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20_000_000  # bytes (loading the config is some of it); listing 2,000,001 seeds first takes some 80 MB


@pytest.mark.parametrize("command", [["sweep", "--config", TOY, "--until", "demos"], ["baseline", "--config", TOY]])
def test_sweep_and_baseline_refuse_a_hundred_million_seeds_in_one_line(workdir, no_cluster, command):
    line = refused(workdir, *command, "--seeds", "0-100000000")
    bound = "1 to 100,000" if command[0] == "sweep" else "2 to 100"
    assert line == f"lamic: error: --seeds '0-100000000': expected {bound} distinct seeds"


def test_a_sweeps_seed_range_0_4_is_seeds_0_to_4_from_a_file_and_from_seeds(tmp_path):
    file = tmp_path / "five.yaml"
    file.write_text(f"base: {REPO / 'configs' / 'toy.yaml'}\nseeds: 0-4\n")
    from_file = sweep.read(file)
    from_option = sweep_command.plan_for(None, REPO / "configs" / "toy.yaml", [], [], "0-4", "five", [], None)
    for plan in (from_file, from_option):
        assert plan.seeds == (0, 1, 2, 3, 4)
        variants = plan.variants()
        assert [(v.name, v.seed) for v in variants] == [(f"s{k}", k) for k in range(5)]
        assert all(f"run.seed={v.seed}" in v.overrides for v in variants)


# --- Every variant's config, and its keys ---------------------------------------------------------


def test_a_bad_key_in_the_grid_is_one_line_before_any_cluster_and_writes_nothing(workdir, no_cluster):
    line = refused(workdir, "sweep", "--config", TOY, "--grid", "obstacle.nosuch=1,2", "--until", "demos")
    assert line.startswith("lamic: error: sweep toy-sweep, variant nosuch_1-s0: ") and "obstacle.nosuch" in line, line


def test_a_value_only_one_variant_refuses_is_one_line_naming_that_variant(workdir, no_cluster):
    line = refused(workdir, "sweep", "--config", TOY, "--grid", "demos.duration=0.2,-1.0,0.3")
    assert line.startswith("lamic: error: sweep toy-sweep, variant duration_m1-s0: ") and "demos.duration" in line, line


def test_a_dry_run_refuses_the_same_bad_key(workdir, no_cluster):
    line = refused(workdir, "sweep", "--config", TOY, "--grid", "obstacle.nosuch=1,2", "--dry-run")
    assert "variant nosuch_1-s0" in line


@pytest.mark.parametrize("option", ["--grid", "--zip"])
def test_a_key_given_twice_is_refused_not_silently_replaced(workdir, no_cluster, option):
    line = refused(workdir, "sweep", "--config", TOY, option, "demos.bump=0.03,0.06", option, "demos.bump=0.04,0.05")
    assert line == f"lamic: error: {option} demos.bump: given twice; give all its values in one {option} demos.bump=v1,v2"


def test_a_key_inside_another_swept_key_is_refused(workdir, no_cluster):
    line = refused(workdir, "sweep", "--config", TOY, "--grid", "obstacle.position=[0.3, 0.0],[0.4, 0.0]",
                   "--grid", "obstacle.position.0=0.2,0.3")
    assert "keys 'obstacle.position' and 'obstacle.position.0' overlap" in line


# --- until -------------------------------------------------------------------------------------------

TOY_STAGES = "demos, train-cdmp, evaluate, scan, report"
ARM_STAGES = "demos, fit, fuse, train-cdmp, learn-hyper, control, simulate, evaluate, report"


@pytest.mark.parametrize(("config", "until", "stages"), [(TOY, "learn-hyper", TOY_STAGES), ("configs/icub_transport.yaml", "scan", ARM_STAGES)])
def test_until_must_be_a_stage_of_the_base_configs_pipeline(workdir, no_cluster, config, until, stages):
    if config != TOY:
        (workdir / config).write_bytes((REPO / config).read_bytes())
    line = refused(workdir, "sweep", "--config", config, "--grid", "demos.dt=0.002,0.004", "--until", until)
    kind = "toy" if config == TOY else "arm"
    assert line == f"lamic: error: --until {until!r}: not a stage of the {kind} pipeline of {config.split('/')[-1]}; its stages are {stages}"


@pytest.mark.parametrize(("until", "message"), [("evaluat", "not a stage of the toy pipeline"), ("3", "expected the name of a stage")])
def test_a_sweep_files_until_must_be_a_stage_too(workdir, no_cluster, until, message):
    file = workdir / "configs" / "bad.yaml"
    file.write_text(f"base: toy.yaml\ngrid:\n  demos.bump: [0.03, 0.06]\nuntil: {until}\n")
    line = refused(workdir, "sweep", "configs/bad.yaml")
    assert line.startswith("lamic: error: configs/bad.yaml: until") and message in line, line
