"""A kinematic tree of revolute joints as plain arrays: what the compiled rollout kernel needs.

pinocchio stays the source of the model (pipeline.robots reads a ``Chain`` out of its reduced
model) and the test oracle. A ``Chain`` holds, per joint i in pinocchio's order (every parent
comes before its children):

* ``parents[i]``: the parent joint's index, -1 for a joint on the root;
* ``rotations[i]`` (3, 3), ``translations[i]`` (3,): the joint's placement in its parent's frame
  (m); for a root joint this already includes the robot's base placement in the world, so FK
  comes out in the world frame;
* ``axes[i]`` (3,): the unit rotation axis in the joint's own frame;
* ``columns[i]``: the entry of q (and column of the Jacobian) that drives the joint.

The end effector is the point ``tip_offset`` (m) in the frame of joint ``tip_joint``. Any other
point of the arm is given the same way, as ``ControlPoints``: a joint index and an offset in that
joint's frame each (issue 23: the obstacle field acts at points on the links too).

FK composes placements as pinocchio does, oM_i = oM_parent(i) * M_i * Rot(axes[i], q), and the
linear Jacobian in world axes (pinocchio's LOCAL_WORLD_ALIGNED) has column
w_i x (x - o_i) for every ancestor i of the tip, w_i the axis and o_i the origin of joint i in
the world, and zero for the other joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Chain:
    """Arrays of a revolute kinematic tree; see the module docstring. n joints."""

    parents: np.ndarray  # (n,) int64
    rotations: np.ndarray  # (n, 3, 3)
    translations: np.ndarray  # (n, 3) m
    axes: np.ndarray  # (n, 3) unit
    columns: np.ndarray  # (n,) int64
    tip_joint: int
    tip_offset: np.ndarray  # (3,) m

    @property
    def n_joints(self) -> int:
        return int(self.parents.shape[0])


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation matrix about the unit ``axis`` (3,) by ``angle`` rad, (3, 3)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


@dataclass(frozen=True)
class ControlPoints:
    """P points fixed on the links of a chain, where an obstacle field acts; point 0 is
    conventionally the hand (its path is what a rollout reports).

    Attributes
    ----------
    joints : ndarray, shape (P,), int64
        The joint whose frame carries each point.
    offsets : ndarray, shape (P, 3)
        Each point in its joint's frame, m.
    names : tuple of str, length P
    """

    joints: np.ndarray
    offsets: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self):
        joints = np.asarray(self.joints, dtype=np.int64).reshape(-1)
        offsets = np.asarray(self.offsets, dtype=float)
        names = tuple(str(n) for n in self.names)
        if joints.shape[0] < 1 or offsets.shape != (joints.shape[0], 3) or len(names) != joints.shape[0]:
            raise ValueError(
                f"need P >= 1 joints, (P, 3) offsets and P names; got {joints.shape}, {offsets.shape}, {len(names)} names"
            )
        if not np.isfinite(offsets).all():
            raise ValueError("control point offsets must be finite")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "names", names)

    @property
    def count(self) -> int:
        return int(self.joints.shape[0])

    @classmethod
    def hand(cls, chain: Chain) -> ControlPoints:
        """The end effector alone: (chain.tip_joint, chain.tip_offset)."""
        return cls(np.array([chain.tip_joint]), np.asarray(chain.tip_offset, dtype=float)[None], ("hand",))

    def check(self, chain: Chain) -> None:
        """Refuse a joint index outside the chain."""
        if np.any((self.joints < 0) | (self.joints >= chain.n_joints)):
            raise ValueError(f"control point joints {self.joints.tolist()} outside the chain's 0..{chain.n_joints - 1}")


def _placements(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every joint's world rotation (n, 3, 3) and origin (n, 3) m at q (n,) rad."""
    n = chain.n_joints
    rot = np.empty((n, 3, 3))
    origin = np.empty((n, 3))
    for i in range(n):
        local = chain.rotations[i] @ rotation_about(chain.axes[i], q[chain.columns[i]])
        p = chain.parents[i]
        if p < 0:
            rot[i], origin[i] = local, chain.translations[i]
        else:
            rot[i], origin[i] = rot[p] @ local, origin[p] + rot[p] @ chain.translations[i]
    return rot, origin


