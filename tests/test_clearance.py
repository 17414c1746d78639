"""Whole-arm clearance through the URDF's collision geometry (pipeline.clearance, issue 23 item 3).

The oracle is built without pinocchio's geometry: each link's STL is read here, placed by the
full (unreduced) model's forward kinematics and the URDF's collision origin, and put in the world
by the config's base (pinocchio's own rpy); distances to it are a minimum over its vertices and
over a fine sampling of its triangles, and inside/outside is ray parity.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pipeline.clearance import ArmClearance
from pipeline.core.chain import joint_origins
from pipeline.config import load_config
from pipeline.errors import LamicError
from pipeline.robots import PointRobot, UrdfArm, make_robot
from tests.conftest import REPO

ICUB = REPO / "configs" / "icub_transport.yaml"
ICUB_LINKS = ("r_shoulder_1", "r_shoulder_2", "r_shoulder_3", "r_upper_arm", "r_elbow_1", "r_forearm", "r_wrist_1",
              "r_hand")
# a base that is not its own transpose (the config's yaw = pi is), so that R and R^T differ
TILTED = ["robot.base_rpy=[0.3, -0.2, 2.5]", "robot.base_xyz=[0.1, -0.2, 0.7]"]
SUBDIVISIONS = 16


def _rpy(values) -> np.ndarray:
    return pin.rpy.rpyToMatrix(*(float(v) for v in values))


def _stl(path: Path) -> np.ndarray:
    """The triangles of a binary STL, shape (T, 3, 3), in the file's units."""
    raw = path.read_bytes()
    count = int(np.frombuffer(raw, "<u4", 1, 80)[0])
    assert len(raw) == 84 + 50 * count, f"{path} is not a binary STL"
    record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
    return np.frombuffer(raw, record, count, 84)["corners"].astype(float)


class Oracle:
    """The arm's link meshes in the world, from the URDF, the STL files and the full model's FK."""

    def __init__(self, config):
        import icub_models

        spec = config.robot
        self.urdf = Path(icub_models.get_model_file(spec.model))
        self.model = pin.buildModelFromUrdf(str(self.urdf))
        self.data = self.model.createData()
        self.joints = list(spec.joints)
        self.base_rotation, self.base_offset = _rpy(spec.base_rpy), np.asarray(spec.base_xyz, float)
        share_icub = icub_models.get_models_path().parent  # <share>/iCub, the package "iCub"
        self.links = {}
        for link in ET.parse(self.urdf).getroot().iter("link"):
            collision = link.find("collision")
            mesh = None if collision is None else collision.find("geometry/mesh")
            if mesh is None:  # no collision geometry, or a primitive (the feet's boxes)
                continue
            origin = collision.find("origin")
            rest = mesh.get("filename").removeprefix("package://iCub/")
            scale = np.array([float(s) for s in mesh.get("scale", "1 1 1").split()])
            xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()] if origin is not None else [0, 0, 0]
            rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()] if origin is not None else [0, 0, 0]
            self.links[link.get("name")] = (_stl(share_icub / rest) * scale, _rpy(rpy), np.array(xyz))

    def triangles(self, link: str, q) -> np.ndarray:
        """The link's triangles in the world at q (the arm's joint order), shape (T, 3, 3), m."""
        full = pin.neutral(self.model)
        for name, value in zip(self.joints, q):
            full[self.model.joints[self.model.getJointId(name)].idx_q] = value
        pin.framesForwardKinematics(self.model, self.data, full)
        frame = self.data.oMf[self.model.getFrameId(link, pin.FrameType.BODY)]
        corners, rotation, translation = self.links[link]
        in_root = (corners @ rotation.T + translation) @ frame.rotation.T + frame.translation
        return in_root @ self.base_rotation.T + self.base_offset


def _ray_parity_inside(point, triangles, rng) -> bool:
    """Inside a closed mesh iff a ray crosses it an odd number of times (majority of 3 random rays)."""
    a, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    votes = 0
    for direction in rng.normal(size=(3, 3)):
        h = np.cross(direction, e2)
        det = (e1 * h).sum(1)
        s = point - a
        u = (s * h).sum(1) / det
        cross = np.cross(s, e1)
        v = cross @ direction / det
        t = (cross * e2).sum(1) / det
        votes += int(((u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)).sum() % 2)
    return votes >= 2


@pytest.fixture(scope="module")
def icub_config():
    return load_config(ICUB)


