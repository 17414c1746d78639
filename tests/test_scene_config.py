"""Scenes in the config (issue 23): the obstacles list beside the one-obstacle shorthand, and
every refusal of a scene as one line naming the obstacle and the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.config import load_config, section_dump
from pipeline.errors import LamicError

ROOT = Path(__file__).resolve().parent.parent
TOY = ROOT / "configs" / "toy.yaml"
ARM = ROOT / "configs" / "icub_transport.yaml"
TWO = "obstacles=[{position: [0.3, 0.0]}, {position: [0.6, 0.1], radius: 0.02, velocity: [0.0, -0.1]}]"


def refused(path, *overrides) -> str:
    with pytest.raises(LamicError) as err:
        load_config(path, list(overrides))
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"{path}: ")
    return message


def test_a_config_without_any_obstacle_names_the_key(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("run: {name: a}\nrobot: {kind: point}\n")
    assert "obstacle: Field required (one obstacle; or obstacles, a list of them)" in refused(path)


def test_a_list_of_obstacles_replaces_the_shorthand():
    config = load_config(TOY, ["obstacle=null", TWO])
    assert [o.position for o in config.scene] == [[0.3, 0.0], [0.6, 0.1]]
    assert config.scene_key == "obstacles" and config.safety_radius == 0.05
    assert config.scene[1].moving and not config.scene[0].moving
    assert config.scene[1].centre_at(0.5) == pytest.approx([0.6, 0.05])


def test_the_shorthand_hashes_as_before_scenes_existed():
    """New keys at their defaults stay out of the stages' config hash; given, they enter it."""
    plain = section_dump(load_config(TOY), ("obstacle", "obstacles", "train_cdmp"))
    assert plain["obstacle"] == {"position": [0.3, 0.0], "safety_radius": 0.05}
    assert "obstacles" not in plain and "falloff" not in plain["train_cdmp"]["fields"]["fajen"]
    explicit = section_dump(load_config(TOY, ["obstacle.radius=0", "train_cdmp.fields.fajen.falloff=0"]), ("obstacle", "train_cdmp"))
    assert explicit == {k: plain[k] for k in ("obstacle", "train_cdmp")}
    sized = section_dump(load_config(TOY, ["obstacle.radius=0.01", "train_cdmp.fields.fajen.falloff=5"]), ("obstacle", "train_cdmp"))
    assert sized["obstacle"]["radius"] == 0.01 and sized["train_cdmp"]["fields"]["fajen"]["falloff"] == 5.0


@pytest.mark.parametrize(
    ("overrides", "fragment"),
    [
        ([TWO], "give the obstacles as a list under obstacles, or one under obstacle; not both"),
        (["obstacle=null"], "give the obstacles as a list under obstacles, or one under obstacle; not both, not neither"),
        (["obstacle=null", "obstacles=[]"], "obstacles: List should have at least 1 item"),
        (["obstacle={safety_radius: 0.05}"], "obstacle: give position (or a path)"),
        (["obstacle.path=[[0, 0.3, 0.0], [1, 0.3, 0.1]]"], "a path gives the position and the velocity"),
        (["obstacle.velocity=[0.1, 0, 0]"], "velocity needs 2 coordinates, as position has"),
        (["obstacle.position=null", "obstacle.path=[[0, 0.3, 0.0], [0, 0.3, 0.1]]"], "path: waypoint times must increase"),
        (["obstacle.position=null", "obstacle.path=[[0, 0.3, 0.0], [1, 0.3, 0.1, 0.2]]"], "every waypoint needs the same number"),
        (["obstacle.position=null", "obstacle.path=[[0, 0.3, 0.0], [0.5, 0.3, 0.1]]"],
         "obstacle.path runs from t = 0 s to 0.5 s; it must cover the motion, 0 to 1 s"),
        (["obstacle.position=null", "obstacle.path=[[0.1, 0.3, 0.0], [2, 0.3, 0.1]]"], "it must cover the motion"),
        (["obstacle.radius=0.01"] + ["obstacle.position=[0.0, 0.055]"],
         "obstacle.position lies 0.055 m from demos.start, inside its radius plus safety radius, 0.06 m: the motion would start in collision"),
        (["obstacle.position=[1.0, 0.03]"], "obstacle.position lies 0.03 m from demos.goal, inside the safety radius 0.05 m: the motion would end in collision"),
        (["obstacle.position=[1.0, 0.5]", "obstacle.velocity=[0.0, -2.5]"],
         "obstacle.centre at t = 0.2 s lies 0 m from demos.goal, inside the safety radius 0.05 m: the motion would end in collision"),
        (["obstacle=null", "obstacles=[{position: [0.3, 0.0]}, {position: [0.6, 0.1], safety_radius: 0.03}]"],
         "obstacles.1.safety_radius: 0.03 m differs from obstacles.0's 0.05 m; a scene keeps one safety radius"),
        (["obstacle=null", "obstacles=[{position: [0.3, 0.0]}, {position: [0.6, 0.1, 0.0]}]"],
         "obstacles.1.position needs 2 coordinates (robot.dim), got 3"),
        (["obstacle.radius=-0.01"], "obstacle.radius: Input should be greater than or equal to 0"),
        (["obstacle.velocity=[0.0, .nan]"], "obstacle.velocity.1"),
    ],
)
def test_a_bad_scene_is_one_line_naming_the_obstacle(overrides, fragment):
    assert fragment in refused(TOY, *overrides)


