"""A MuJoCo model (``mujoco.MjSpec``) built from a pinocchio model: kinematics and inertias only.

Contacts are off in the plant, so no geometry is needed: one body per joint, placed at the
joint frame (``model.jointPlacements``), with the joint's inertia (``model.inertias``: mass kg,
COM m and rotational inertia kg m^2 in the joint frame; pinocchio has merged fixed and locked
links into it) and a hinge/slide joint along the joint's motion axis, with the description's
damping, frictionloss and armature. Every pinocchio BODY frame fixed to a joint (e.g. ``tool0``,
``panda_hand``) becomes a child body of negligible mass (1e-9 kg), so payloads attach by link
name. Names are the description's, unchanged (xacro leftovers included): MuJoCo accepts any string.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin


def _quat(rotation: np.ndarray) -> list[float]:
    q = pin.Quaternion(rotation)
    return [q.w, q.x, q.y, q.z]


def _axis(model: pin.Model, jid: int) -> tuple[mujoco.mjtJoint, np.ndarray]:
    jm = model.joints[jid]
    jd = jm.createData()
    jm.calc(jd, pin.neutral(model))
    s = np.asarray(jd.S).reshape(6)
    lin, ang = s[:3], s[3:]
    if np.linalg.norm(ang) > 1e-12:
        return mujoco.mjtJoint.mjJNT_HINGE, ang / np.linalg.norm(ang)
    return mujoco.mjtJoint.mjJNT_SLIDE, lin / np.linalg.norm(lin)


def spec_from_model(model: pin.Model, timestep: float = 0.001) -> mujoco.MjSpec:
    """MjSpec of the fixed-base arm ``model`` (1-DOF joints, see the module docstring)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = np.asarray(model.gravity.linear, float)
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    bodies = {0: spec.worldbody}
    link_of: dict[int, str] = {}
    for f in model.frames:  # the link frame at each joint names the joint's body
        if f.type == pin.FrameType.BODY and f.parentJoint > 0 and f.parentJoint not in link_of \
                and f.placement.isIdentity(1e-12):
            link_of[f.parentJoint] = f.name
    for jid in range(1, model.njoints):
        placement = model.jointPlacements[jid]
        inertia = model.inertias[jid]
        parent = bodies[model.parents[jid]]
        body = parent.add_body(name=link_of.get(jid, f"{model.names[jid]}_body"),
                               pos=placement.translation.tolist(),
                               quat=_quat(placement.rotation))
        body.explicitinertial = True
        body.mass = max(float(inertia.mass), 1e-9)
        body.ipos = np.asarray(inertia.lever, float).tolist()
        body.iquat = [1.0, 0.0, 0.0, 0.0]
        i3 = np.asarray(inertia.inertia, float)
        full = [i3[0, 0], i3[1, 1], i3[2, 2], i3[0, 1], i3[0, 2], i3[1, 2]]
        if float(inertia.mass) <= 0.0 or np.trace(i3) <= 0.0:
            full = [1e-12, 1e-12, 1e-12, 0.0, 0.0, 0.0]
        body.fullinertia = full
        kind, axis = _axis(model, jid)
        idx = model.joints[jid].idx_v
        damping = np.zeros(3)
        damping[0] = float(model.damping[idx])
        body.add_joint(name=model.names[jid], type=kind, axis=axis.tolist(), damping=damping,
                       frictionloss=float(model.friction[idx]),
                       armature=float(model.armature[idx]))
        bodies[jid] = body
    names = {b.name for b in spec.bodies}
    for f in model.frames:
        if f.type != pin.FrameType.BODY or f.parentJoint == 0 or f.name in names:
            continue
        # a negligible explicit inertial: pinocchio's MJCF parser needs one on every body
        bodies[f.parentJoint].add_body(name=f.name, pos=f.placement.translation.tolist(),
                                       quat=_quat(f.placement.rotation), explicitinertial=True,
                                       mass=1e-9, inertia=[1e-15, 1e-15, 1e-15])
        names.add(f.name)
    return spec