@pytest.fixture(scope="module")
def clearance(icub_config):
    return ArmClearance(make_robot(icub_config))


@pytest.fixture(scope="module")
def oracle(icub_config):
    return Oracle(icub_config)


def _postures(config) -> np.ndarray:
    """The config's start, via and end postures and one drawn inside the limits, shape (4, n)."""
    arm = make_robot(config)
    drawn = np.random.default_rng(0).uniform(arm.limits.lower, arm.limits.upper)
    return np.array([config.demos.start, config.demos.via, config.demos.end, drawn])


def test_link_names_and_shapes(clearance):
    assert clearance.link_names == ICUB_LINKS
    q = np.zeros((5, 7))
    out = clearance.distances(q, np.zeros((5, 2, 3)), np.array([0.0, 0.1]))
    assert out.shape == (5, len(ICUB_LINKS), 2) and out.dtype == np.float64
    assert clearance.distances(np.zeros((0, 7)), np.zeros((0, 1, 3)), np.zeros(1)).shape == (0, 8, 1)
    for q, centres, radii in ((np.zeros((5, 6)), np.zeros((5, 1, 3)), np.zeros(1)),
                              (q, np.zeros((4, 1, 3)), np.zeros(1)),
                              (q, np.zeros((5, 1, 3)), np.zeros(2)),
                              (q, np.zeros((5, 1, 3)), np.array([-0.01])),
                              (q, np.full((5, 1, 3), np.nan), np.zeros(1))):
        with pytest.raises(ValueError):
            clearance.distances(q, centres, radii)