def test_an_arm_scene_needs_three_coordinates_and_a_covering_path():
    assert "obstacles.0.position needs 3 coordinates for an arm, got 2" in refused(ARM, "obstacle=null", "obstacles=[{position: [0.3, 0.1]}]")
    message = refused(ARM, "obstacle.position=null", "obstacle.path=[[0, 0.3, -0.25, 0.7], [4, 0.3, -0.2, 0.7]]")
    assert "obstacle.path runs from t = 0 s to 4 s; it must cover the motion, 0 to 9.28 s" in message
    config = load_config(ARM, ["obstacle=null", "obstacles=[{position: [0.31, -0.25, 0.73]}, {position: [0.3, -0.1, 0.8], radius: 0.03}]"])
    assert len(config.scene) == 2 and config.scene[1].radius == 0.03


NEW_KEYS = {"obstacles", "radius", "velocity", "path", "falloff", "motion", "control_points"}


def _keys(node) -> set[str]:
    if isinstance(node, dict):
        return set(node) | {k for v in node.values() for k in _keys(v)}
    if isinstance(node, list):
        return {k for v in node for k in _keys(v)}
    return set()


@pytest.mark.parametrize("name", ["toy", "toy_straight", "icub_transport", "icub_transport_paper"])
def test_the_paper_configs_stage_hashes_hold_none_of_the_scene_keys(name):
    """What keeps their artifacts as they were (issue 23's first acceptance row): every stage's
    config hash is made of the keys it had before scenes existed."""
    from pipeline import stages

    config = load_config(ROOT / "configs" / f"{name}.yaml")
    for stage in stages.TOY if config.kind == "toy" else stages.ARM:
        assert not _keys(section_dump(config, stage.sections)) & NEW_KEYS, stage.name


@pytest.mark.parametrize("name", ["icub_two_obstacles", "icub_moving_obstacle"])
def test_the_shipped_scene_configs_load_with_the_field_at_the_control_points(name):
    from pipeline.robots import control_points, make_robot

    config = load_config(ROOT / "configs" / f"{name}.yaml")
    assert config.train_cdmp.fields.fajen.falloff == 10.0 and config.train_cdmp.control_points is None
    points = control_points(config, make_robot(config))
    assert points.names[0] == "hand" and points.count == 4


def test_a_control_point_on_an_unknown_or_unmoving_frame_is_one_line_naming_it():
    from pipeline.robots import control_points, make_robot

    for frame, fragment in (("r_nowhere", "train_cdmp.control_points.0.frame: unknown frame 'r_nowhere'; valid frames (the links the joints move): r_arm_ft,"),
                            ("root_link", "train_cdmp.control_points.0.frame: frame 'root_link' moves with no active joint")):
        config = load_config(ARM, [f"train_cdmp.control_points=[{{frame: {frame}}}]"])
        with pytest.raises(LamicError) as err:
            control_points(config, make_robot(config))
        assert str(err.value).startswith(f"{ARM}: ") and fragment in str(err.value)
    assert control_points(load_config(ARM), make_robot(load_config(ARM))) is None  # [] : the hand alone
