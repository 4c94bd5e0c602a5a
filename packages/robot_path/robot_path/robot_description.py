"""The URDF a viewer needs for ``/robot_description`` (RViz, Foxglove's 3D panel).

A URDF description is published as it is: its meshes stay ``package://`` URIs that the viewer
resolves (the live Foxglove server serves them, :func:`mesh_file`). An MJCF description has no
URDF, so one is generated from the pinocchio model with simple geometry: a sphere at each link's
origin and a cylinder to each child link, every link named as in ``/tf``
(:mod:`robot_path.link_frames`). Controlled joints become revolute or prismatic joints about
their axis, the rest fixed; their origins are the link transforms at the zero configuration.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from robot_path.description import PACKAGE_SCHEME, resolve_package_uri
from robot_path.link_frames import LinkFrames
from robot_path.robot_model import RobotModel

#: Radius of a generated link's sphere and cylinders, m.
LINK_RADIUS = 0.035

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def urdf_text(robot: RobotModel, frames: LinkFrames | None = None) -> str:
    """The URDF of ``robot``: its own file for a URDF description, else a generated one."""
    desc = robot.description
    if desc is not None and desc.suffix.lower() == ".urdf":
        return desc.read_text()
    return generated_urdf(robot, frames or LinkFrames(robot))


def _origin(pose: pin.SE3) -> str:
    xyz = " ".join(f"{v:.17g}" for v in pose.translation)
    rpy = " ".join(f"{v:.17g}" for v in pin.rpy.matrixToRpy(pose.rotation))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _joint_axis(model: pin.Model, joint: int) -> tuple[str, tuple[float, float, float]]:
    """URDF type and axis (in the joint frame) of a 1-DOF pinocchio joint."""
    jm = model.joints[joint]
    short = jm.shortname()
    kind = "prismatic" if "Prismatic" in short or short.startswith("JointModelP") else "revolute"
    if short[-1] in _AXES and ("Unaligned" not in short):
        return kind, _AXES[short[-1]]
    axis = np.asarray(jm.extract().axis, float).ravel()
    return kind, tuple(axis.tolist())


def generated_urdf(robot: RobotModel, frames: LinkFrames) -> str:
    """A URDF with simple geometry for a description that has none (an MJCF file)."""
    model = frames.model
    q0 = np.zeros(len(frames.joint_names))
    edges = frames.transforms(q0, static=True) + frames.transforms(q0, static=False)
    children: dict[str, list[np.ndarray]] = {}
    for t in edges:
        children.setdefault(t.parent, []).append(t.translation)
    lines = [f"<robot name={quoteattr(robot.name)}>"]
    for link in frames.link_names:
        lines.append(f"  <link name={quoteattr(link)}>")
        lines.append(f'    <visual><geometry><sphere radius="{LINK_RADIUS * 1.3:.4g}"/>'
                     "</geometry></visual>")
        for offset in children.get(link, []):
            length = float(np.linalg.norm(offset))
            if length < 1e-6:
                continue
            z = offset / length  # cylinder along z, rotated onto the offset
            rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z).matrix()
            mid = pin.SE3(rot, offset / 2)
            lines.append(f"    <visual>{_origin(mid)}<geometry><cylinder radius="
                         f'"{LINK_RADIUS:.4g}" length="{length:.6g}"/></geometry></visual>')
        lines.append("  </link>")
    controlled = set(frames.joint_names)
    data = model.createData()
    pin.framesForwardKinematics(model, data, frames.full_q(q0))
    for t in edges:
        if t.parent not in frames.link_names:
            continue  # the world frame above the root
        pose = pin.SE3(pin.Quaternion(t.rotation[3], *t.rotation[:3]).matrix(), t.translation)
        child = model.frames[model.getFrameId(t.child)]
        joint = child.parentJoint
        name = model.names[joint]
        crosses = model.frames[model.getFrameId(t.parent)].parentJoint != joint
        if name in controlled and crosses and child.placement.isIdentity(1e-12):
            kind, axis = _joint_axis(model, joint)
            lo = model.lowerPositionLimit[model.joints[joint].idx_q]
            hi = model.upperPositionLimit[model.joints[joint].idx_q]
            limit = (f'<limit lower="{lo:.9g}" upper="{hi:.9g}" effort="0" velocity="0"/>'
                     if np.isfinite(lo) and np.isfinite(hi) else "")
            if not limit:
                kind = "continuous"
            lines.append(f"  <joint name={quoteattr(name)} type={quoteattr(kind)}>"
                         f"{_origin(pose)}<parent link={quoteattr(t.parent)}/>"
                         f"<child link={quoteattr(t.child)}/>"
                         f'<axis xyz="{" ".join(f"{a:.9g}" for a in axis)}"/>{limit}</joint>')
        else:
            lines.append(f"  <joint name={quoteattr(t.child + '_fixed')} type=\"fixed\">"
                         f"{_origin(pose)}<parent link={quoteattr(t.parent)}/>"
                         f"<child link={quoteattr(t.child)}/></joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def mesh_file(uri: str) -> Path:
    """The file of a description's ``package://`` mesh URI (DescriptionError if none)."""
    if not uri.startswith(PACKAGE_SCHEME):
        return Path(uri.removeprefix("file://"))
    return resolve_package_uri(uri)
