"""Robot kinematics behind one small interface: end-effector position, its Jacobian, joint limits.

Two kinds sit behind it:

* ``PointRobot``: the toy's point, whose coordinates are its Cartesian position (identity FK);
* ``UrdfArm``: a serial chain of a URDF through pinocchio, reduced to the configured joints with
  every other joint locked at a configured posture, placed in the world by a base transform.

Positions are in m in the world frame, joint values in rad (m for prismatic joints).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.core.chain import Chain
from pipeline.errors import LamicError


@dataclass(frozen=True)
class Limits:
    """Joint limits, each shape (n_joints,); lower < upper."""

    lower: np.ndarray
    upper: np.ndarray


class Robot:
    """The kinematics a stage needs. Subclasses set ``joint_names``, ``limits`` and ``task_dim``."""

    joint_names: tuple[str, ...]
    limits: Limits | None
    task_dim: int
    # the kinematics as a core.chain.Chain when the compiled rollout kernel applies, else None
    chain: Chain | None = None

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def fk_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position and Jacobian at one configuration.

        Parameters
        ----------
        q : ndarray, shape (n_joints,)

        Returns
        -------
        x : ndarray, shape (task_dim,)
            m, world frame.
        jacobian : ndarray, shape (task_dim, n_joints)
            dx/dq, m/rad.
        """
        raise NotImplementedError

    def fk_jacobian_batch(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``fk_jacobian`` for a batch: q (B, n_joints) -> x (B, task_dim), J (B, task_dim, n_joints)."""
        x = np.empty((q.shape[0], self.task_dim))
        jac = np.empty((q.shape[0], self.task_dim, self.n_joints))
        for b, row in enumerate(q):
            x[b], jac[b] = self.fk_jacobian(row)
        return x, jac

    def fk(self, q: np.ndarray) -> np.ndarray:
        """End-effector positions for a batch, shape (..., n_joints) -> (..., task_dim)."""
        q = np.asarray(q, dtype=float)
        flat = q.reshape(-1, self.n_joints)
        out = np.array([self.fk_jacobian(row)[0] for row in flat])
        return out.reshape(*q.shape[:-1], self.task_dim)

    def cartesian(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x = FK(q) and xd = J(q) qd for a batch, shapes (..., n_joints) -> (..., task_dim)."""
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        flat_q, flat_qd = q.reshape(-1, self.n_joints), qd.reshape(-1, self.n_joints)
        x = np.empty((flat_q.shape[0], self.task_dim))
        xd = np.empty_like(x)
        for k, (qk, qdk) in enumerate(zip(flat_q, flat_qd)):
            x[k], jac = self.fk_jacobian(qk)
            xd[k] = jac @ qdk
        shape = (*q.shape[:-1], self.task_dim)
        return x.reshape(shape), xd.reshape(shape)


class PointRobot(Robot):
    """Identity kinematics in 2-D or 3-D, with optional box limits."""

    def __init__(self, dim: int, limits: Limits | None = None):
        self.task_dim = dim
        self.joint_names = tuple("xyz"[:dim])
        self.limits = limits

    def fk_jacobian(self, q):
        q = np.asarray(q, dtype=float)
        return q.copy(), np.eye(self.task_dim)


def _rpy_matrix(rpy) -> np.ndarray:
    """Rotation matrix of roll-pitch-yaw angles (rad), R = Rz(yaw) Ry(pitch) Rx(roll) as in URDF."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


# pinocchio's axis-aligned revolute joints and their axes
_REVOLUTE_AXES = {"JointModelRX": np.array([1.0, 0.0, 0.0]), "JointModelRY": np.array([0.0, 1.0, 0.0]),
                  "JointModelRZ": np.array([0.0, 0.0, 1.0])}


def _choices(names) -> str:
    return ", ".join(sorted(names))


class UrdfArm(Robot):
    """A URDF chain through pinocchio, reduced to ``joints``; FK of ``frame``'s origin.

    Parameters
    ----------
    urdf : Path
        The URDF file.
    joints : list of str
        The active joints, in the order of q. Each must be a one-dimensional joint.
    frame : str
        The end-effector frame.
    base_xyz, base_rpy : sequence of 3 floats
        Placement of the URDF's root in the world (m, rad; URDF roll-pitch-yaw convention).
    locked : dict of str -> float
        Posture of locked joints; a locked joint not named here stays at its neutral value (0).
    source : str
        How to name the model in errors (the config key that chose it).
    """

    task_dim = 3

    def __init__(self, urdf: Path, joints, frame: str, base_xyz, base_rpy, locked: dict, source: str):
        import pinocchio as pin  # imported here so that the toy never loads it

        self._pin = pin
        if not Path(urdf).is_file():
            raise LamicError(f"{source}: URDF file {urdf} does not exist")
        try:
            model = pin.buildModelFromUrdf(str(urdf))
        except (ValueError, RuntimeError) as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise LamicError(f"{source}: {urdf} is not a readable URDF: {first}") from None
        names = [model.names[i] for i in range(1, model.njoints)]
        for key, group in (("joints", joints), ("locked", locked)):
            for name in group:
                if name not in names:
                    raise LamicError(f"{source}: robot.{key}: unknown joint {name!r}; valid joints: {_choices(names)}")
        for name in joints:
            if model.joints[model.getJointId(name)].nq != 1:
                raise LamicError(f"{source}: robot.joints: {name!r} is not a one-dimensional joint")
        reference = pin.neutral(model)
        for name, value in locked.items():
            if name in joints:
                raise LamicError(f"{source}: robot.locked: {name!r} is an active joint; lock only the others")
            reference[model.joints[model.getJointId(name)].idx_q] = value
        lock_ids = [model.getJointId(n) for n in names if n not in joints]
        reduced = pin.buildReducedModel(model, lock_ids, reference) if lock_ids else model
        if not reduced.existFrame(frame):
            bodies = [f.name for f in reduced.frames if f.type == pin.FrameType.BODY]
            raise LamicError(f"{source}: robot.frame: unknown frame {frame!r}; valid frames: {_choices(bodies)}")

        self._model = reduced
        # what pipeline.clearance needs to reduce the URDF's collision geometry the same way
        self._urdf, self._full_model, self._lock_ids, self._reference = Path(urdf), model, lock_ids, reference
        self._data = reduced.createData()
        self._frame = reduced.getFrameId(frame)
        # q follows the config's joint order; pinocchio's follows the URDF's.
        self._index = np.array([reduced.joints[reduced.getJointId(n)].idx_q for n in joints])
        self._columns = np.array([reduced.joints[reduced.getJointId(n)].idx_v for n in joints])
        self._q = pin.neutral(reduced)
        # When q already is pinocchio's configuration (the usual case), skip the reordering.
        self._natural = reduced.nq == len(joints) and np.array_equal(self._index, np.arange(len(joints)))
        lower = reduced.lowerPositionLimit[self._index].copy()
        upper = reduced.upperPositionLimit[self._index].copy()
        for name, lo, hi in zip(joints, lower, upper):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise LamicError(
                    f"{source}: joint {name!r} has limits [{lo:g}, {hi:g}] in {urdf}; need finite lower < upper"
                )
        self.joint_names = tuple(joints)
        self.limits = Limits(lower, upper)
        self._rotation = _rpy_matrix(base_rpy)
        self._offset = np.asarray(base_xyz, dtype=float)
        self.chain = self._revolute_chain()

    @property
    def shoulder(self) -> np.ndarray:
        """The world position of the first moving joint's origin (on the arm, its shoulder), m:
        it sits on the root link, so no joint moves it."""
        model = self._model
        return self._rotation @ model.jointPlacements[1].translation + self._offset

    def _revolute_chain(self) -> Chain | None:
        """The reduced model as a core.chain.Chain with the base folded in, or None if a joint
        is not revolute (the compiled rollout kernel handles revolute joints only)."""
        model = self._model
        column_of = {int(idx): c for c, idx in enumerate(self._index)}
        n = model.njoints - 1
        parents, rotations, translations, axes, columns = [], [], [], [], []
        for i in range(1, model.njoints):
            joint = model.joints[i]
            axis = _REVOLUTE_AXES.get(joint.shortname())
            if joint.shortname() == "JointModelRevoluteUnaligned":
                axis = np.asarray(joint.extract().axis, dtype=float)
            if axis is None or joint.idx_q not in column_of:
                return None
            placement = model.jointPlacements[i]
            rotation, translation = placement.rotation.copy(), placement.translation.copy()
            if model.parents[i] == 0:  # on the root: place it in the world
                rotation, translation = self._rotation @ rotation, self._rotation @ translation + self._offset
            parents.append(model.parents[i] - 1)
            rotations.append(rotation)
            translations.append(translation)
            axes.append(axis / np.linalg.norm(axis))
            columns.append(column_of[joint.idx_q])
        frame = model.frames[self._frame]
        if frame.parentJoint == 0:  # a frame on the root link does not move
            return None
        return Chain(
            parents=np.array(parents, dtype=np.int64),
            rotations=np.array(rotations).reshape(n, 3, 3),
            translations=np.array(translations).reshape(n, 3),
            axes=np.array(axes).reshape(n, 3),
            columns=np.array(columns, dtype=np.int64),
            tip_joint=int(frame.parentJoint) - 1,
            tip_offset=frame.placement.translation.copy(),
        )

    def dynamics(self):
        """The reduced model's rigid bodies for core.dynamics: the link each joint moves (its fixed
        children lumped in by the reduction), as core.chain.Inertias in the chain's joint order
        (pinocchio's), and the active joints' effort limits (n_joints,) N m in q order, np.inf
        where the URDF gives none (inf or 0)."""
        from pipeline.core.chain import Inertias

        model = self._model
        bodies = [model.inertias[i] for i in range(1, model.njoints)]
        inertias = Inertias(np.array([b.mass for b in bodies]), np.array([b.lever for b in bodies]).reshape(-1, 3),
                            np.array([b.inertia for b in bodies]).reshape(-1, 3, 3))  # fmt: skip
        effort = model.effortLimit[self._columns].astype(float)
        effort[~(np.isfinite(effort) & (effort > 0))] = np.inf
        return inertias, effort

    def control_points(self, points, source: str):
        """core.chain.ControlPoints of the hand (point 0) and ``points`` (config ControlPoint's:
        frame, offset m), each as a point in its moving joint's frame; None without a chain."""
        from pipeline.core.chain import ControlPoints

        chain, model = self.chain, self._model
        if chain is None:
            return None
        joints, offsets, names = [chain.tip_joint], [chain.tip_offset], ["hand"]
        for i, point in enumerate(points):
            key = f"{source}: train_cdmp.control_points.{i}.frame"
            if not model.existFrame(point.frame):
                moving = (f.name for f in model.frames if f.parentJoint > 0 and f.type == self._pin.FrameType.BODY)
                raise LamicError(f"{key}: unknown frame {point.frame!r}; valid frames (the links the joints move): {_choices(moving)}")
            frame = model.frames[model.getFrameId(point.frame)]
            if frame.parentJoint == 0:
                raise LamicError(f"{key}: frame {point.frame!r} moves with no active joint; the field there would do nothing")
            joints.append(int(frame.parentJoint) - 1)
            offsets.append(frame.placement.rotation @ np.asarray(point.offset, dtype=float) + frame.placement.translation)
            names.append(point.frame if not any(point.offset) else f"{point.frame}+offset")
        return ControlPoints(np.array(joints), np.array(offsets), tuple(names))

    def _model_frame(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Position and linear Jacobian of the frame in the URDF root's frame."""
        pin = self._pin
        if self._natural:
            full = q
        else:
            self._q[self._index] = q
            full = self._q
        # computeFrameJacobian runs the forward kinematics and places this one frame (~2 us).
        jac = pin.computeFrameJacobian(self._model, self._data, full, self._frame, pin.LOCAL_WORLD_ALIGNED)
        position = self._data.oMf[self._frame].translation
        return position, (jac[:3] if self._natural else jac[:3, self._columns])

    def fk_jacobian(self, q):
        x, jac = self._model_frame(q)
        return self._rotation @ x + self._offset, self._rotation @ jac

    def fk_jacobian_batch(self, q):
        x = np.empty((q.shape[0], 3))
        jac = np.empty((q.shape[0], 3, self.n_joints))
        for b in range(q.shape[0]):
            x[b], jac[b] = self._model_frame(q[b])
        return x @ self._rotation.T + self._offset, self._rotation @ jac


def icub_model_file(name: str, source: str) -> Path:
    """The URDF of an iCub model shipped in the icub-models wheel (never downloaded)."""
    import icub_models

    available = icub_models.get_robot_names()
    if name not in available:
        raise LamicError(f"{source}: robot.model: unknown model {name!r}; valid models: {_choices(available)}")
    return Path(icub_models.get_model_file(name))


# The iCub models' default control points (issue 23), from the arm's geometry: the elbow joint's
# origin, the middle of the forearm (half-way from the forearm frame to its DH frame at the wrist,
# 0.103 m along it) and the palm (the hand's DH frame, 6 cm beyond the wrist, where the hand frame
# sits). With the hand frame (at the wrist) they split the 0.29 m from elbow to palm into ~7 cm steps.
DEFAULT_CONTROL_POINTS = {
    "iCub": (("r_elbow", (0.0, 0.0, 0.0)), ("r_wrist_prosup", (-0.0515, 0.0, 0.014)), ("r_hand_dh_frame", (0.0, 0.0, 0.0))),
}


def control_points(config, robot: Robot):
    """The config's control points for ``robot`` (train_cdmp.control_points, or the model's
    default when left out: DEFAULT_CONTROL_POINTS for an iCub model, none otherwise), with the hand
    as point 0; None when the robot has no chain (the field then acts at the hand alone)."""
    from pipeline.config.arm import ControlPoint

    points = config.train_cdmp.control_points
    if points is None:
        spec = config.robot
        shipped = getattr(spec, "urdf", None) is None and (getattr(spec, "model", None) or "").startswith("iCub")
        default = DEFAULT_CONTROL_POINTS["iCub"] if shipped else ()
        points = [ControlPoint(frame=f, offset=list(o)) for f, o in default]
    if not points or not isinstance(robot, UrdfArm):
        return None
    return robot.control_points(points, config.source or "config")


def make_robot(config) -> Robot:
    """The robot a config's ``robot`` section describes (a config.PointRobot or config.UrdfRobot)."""
    spec = config.robot
    if spec.kind == "point":
        limits = None if spec.lower is None else Limits(np.asarray(spec.lower), np.asarray(spec.upper))
        return PointRobot(spec.dim, limits)
    source = config.source or "config"
    urdf = Path(spec.urdf) if spec.urdf is not None else icub_model_file(spec.model, source)
    return UrdfArm(urdf, spec.joints, spec.frame, spec.base_xyz, spec.base_rpy, spec.locked, source)
