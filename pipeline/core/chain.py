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

The end effector is the point ``tip_offset`` (m) in the frame of joint ``tip_joint``.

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
    tip = chain.tip_joint
    x = origin[tip] + rot[tip] @ chain.tip_offset
    jacobian = np.zeros((3, n))
    i = tip
    while i >= 0:
        jacobian[:, chain.columns[i]] = np.cross(rot[i] @ chain.axes[i], x - origin[i])
        i = chain.parents[i]
    return x, jacobian
