"""Sweeps over random scenes (issue 23): the scenes a sweep file draws, the variants they make,
and the verdicts counted over the feasible cases."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pipeline.config import load_config
from pipeline.errors import LamicError
from pipeline.experiments import scenes, sweep
from pipeline.verdicts import FAILS, HOLDS, UNDECIDED
from pipeline.verdicts import scenes as scene_verdicts
from tests.conftest import REPO

SPEC = {"seed": 7, "count": 40, "obstacles": [1, 3], "anchors": [[0.2, 0.03], [0.5, 0.05], [0.8, 0.03]],
        "offset": 0.03, "radius": [0.0, 0.04], "moving": 0.3, "speed": [0.1, 0.5], "safety_radius": 0.05}


def _polyline_distance(point, anchors) -> float:
    best = math.inf
    for a, b in zip(anchors[:-1], anchors[1:]):
        a, b, p = np.asarray(a), np.asarray(b), np.asarray(point)
        s = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(p - (a + s * (b - a)))))
    return best


def test_the_scenes_are_drawn_from_their_seed_within_every_range():
    drawn = scenes.draw(SPEC, "s.yaml: scenes")
    assert drawn == scenes.draw(dict(SPEC), "again") and drawn != scenes.draw({**SPEC, "seed": 8}, "other")
    assert len(drawn) == 40
    counts = [len(s) for s in drawn]
    assert min(counts) >= 1 and max(counts) <= 3 and len(set(counts)) == 3
    obstacles = [o for s in drawn for o in s]
    assert all(0.0 <= o["radius"] <= 0.04 and o["safety_radius"] == 0.05 for o in obstacles)
    # each centre within the offset box (a cube: sqrt(2) x offset in 2-D) of the polyline, 0.1 mm rounding aside
    assert max(_polyline_distance(o["position"], SPEC["anchors"]) for o in obstacles) <= 0.03 * math.sqrt(2) + 1e-4
    moving = [o for o in obstacles if "velocity" in o]
    assert 0.15 < len(moving) / len(obstacles) < 0.45  # 30 % of about 80 draws
    assert all(0.1 - 1e-4 <= float(np.linalg.norm(o["velocity"])) <= 0.5 + 1e-4 for o in moving)


def test_every_drawn_scene_is_a_valid_obstacles_list_of_the_toy():
    for scene in scenes.draw({**SPEC, "count": 10}, "s"):
        config = load_config(REPO / "configs" / "toy.yaml", ["obstacle=null", f"obstacles={scene!r}".replace("'", '"')])
        assert len(config.scene) == len(scene)


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"count": 0}, "count: expected an integer in [1, 1000], got 0"),
        ({"obstacles": [3, 1]}, "obstacles: expected [low, high], integers with 1 <= low <= high <= 20"),
        ({"radius": [0.0]}, "radius: expected [low, high]"),
        ({"moving": 1.5}, "moving: expected a number in [0, 1], got 1.5"),
        ({"anchors": [[0.0, 0.0], [1.0, 0.0, 0.0]]}, "anchors: expected a list of 1-1000 points"),
        ({"safety_radius": True}, "safety_radius: expected a number"),
        ({"extra": 1}, "unknown key 'extra'"),
        ({"ends": {"start": [0.0, 0.0], "goal": [1.0, 0.0]}}, "ends: expected a mapping with exactly duration, goal, margin, start"),
        ({"ends": {"start": [0.0], "goal": [1.0, 0.0], "duration": 1.0, "margin": 0.0}}, "ends: start: expected a point of 2"),
        ({"ends": {"start": [0.5, 0.05], "goal": [1.0, 0.0], "duration": 1.0, "margin": 1.0}},
         "ends: no obstacle of 1000 drawn keeps the start and goal clear"),
    ],
)
def test_a_bad_scenes_section_is_one_line_naming_the_key(change, fragment):
    with pytest.raises(LamicError) as err:
        scenes.draw({**SPEC, **change}, "s.yaml: scenes")
    assert str(err.value).startswith("s.yaml: scenes: ") and fragment in str(err.value)


ENDS = {"start": [0.0, 0.0], "goal": [1.0, 0.0], "duration": 0.2, "margin": 0.05}


def test_with_ends_every_obstacle_leaves_the_start_and_the_goal_clear_and_without_them_the_draw_is_as_before():
    spec = {**SPEC, "anchors": [[0.0, 0.0], [0.5, 0.05], [1.0, 0.0]], "count": 60}
    free, kept = scenes.draw(spec, "s"), scenes.draw({**spec, "ends": ENDS}, "s")
    assert free == scenes.draw(spec, "s") and kept == scenes.draw({**spec, "ends": ENDS}, "s")

    def clearances(drawn):
        out = []
        for o in (o for scene in drawn for o in scene):
            p, v = np.asarray(o["position"]), np.asarray(o.get("velocity", [0.0, 0.0]))
            reach = o["radius"] + o["safety_radius"]
            out.append(min(np.linalg.norm(p - ENDS["start"]), np.linalg.norm(p + ENDS["duration"] * v - ENDS["goal"])) - reach)
        return np.array(out)

    assert clearances(kept).min() > ENDS["margin"]
    assert clearances(free).min() < ENDS["margin"]  # the anchors reach both ends: unconditioned draws cover them
    assert len(kept) == 60 and {len(s) for s in kept} == {1, 2, 3}  # a redraw replaces an obstacle, not a scene


def test_a_missing_key_is_named():
    with pytest.raises(LamicError, match="missing key 'seed'"):
        scenes.draw({k: v for k, v in SPEC.items() if k != "seed"}, "s")


def test_a_scenes_sweep_makes_one_variant_per_scene_and_seed_and_shows_each_by_what_it_holds(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(f"base: {REPO / 'configs' / 'toy.yaml'}\nscenes: {SPEC | {'count': 4}}\nseeds: [0, 1]\n".replace("'", '"'))
    plan = sweep.read(path)
    variants = plan.variants()
    assert len(variants) == 8
    first = variants[0]
    assert "obstacle=null" in first.overrides and any(o.startswith("obstacles=[") for o in first.overrides)
    assert set(first.values) == {"scene", "scene obstacles", "scene moving", "scene largest radius"}
    assert variants[0].values["scene"] == variants[1].values["scene"]  # one scene, two seeds
    assert len({v.values["scene"] for v in variants}) == 4
    path.write_text(path.read_text() + "zip: {obstacles: [[], [{position: [0.3, 0.1]}]]}\n")
    with pytest.raises(LamicError, match="scenes: draws the obstacles itself"):
        sweep.read(path)


def _frame(hand, links, learned=None, fixed=None):
    frame = pd.DataFrame({"status": "ok", scene_verdicts.HAND: hand, scene_verdicts.LINKS: links})
    if learned is not None:
        frame[scene_verdicts.LEARNED], frame[scene_verdicts.FIXED] = learned, fixed
    return frame


def test_the_sweeps_verdicts_count_the_feasible_cases_only():
    # 10 cases: 2 infeasible (NaN hand row); of the 8 feasible the hand keeps r in 7 (0.875 >= 0.8),
    # no link touches in 7 (0.875 < 0.9)
    hand = [1, 1, 1, 1, 1, 1, 1, 0, math.nan, math.nan]
    links = [1, 1, 1, 1, 1, 1, 0, 1, 0, 0]
    rows = {r.claim: r for r in scene_verdicts.rows(_frame(hand, links, [0.9] * 5 + [0.5] * 5, [0.8] * 10))}
    hand_row, links_row = rows["the field bypasses the obstacle (§4.2)"], rows["no arm link touches an obstacle (issue 23)"]
    assert (hand_row.value, hand_row.n, hand_row.verdict) == (0.875, 8, HOLDS)
    assert (links_row.value, links_row.n, links_row.verdict) == (0.875, 8, FAILS)
    learned = rows["the learned policy beats the best fixed (γ, β) on held-out scenes"]
    assert learned.n == 8 and learned.value == pytest.approx((5 * 0.1 - 3 * 0.3) / 8) and learned.verdict == FAILS
    assert scene_verdicts.counts(_frame(hand, links, [0.9] * 5 + [0.5] * 5, [0.8] * 10)) == {
        "ran": 10, "feasible": 8, "infeasible": 2, "links_infeasible": 0, "wins": 5, "ties": 0, "losses": 3}
    # a link row infeasible (the arm's goal posture met at the end) leaves its case out of that share only
    links[6] = math.nan
    rows = {r.claim: r for r in scene_verdicts.rows(_frame(hand, links, [0.9] * 10, [0.8] * 10))}
    links_row = rows["no arm link touches an obstacle (issue 23)"]
    assert (links_row.value, links_row.n, links_row.verdict) == (1.0, 7, HOLDS)
    assert rows["the field bypasses the obstacle (§4.2)"].n == 8
    assert scene_verdicts.counts(_frame(hand, links, [0.9] * 10, [0.8] * 10))["links_infeasible"] == 1


def test_no_feasible_case_leaves_the_shares_undecided_and_a_table_without_scenes_has_none():
    rows = scene_verdicts.rows(_frame([math.nan] * 3, [1, 1, 1]))
    assert {r.verdict for r in rows} == {UNDECIDED}
    assert scene_verdicts.rows(pd.DataFrame({"status": ["ok"], "x": [1.0]})) == []