@pytest.mark.parametrize("overrides", [[], TILTED], ids=["config base", "tilted base"])
def test_a_point_distance_matches_the_meshes_placed_by_forward_kinematics(overrides, clearance, icub_config):
    config = load_config(ICUB, overrides) if overrides else icub_config
    measured = ArmClearance(make_robot(config)) if overrides else clearance
    oracle = Oracle(config)
    rng = np.random.default_rng(1)
    for q in _postures(config):
        meshes = [oracle.triangles(link, q) for link in ICUB_LINKS]
        # three points near each link, inside or outside it, at 3 mm, 2 cm and 6 cm from a vertex
        directions = rng.normal(size=(len(ICUB_LINKS), 3, 3))
        directions *= (np.array([0.003, 0.02, 0.06]) / np.linalg.norm(directions, axis=2))[:, :, None]
        points = np.array([m.reshape(-1, 3)[rng.integers(3 * len(m))] for m in meshes])[:, None] + directions
        got = measured.distances(np.tile(q, (points.size // 3, 1)), points.reshape(-1, 1, 3), np.zeros(1))
        got = got[:, :, 0].reshape(len(ICUB_LINKS), 3, len(ICUB_LINKS))
        for l, triangles in enumerate(meshes):
            # every point of a triangle lies within its longest edge / sqrt(3) of a corner
            reach = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1) / np.sqrt(3)
            for p, d in zip(points[l], np.abs(got[l, :, l])):
                to_corners = np.linalg.norm(triangles - p, axis=2).min(axis=1)
                nearest_corner = to_corners.min()
                # coal's distance is to the surface: never beyond the nearest vertex, nor nearer
                # than the nearest vertex less the mesh's resolution
                assert d <= nearest_corner + 1e-9
                assert d >= nearest_corner - reach.max() - 1e-9
                # finer: the triangles that can hold the nearest point, sampled on a 1/16 grid
                near = triangles[to_corners <= nearest_corner + reach]
                i, j = np.meshgrid(np.arange(SUBDIVISIONS + 1), np.arange(SUBDIVISIONS + 1))
                keep = i + j <= SUBDIVISIONS
                u, v = i[keep] / SUBDIVISIONS, j[keep] / SUBDIVISIONS
                samples = (near[:, None, 0] + u[:, None] * (near[:, None, 1] - near[:, None, 0])
                           + v[:, None] * (near[:, None, 2] - near[:, None, 0]))
                sampled = np.linalg.norm(samples - p, axis=2).min()
                resolution = np.linalg.norm(near - np.roll(near, 1, axis=1), axis=2).max() / SUBDIVISIONS / np.sqrt(3)
                assert sampled - resolution - 1e-9 <= d <= sampled + 1e-9


def test_inside_a_link_is_negative_and_outside_positive(clearance, oracle, icub_config):
    rng = np.random.default_rng(2)
    q = np.array(icub_config.demos.via)
    for l, link in enumerate(ICUB_LINKS):
        triangles = oracle.triangles(link, q)
        low, high = triangles.reshape(-1, 3).min(0), triangles.reshape(-1, 3).max(0)
        points = rng.uniform(low, high, (25, 3))  # the link's world bounding box
        inside = np.array([_ray_parity_inside(p, triangles, rng) for p in points])
        got = clearance.distances(np.tile(q, (len(points), 1)), points[:, None], np.zeros(1))[:, l, 0]
        assert np.array_equal(got < 0, inside), link
        assert 0 < inside.sum() < len(points), link  # both kinds were tried


def test_an_obstacle_on_a_link_touches_or_overlaps_it(clearance, oracle, icub_config):
    q = np.array(icub_config.demos.start)
    l = ICUB_LINKS.index("r_forearm")
    triangles = oracle.triangles("r_forearm", q)
    corner = triangles[7, 1]
    area = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    big = int(np.argmax(np.linalg.norm(area, axis=1)))
    normal = area[big] / np.linalg.norm(area[big])  # outward: the STL's triangles turn counter-clockwise
    centroid = triangles[big].mean(axis=0)
    centres = np.array([corner, corner, centroid - 1e-3 * normal, centroid + 1e-3 * normal])
    radii = np.array([0.0, 0.01, 0.0, 0.0])
    got = clearance.distances(q[None], centres[None], radii)[0, l]
    assert abs(got[0]) <= 1e-9  # a point on a vertex
    assert got[1] == pytest.approx(-0.01, abs=1e-9)  # a ball centred there
    assert -1e-3 - 1e-9 <= got[2] < 0  # 1 mm inside, under the largest triangle
    assert 0 < got[3] <= 1e-3 + 1e-9  # 1 mm outside, over it


def test_the_radius_shifts_the_distance_by_exactly_itself(clearance, icub_config):
    q = _postures(icub_config)
    rng = np.random.default_rng(3)
    centre = np.array(icub_config.obstacle.position) + rng.normal(0, 0.05, (len(q), 1, 3))
    radii = np.array([0.0, 0.01, 0.05, 0.3])
    got = clearance.distances(q, np.repeat(centre, len(radii), axis=1), radii)
    np.testing.assert_allclose(got - got[:, :, :1], -np.broadcast_to(radii, got.shape), rtol=0, atol=1e-12)
    assert np.any(got[:, :, 0] > 0.3) and np.any(got[:, :, 0] < 0.05)  # some links pass through zero


def test_a_moving_obstacle_is_measured_step_by_step(clearance, oracle, icub_config):
    # near (1 mm off the hand), far, near again: a result object that kept its smallest distance
    # from an earlier call, or a centre taken from the wrong step, would show
    postures = _postures(icub_config)
    q = postures[[0, 1, 1, 2, 3, 0]]
    hand = [oracle.triangles("r_hand", row)[0, 0] for row in q]
    centres = np.array([[hand[0] + [0, 0, 1e-3], [0.5, 0.5, 2.0]], [[0.5, -0.5, 0.0], hand[1]],
                        [hand[2] + [0.02, 0, 0], hand[2]], [[1.0, 1.0, 1.0], hand[3]],
                        [hand[4], [0.3, -0.2, 0.8]], [[0.0, 0.0, 3.0], hand[5] + [0, 1e-3, 0]]])
    radii = np.array([0.0, 0.02])
    together = clearance.distances(q, centres, radii)
    for k in range(len(q)):
        np.testing.assert_array_equal(together[k], clearance.distances(q[k:k + 1], centres[k:k + 1], radii)[0])
    for k in (4, 2, 0):  # and backwards, one step at a time
        np.testing.assert_array_equal(together[k], clearance.distances(q[k:k + 1], centres[k:k + 1], radii)[0])
    assert together[:, ICUB_LINKS.index("r_hand")].min() <= 1e-3 - 0.02 + 1e-9
    assert np.ptp(together[:, 0, 0]) > 0.5


def test_the_joint_order_is_the_arms(clearance, icub_config):
    spec = icub_config.robot
    order = [3, 0, 6, 1, 5, 2, 4]
    arm = make_robot(icub_config)
    permuted = ArmClearance(UrdfArm(arm._urdf, [spec.joints[i] for i in order], spec.frame, spec.base_xyz,
                                    spec.base_rpy, spec.locked, "test"))
    q = _postures(icub_config)
    centres = np.broadcast_to(np.array(icub_config.obstacle.position), (len(q), 1, 3))
    np.testing.assert_allclose(permuted.distances(q[:, order], centres, np.zeros(1)),
                               clearance.distances(q, centres, np.zeros(1)), rtol=0, atol=1e-12)


TOY_URDF = """<robot name="toy">
  <link name="base"><collision><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision></link>
  <link name="arm">
    <collision><origin xyz="0.2 0 0"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
    <collision><origin xyz="0.2 0 0.3"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <link name="hand"><collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="hand"/><origin xyz="0.4 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>
"""


def _to_box(point, centre, rotation, half) -> float:
    """Signed distance of a point to a box (centre, rotation, half sizes), negative inside."""
    excess = np.abs(rotation.T @ (point - centre)) - half
    return float(np.linalg.norm(np.maximum(excess, 0.0)) + min(excess.max(), 0.0))


def test_primitives_a_locked_joint_and_a_link_with_two_geometries(tmp_path):
    urdf = tmp_path / "toy.urdf"
    urdf.write_text(TOY_URDF)
    # j2 locked at 0.5 rad: the hand's sphere must ride on j1 at that posture
    arm = UrdfArm(urdf, ["j1"], "hand", [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], {"j2": 0.5}, "test")
    clearance = ArmClearance(arm)
    assert clearance.link_names == ("arm", "hand")  # the base's cylinder does not move
    theta = 0.7
    turn = pin.rpy.rpyToMatrix(0.0, 0.0, theta)
    lift = np.array([0.0, 0.0, 1.1])  # base_xyz + j1's origin
    boxes = [turn @ [0.2, 0, 0] + lift, turn @ [0.2, 0, 0.3] + lift]
    sphere = turn @ (np.array([0.4, 0, 0]) + pin.rpy.rpyToMatrix(0.0, 0.0, 0.5) @ [0.1, 0, 0]) + lift
    centres = np.array([boxes[0] + turn @ [0.01, 0, 0], boxes[0] + turn @ [0.08, 0, 0], boxes[0] + [0, 0, 0.2],
                        sphere + [0, 0.05, 0]])
    radii = np.array([0.0, 0.0, 0.0, 0.01])
    got = clearance.distances([[theta]], centres[None], radii)[0]
    to_arm = [min(_to_box(c, b, turn, 0.05) for b in boxes) - r for c, r in zip(centres, radii)]
    to_hand = [np.linalg.norm(c - sphere) - 0.02 - r for c, r in zip(centres, radii)]
    np.testing.assert_allclose(got, [to_arm, to_hand], rtol=0, atol=1e-6)
    assert to_arm[:3] == pytest.approx([-0.04, 0.03, 0.05])  # inside; beside; nearer the second box


def test_a_missing_mesh_or_a_point_robot_is_refused(tmp_path):
    urdf = tmp_path / "toy.urdf"
    urdf.write_text(TOY_URDF.replace('<box size="0.1 0.1 0.1"/>', '<mesh filename="package://nowhere/arm.stl"/>', 1))
    with pytest.raises(LamicError, match="package://nowhere/arm.stl could not be found"):
        ArmClearance(UrdfArm(urdf, ["j1"], "hand", [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], {}, "test"))
    with pytest.raises(LamicError, match="needs a URDF arm"):
        ArmClearance(PointRobot(3))


def test_an_obstacle_meeting_the_arm_at_its_goal_posture_at_the_end_makes_the_link_row_infeasible(icub_config, clearance):
    from pipeline.stages.arm.evaluate import goal_posture_clearance
    from pipeline.stages.shared.scene import scene_of

    robot = make_robot(icub_config)
    goal = np.asarray(icub_config.demos.end, dtype=float)
    elbow = joint_origins(robot.chain, goal)[3]  # r_elbow's origin, inside the arm's meshes
    # it arrives there at the end (t = 8 s), 8 cm away at the start
    scene = scene_of(load_config(REPO / "configs" / "icub_transport.yaml",
                                 [f"obstacle.position={(elbow + [0.0, 0.08, 0.0]).tolist()}", "obstacle.velocity=[0.0, -0.01, 0.0]"]))
    assert goal_posture_clearance(clearance, goal, scene, 8.0) < 0.0
    assert goal_posture_clearance(clearance, goal, scene, 0.0) > 0.0
    assert np.isnan(goal_posture_clearance(None, goal, scene, 8.0))  # no collision geometry: no verdict