def _point(chain: Chain, rot: np.ndarray, origin: np.ndarray, joint: int, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) m and linear Jacobian (3, n) m/rad of the point ``offset`` in joint ``joint``'s frame."""
    x = origin[joint] + rot[joint] @ offset
    jacobian = np.zeros((3, chain.n_joints))
    i = joint
    while i >= 0:  # only the joint's ancestors (and itself) move the point
        jacobian[:, chain.columns[i]] = np.cross(rot[i] @ chain.axes[i], x - origin[i])
        i = chain.parents[i]
    return x, jacobian


def fk_jacobian(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End-effector position and linear Jacobian in plain numpy, one configuration at a time.

    The readable reference for the compiled kernel (core.rollout_kernel).

    Parameters
    ----------
    q : ndarray, shape (n,)
        rad.

    Returns
    -------
    x : ndarray, shape (3,)
        m, world frame.
    jacobian : ndarray, shape (3, n)
        m/rad, world axes.
    """
    rot, origin = _placements(chain, q)
    return _point(chain, rot, origin, chain.tip_joint, chain.tip_offset)


@dataclass(frozen=True)
class Inertias:
    """The rigid body each joint of a Chain moves, in the chain's joint order (core.dynamics
    simulates the arm with them; pipeline.robots reads them from the reduced model).

    Attributes
    ----------
    mass : ndarray, shape (n,)
        kg, > 0.
    com : ndarray, shape (n, 3)
        Centre of mass in the joint's frame, m.
    inertia : ndarray, shape (n, 3, 3)
        Rotational inertia about the centre of mass, in the joint's frame's axes, kg m^2; symmetric.
    """

    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self):
        mass = np.asarray(self.mass, dtype=float).reshape(-1)
        com = np.asarray(self.com, dtype=float)
        inertia = np.asarray(self.inertia, dtype=float)
        n = mass.shape[0]
        if n < 1 or com.shape != (n, 3) or inertia.shape != (n, 3, 3):
            raise ValueError(f"need n >= 1 masses, (n, 3) centres of mass and (n, 3, 3) inertias; got {mass.shape}, {com.shape}, {inertia.shape}")
        if not (np.isfinite(mass).all() and np.isfinite(com).all() and np.isfinite(inertia).all()):
            raise ValueError("masses, centres of mass and inertias must be finite")
        if not (mass > 0).all():
            raise ValueError(f"masses must be > 0, got {mass.tolist()}")
        if not np.allclose(inertia, inertia.transpose(0, 2, 1), rtol=0, atol=1e-12 * max(1.0, float(np.abs(inertia).max()))):
            raise ValueError("inertias must be symmetric")
        # C-contiguous and writeable, as core.dynamics' compiled functions take them
        for name, value in (("mass", mass), ("com", com), ("inertia", inertia)):
            object.__setattr__(self, name, np.array(value, order="C"))

    @property
    def count(self) -> int:
        return int(self.mass.shape[0])

    def check(self, chain: Chain) -> None:
        """Refuse inertias of another number of joints than the chain's."""
        if self.count != chain.n_joints:
            raise ValueError(f"{self.count} inertias for a chain of {chain.n_joints} joints")


def points_fk_jacobian(chain: Chain, points: ControlPoints, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions and linear Jacobians of several control points, one configuration, in plain numpy.

    The placements are composed once; each point then is what ``fk_jacobian`` computes for the tip,
    so the point (chain.tip_joint, chain.tip_offset) comes out bit for bit as ``fk_jacobian``.

    Parameters
    ----------
    points : ControlPoints
        P points.
    q : ndarray, shape (n,)
        rad.

    Returns
    -------
    x : ndarray, shape (P, 3)
        m, world frame.
    jacobian : ndarray, shape (P, 3, n)
        m/rad, world axes.
    """
    rot, origin = _placements(chain, q)
    x = np.empty((points.count, 3))
    jacobian = np.empty((points.count, 3, chain.n_joints))
    for c in range(points.count):
        x[c], jacobian[c] = _point(chain, rot, origin, int(points.joints[c]), points.offsets[c])
    return x, jacobian


def joint_origins(chain: Chain, q: np.ndarray) -> np.ndarray:
    """Every joint's origin in the world at one configuration, in plain numpy (the report draws
    the arm through them).

    Parameters
    ----------
    q : ndarray, shape (n,)
        rad.

    Returns
    -------
    origins : ndarray, shape (n, 3)
        m, world frame, in the chain's joint order (every parent before its children); the tip
        is ``origins[chain.tip_joint]`` plus its frame's rotation times ``chain.tip_offset``.
    """
    return _placements(chain, np.asarray(q, dtype=float))[1]
