"""The scene figures of the arm report (pipeline.report.scene, issue 23 item 8): the scene in 3-D,
each obstacle's distance to the hand and the links, and the arm's filmstrip; core.chain's joint
origins against pinocchio; and the arm report writing the three files for a scene of two
obstacles, one of them moving.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import pytest  # noqa: E402
import yaml  # noqa: E402
from PIL import Image  # noqa: E402

from pipeline.core.chain import fk_jacobian, joint_origins  # noqa: E402
from pipeline.report import drawing, scene  # noqa: E402
from pipeline.robots import UrdfArm  # noqa: E402
from pipeline.stages.arm.report import arm_polylines  # noqa: E402
from tests.conftest import REPO, SMALL, lamic  # noqa: E402

DPI = 40
FIGURES = ("fig_scene.png", "fig_clearance.png", "fig_filmstrip.png")
K = 41
SAFETY = 0.05


def _pixels(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def _png(data: bytes) -> Image.Image:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = Image.open(io.BytesIO(data))
    image.load()
    assert image.mode == "RGB" and min(image.size) > 50
    return image


def _scene(kind: str):
    """(t, executed, bare, centres (K, M, 3), radii, links (K, L, M), arm (K, P, 3)) of a made-up
    motion past one static point obstacle, or past three, the second moving."""
    t = np.linspace(0.0, 8.0, K)
    s = t / t[-1]
    bare = np.stack([0.25 + 0.05 * s, -0.3 + 0.3 * s, 0.62 + 0.2 * s], axis=1)
    executed = bare + np.array([0.0, 0.0, 0.06])[None] * np.sin(np.pi * s)[:, None]
    if kind == "static":
        centres = np.broadcast_to(np.array([0.31, -0.25, 0.73]), (K, 1, 3)).copy()
        radii = np.array([0.0])
    else:
        fixed = np.array([[0.31, -0.25, 0.73], [0.0, 0.0, 0.0], [0.37, -0.11, 0.79]])
        centres = np.repeat(fixed[None], K, axis=0)
        centres[:, 1] = np.array([0.35, -0.15, 0.70]) + t[:, None] * np.array([-0.01, 0.0, 0.005])
        radii = np.array([0.0, 0.02, 0.03])
    shoulder = np.array([0.06, -0.12, 0.78])
    elbow = shoulder + np.array([0.1, -0.05, -0.1]) + 0.03 * np.sin(np.pi * s)[:, None]
    arm = np.stack([np.broadcast_to(shoulder, (K, 3)), elbow, 0.5 * (elbow + executed), executed], axis=1)
    # each link's distance: the nearest of its points to each obstacle's surface, less a link's size
    links = np.linalg.norm(arm[:, :, None] - centres[:, None], axis=-1) - radii[None, None] - 0.02
    return t, executed, bare, centres, radii, links, arm


def _calls(kind: str) -> dict[str, tuple]:
    t, executed, bare, centres, radii, links, arm = _scene(kind)
    hand = np.linalg.norm(executed[:, None] - centres, axis=-1) - radii
    unperturbed = np.linalg.norm(bare[:, None] - centres, axis=-1) - radii
    names = [f"link_{j}" for j in range(links.shape[1])]
    near, link, obstacle = np.unravel_index(np.argmin(links), links.shape)
    describe = scene.describe(centres, radii)
    return {
        "scene": (scene.scene_figure, (t, executed, bare, centres, radii, SAFETY, DPI)),
        "clearance": (scene.clearance_figure, (t, hand, unperturbed, links, names, describe, SAFETY, DPI, "link_3")),
        "clearance, no links": (scene.clearance_figure, (t, hand, unperturbed, None, [], describe, SAFETY, DPI)),
        "clearance, hand alone": (scene.clearance_figure, (t, hand, None, None, [], describe, SAFETY, DPI)),
        "filmstrip": (scene.filmstrip_figure, (t, arm, executed, centres, radii, SAFETY, DPI,
                                               (int(near), f"closest approach: {names[link]} to obstacle {obstacle}"))),
        "filmstrip, no highlight": (scene.filmstrip_figure, (t, arm, executed, centres, radii, SAFETY, DPI)),
    }


CALLS = list(_calls("static"))


@pytest.mark.parametrize("kind", ["static", "moving"], ids=["one static obstacle", "three, one moving"])
@pytest.mark.parametrize("name", CALLS)
def test_each_figure_is_a_png_drawn_the_fast_way_with_matplotlibs_pixels(monkeypatch, kind, name):
    function, args = _calls(kind)[name]
    fast = function(*args)
    monkeypatch.setattr(drawing, "EXACT", True)
    exact = function(*args)
    _png(fast)
    assert np.array_equal(_pixels(fast), _pixels(exact))


def test_the_instants_spread_over_the_motion_and_keep_the_closest_approach():
    assert scene.instants(201).tolist() == [0, 40, 80, 120, 160, 200]
    assert scene.instants(201, keep=107).tolist() == [0, 40, 80, 107, 160, 200]  # 107 replaces 120, the nearest
    assert scene.instants(201, keep=3).tolist() == [0, 3, 80, 120, 160, 200]  # never the start or the end
    assert scene.instants(201, keep=200).tolist() == [0, 40, 80, 120, 160, 200]
    assert scene.instants(4).tolist() == [0, 1, 2, 3]


def test_a_moving_obstacle_is_told_from_a_static_one_and_described():
    _, _, _, centres, radii, _, _ = _scene("moving")
    assert scene.moving(centres).tolist() == [False, True, False]
    described = scene.describe(centres, radii)
    assert described[0] == "obstacle 0 at (0.31, -0.25, 0.73), a point"
    assert described[1] == "obstacle 1 moving from (0.35, -0.15, 0.7) to (0.27, -0.15, 0.74), radius 20 mm"
    assert described[2].endswith("radius 30 mm")


def test_the_nearest_link_is_named_in_the_clearance_legend(monkeypatch):
    labels = []
    legend = plt.Axes.legend

    def recording(ax, *args, **kwargs):
        labels.append([h.get_label() for h in kwargs["handles"]])
        return legend(ax, *args, **kwargs)

    monkeypatch.setattr(plt.Axes, "legend", recording)
    t, executed, bare, centres, radii, links, _ = _scene("moving")
    hand = np.linalg.norm(executed[:, None] - centres, axis=-1) - radii
    names = [f"link_{j}" for j in range(links.shape[1])]
    scene.clearance_figure(t, hand, None, links, names, scene.describe(centres, radii), SAFETY, DPI, "link_3")
    assert len(labels) == 3
    for i, panel in enumerate(labels):
        nearest = int(np.argmin(links[:, :, i].min(axis=0)))
        closest = 1e3 * links[:, nearest, i].min()
        assert panel[0].startswith(f"nearest link, link_{nearest}: closest {closest:.1f} mm")
        assert any(label.startswith("hand point, executed") for label in panel)
        assert (nearest == 3) != any(label.startswith("the hand's link, link_3") for label in panel)


def _arm4(joints=("elbow", "yaw", "wrist", "shoulder")):
    return UrdfArm(REPO / "tests" / "data" / "arm4.urdf", list(joints), "tool", [0.1, -0.2, 0.3], [0.3, -0.2, 1.0],
                   {"gripper": 0.02}, "test")


def _pinocchio_origins(urdf: Path, robot, q, locked: dict, base_xyz, base_rpy) -> np.ndarray:
    """Every chain joint's origin in the world through pinocchio's full model, (n, 3)."""
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    full = pin.neutral(model)
    for name, value in [*locked.items(), *zip(robot.joint_names, q)]:
        full[model.joints[model.getJointId(name)].idx_q] = value
    pin.forwardKinematics(model, data, full)
    rotation = pin.rpy.rpyToMatrix(*base_rpy)
    names = [robot.joint_names[c] for c in robot.chain.columns]  # the chain's joints, in its order
    return np.array([rotation @ data.oMi[model.getJointId(name)].translation + np.asarray(base_xyz) for name in names])


@pytest.mark.parametrize("name", ["icub", "arm4 in another joint order"])
def test_joint_origins_are_pinocchios_joint_placements(name, icub):
    import icub_models

    if name == "icub":
        robot, urdf, locked, base = icub, Path(icub_models.get_model_file("iCubGazeboV2_5")), {}, ([0.05, 0, 0.6], [0, 0, np.pi])
    else:
        robot, urdf, locked, base = _arm4(), REPO / "tests" / "data" / "arm4.urdf", {"gripper": 0.02}, ([0.1, -0.2, 0.3], [0.3, -0.2, 1.0])
    rng = np.random.default_rng(3)
    for q in rng.uniform(robot.limits.lower, robot.limits.upper, (5, robot.n_joints)):
        origins = joint_origins(robot.chain, q)
        assert origins.shape == (robot.chain.n_joints, 3)
        np.testing.assert_allclose(origins, _pinocchio_origins(urdf, robot, q, locked, *base), rtol=0, atol=1e-12)


def test_the_icub_hand_is_its_tip_joints_origin_and_the_last_point_of_the_arm(icub):
    chain = icub.chain
    assert not np.any(chain.tip_offset)  # r_hand sits at the wrist's last joint
    q = np.random.default_rng(5).uniform(icub.limits.lower, icub.limits.upper, (4, icub.n_joints))
    arms = arm_polylines(chain, q)
    assert arms.shape == (4, chain.n_joints, 3)  # a serial chain: every joint, no extra tip point
    for k in range(q.shape[0]):
        x = fk_jacobian(chain, q[k])[0]
        np.testing.assert_allclose(joint_origins(chain, q[k])[chain.tip_joint], x, rtol=0, atol=1e-15)
        np.testing.assert_allclose(arms[k, -1], x, rtol=0, atol=1e-15)
        np.testing.assert_allclose(arms[k, -1], icub.fk_jacobian(q[k])[0], rtol=0, atol=1e-12)


def test_an_arm_whose_hand_lies_off_its_joint_ends_at_the_hand():
    robot = _arm4()
    q = np.random.default_rng(6).uniform(robot.limits.lower, robot.limits.upper, (3, robot.n_joints))
    arms = arm_polylines(robot.chain, q)
    assert arms.shape == (3, robot.chain.n_joints + 1, 3)
    for k in range(3):
        np.testing.assert_allclose(arms[k, -1], robot.fk_jacobian(q[k])[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(arms[k, :-1], joint_origins(robot.chain, q[k]), rtol=0, atol=0)


# The shipped iCub config with a second obstacle, a 3 cm sphere that rises past the path's far end
TWO = "configs/icub_scene_figures.yaml"


@pytest.fixture(scope="module")
def two_obstacles(tmp_path_factory):
    root = tmp_path_factory.mktemp("scene")
    config = yaml.safe_load((REPO / "configs" / "icub_transport.yaml").read_text())
    config["run"]["name"] = "scene_figures"
    paper = config.pop("obstacle")
    config["obstacles"] = [paper, {"position": [0.37, -0.11, 0.76], "velocity": [0.0, 0.0, 0.005], "radius": 0.03,
                                   "safety_radius": paper["safety_radius"]}]
    (root / "configs").mkdir()
    (root / TWO).write_text(yaml.safe_dump(config))
    cwd = os.getcwd()
    os.chdir(root)
    try:
        result = lamic("run", "--config", TWO, "--quiet", *SMALL)
    finally:
        os.chdir(cwd)
    assert result.exit_code == 0, result.stderr
    return root / "reports" / "scene_figures"


def test_the_arm_report_draws_the_scene_figures_for_two_obstacles_one_moving(two_obstacles):
    report = (two_obstacles / "report.md").read_text()
    html = (two_obstacles / "report.html").read_text()
    for name in FIGURES:
        _png((two_obstacles / name).read_bytes())
        assert f"({name})" in report
    assert html.count("data:image/png;base64,") == 16  # the ten figures before, these three and simulate's three
