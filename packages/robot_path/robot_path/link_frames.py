"""Poses of every link of a robot, parent link to child link, for ``/tf`` and ``/tf_static``.

The tree is the description's own (URDF links, MJCF bodies): each link's pose is given in its
parent link's frame, ``T_parent_child = (oMf_parent)^-1 oMf_child`` from pinocchio's forward
kinematics of the full description, with the locked joints (grippers) at their locked positions.
A link whose chain to its parent crosses no controlled joint never moves: it goes to
``/tf_static`` once. Translations in m, rotations as unit quaternions (x, y, z, w).

``prefix`` names a second copy of the tree, e.g. ``reference/`` for the planned motion shown as
a ghost beside the measured arm; its root hangs off the unprefixed root by the identity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot_path.description import read_full_model
from robot_path.robot_model import RobotModel

#: The fixed frame above the root link when the root is not at the world origin.
WORLD = "world"


class LinkFramesError(ValueError):
    """Joint positions of the wrong size or not finite."""


@dataclass(frozen=True)
class LinkTransform:
    """Pose of link ``child`` in link ``parent``: ``translation`` (3,) m, ``rotation`` (x, y,
    z, w)."""

    parent: str
    child: str
    translation: np.ndarray
    rotation: np.ndarray


def _transform(parent: str, child: str, pose: pin.SE3) -> LinkTransform:
    quat = pin.Quaternion(pose.rotation).normalized()
    return LinkTransform(parent, child, np.array(pose.translation, float),
                         np.array([quat.x, quat.y, quat.z, quat.w], float))


class LinkFrames:
    """Forward kinematics of a robot's full description as a tree of link transforms.

    Args:
        robot: the controlled model; its description (a URDF or MJCF file) gives the links and
            its ``locked`` positions the joints it does not control.
    """

    def __init__(self, robot: RobotModel) -> None:
        if robot.description is None:
            self.model = robot.model.copy()
        else:
            self.model = read_full_model(robot.description)
        self.data = self.model.createData()
        self.joint_names = tuple(robot.joint_names)
        model = self.model
        self._q0 = pin.neutral(model)
        self._index: list[int] = []
        for name in self.joint_names:
            self._index.append(model.joints[model.getJointId(name)].idx_q)
        for name, value in robot.locked.items():
            jm = model.joints[model.getJointId(name)]
            if jm.nq == 1:
                self._q0[jm.idx_q] = value
            else:
                self._q0[jm.idx_q:jm.idx_q + 2] = (np.cos(value), np.sin(value))
        controlled = {model.getJointId(n) for n in self.joint_names}
        bodies = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
        self._root_frame = bodies[0]
        self.root = model.frames[bodies[0]].name
        self._edges: list[tuple[int, int]] = []  # (parent body frame, child body frame)
        self._static: set[int] = set()
        for i in bodies[1:]:
            parent = self._parent_body(i, bodies)
            self._edges.append((parent, i))
            if not self._moves_between(parent, i, controlled):
                self._static.add(i)
        self.link_names = tuple(model.frames[i].name for i in bodies)

    def _parent_body(self, frame: int, bodies: list[int]) -> int:
        """The nearest BODY frame above ``frame``: along ``parentFrame``, else (a frame whose
        chain is cut, as a reduced model's locked joints) the parent joint's first body."""
        model = self.model
        seen = {frame}
        f = model.frames[frame].parentFrame
        while f not in seen:
            if model.frames[f].type == pin.FrameType.BODY:
                return f
            seen.add(f)
            f = model.frames[f].parentFrame
        joint = model.frames[frame].parentJoint
        parent_joint = model.parents[joint]
        for b in bodies:
            if model.frames[b].parentJoint == parent_joint:
                return b
        return bodies[0]

    def _moves_between(self, parent: int, child: int, controlled: set[int]) -> bool:
        """True if a controlled joint lies on the kinematic chain from ``parent`` to ``child``."""
        model = self.model
        j = model.frames[child].parentJoint
        stop = model.frames[parent].parentJoint
        while j != stop and j != 0:
            if j in controlled:
                return True
            j = model.parents[j]
        return False

    def full_q(self, q: np.ndarray) -> np.ndarray:
        """The full description's configuration for controlled joint positions ``q`` (n,) rad."""
        q = np.asarray(q, float).ravel()
        if q.shape != (len(self.joint_names),):
            raise LinkFramesError(f"link frames need {len(self.joint_names)} joint positions "
                                  f"{list(self.joint_names)}, got {q.size}")
        if not np.isfinite(q).all():
            raise LinkFramesError(f"joint positions are not finite: {q.tolist()}")
        full = self._q0.copy()
        full[self._index] = q
        return full

    def world_poses(self, q: np.ndarray) -> dict[str, pin.SE3]:
        """Pose of every link in the root link's parent (the world), by pinocchio's forward
        kinematics."""
        pin.framesForwardKinematics(self.model, self.data, self.full_q(q))
        return {self.model.frames[i].name: pin.SE3(self.data.oMf[i])
                for i in range(len(self.model.frames))
                if self.model.frames[i].type == pin.FrameType.BODY}

    def transforms(self, q: np.ndarray, *, static: bool, prefix: str = ""
                   ) -> list[LinkTransform]:
        """The moving (``static=False``) or the fixed (``static=True``) parent -> child link
        transforms at joint positions ``q``, link names behind ``prefix``."""
        pin.framesForwardKinematics(self.model, self.data, self.full_q(q))
        frames, omf = self.model.frames, self.data.oMf
        out = []
        if static:
            root = self.data.oMf[self._root_frame]
            if not root.isIdentity(1e-12):  # the root link sits away from the world origin
                out.append(_transform(WORLD, prefix + self.root, root))
            elif prefix:
                out.append(_transform(self.root, prefix + self.root, pin.SE3.Identity()))
        for parent, child in self._edges:
            if (child in self._static) != static:
                continue
            out.append(_transform(prefix + frames[parent].name, prefix + frames[child].name,
                                  omf[parent].actInv(omf[child])))
        return out


def chain_poses(transforms: list[LinkTransform], root: str) -> dict[str, pin.SE3]:
    """Pose in ``root`` of every link reachable from it through parent -> child
    ``transforms`` (what a ``/tf`` reader computes)."""
    children: dict[str, list[LinkTransform]] = {}
    for t in transforms:
        children.setdefault(t.parent, []).append(t)
    poses = {root: pin.SE3.Identity()}
    stack = [root]
    while stack:
        parent = stack.pop()
        for t in children.get(parent, []):
            x, y, z, w = t.rotation
            local = pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), t.translation)
            poses[t.child] = poses[parent] * local
            stack.append(t.child)
    return poses
