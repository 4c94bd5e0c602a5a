"""The true plant: a robot description plus the mismatch the nominal model does not know.

:class:`PlantMismatch` lists what the real robot has on top of its nominal MJCF: a payload at the
flange, joint damping, joint frictionloss, rotor armature and a common scale of all link masses
(datasheet tolerance). :func:`make_plant_xml` writes the true plant as MJCF (built with
``mujoco.MjSpec``; the simulator runs it) and :func:`true_plant_model` loads the same text into
pinocchio: the oracle's model, whose ``rnea`` includes armature and payload and whose friction
``coulomb * sign(qd) + viscous * qd`` uses ``coulomb = frictionloss`` and ``viscous = damping``.

What MuJoCo does with these joint attributes (MuJoCo 4.0.1):

- ``damping`` b: passive force ``-b * qd`` (in ``qfrc_passive``). With the ``implicitfast`` or
  ``Euler`` integrator it is integrated implicitly, i.e. the force that acts over a step is
  ``-b * qd(t + dt)``, which differs from ``-b * qd(t)`` by ``b * dt * qdd``.
- ``frictionloss`` f: not a force law but a soft *constraint* (one ``mjCNSTR_FRICTION_DOF`` row in
  ``efc_force``, acting through ``qfrc_constraint``) whose force is bounded by ``|force| <= f``.
  In motion the bound is active and the force is ``-f * sign(qd)``: Coulomb friction. Near zero
  velocity it is a regularized stiction (``solref_friction``/``solimp_friction``) that holds the
  joint while the other forces stay below f, so ``f * sign(qd)`` is wrong there.
  ``test_true_plant.py`` measures how close the model friction is to the plant's in motion.

Mismatch no parametric model of the hybrid learner captures (so that alpha keeps real work):

- ``link_mass_scale`` (per joint's link): factor on the mass and inertia of the bodies moved
  directly by joint j (the body with joint j and its joint-less descendants), on top of
  ``mass_scale``. In the MJCF, so the oracle's model has it exactly.
- Stribeck friction: static friction ``stribeck_static`` (N m, >= frictionloss) falling to the
  Coulomb level over ``stribeck_velocity`` (rad/s): MuJoCo has no such law, so the plant applies
  the excess ``-(f_s - f_c) exp(-(qd / v_s)^2) sign(qd)`` as a joint torque every step
  (:func:`joint_load`). The oracle does not model it.
- Torque ripple ``ripple_amplitude`` (N m) with period ``ripple_period`` (rad) in joint position:
  the plant applies ``-A sin(2 pi q / P)`` every step. A function of q, hence of s on the path:
  the oracle models it exactly as an additive torque along the path (:func:`ripple_torque`).

Units: kg, m, kg m^2, N m s/rad (damping), N m (frictionloss), kg m^2 (armature, reflected
rotor inertia added to the joint's diagonal of the mass matrix).

Note: ``MjSpec.to_xml`` writes numbers with 6 significant digits, so the XML text differs from the
source file by rounding (~1e-6 relative in the torques). For an exact nominal = true comparison,
build the nominal model from ``make_plant_xml(description, PlantMismatch())`` too.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from math import exp, sin
from pathlib import Path

import mujoco
import numpy as np
from robot_path.robot_model import RobotModel, load_robot, resolve_description

from robot_sim.mjcf_from_model import spec_from_model


class PlantMismatchError(ValueError):
    """A plant mismatch is malformed or does not fit the robot description."""


def _vector(name: str, value: object, size: int | None = None) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if arr.size and not np.isfinite(arr).all():
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise PlantMismatchError(f"{name}[{i}] is not finite ({arr[i]})")
    if size is not None and arr.size not in (0, size):
        raise PlantMismatchError(f"{name} has {arr.size} entries, expected {size} (or none)")
    return arr


@dataclass(frozen=True, kw_only=True)
class PlantMismatch:
    """What the true plant has beyond the nominal description.

    Attributes:
        payload_mass: payload mass, kg (0 = no payload).
        payload_com: payload centre of mass in the ``payload_body`` frame, m, shape ``(3,)``.
        payload_inertia: principal moments about the COM, kg m^2, shape ``(3,)``, axes along the
            ``payload_body`` frame axes (0 = point mass).
        damping: viscous joint damping, N m s/rad, shape ``(n,)`` in the description's joint order.
        frictionloss: joint dry friction bound, N m, shape ``(n,)``.
        armature: rotor inertia added to each joint, kg m^2, shape ``(n,)``.
        mass_scale: factor on every link mass and inertia (e.g. 1.05 for a 5 % datasheet error).
        payload_body: body the payload is attached to.
        link_mass_scale: ``(n,)`` factor on the link of each joint (empty: ones).
        stribeck_static: ``(n,)`` static friction, N m (empty or 0: no Stribeck effect; else
            >= frictionloss).
        stribeck_velocity: ``(n,)`` Stribeck velocity, rad/s (> 0 where stribeck_static > 0).
        ripple_amplitude: ``(n,)`` torque ripple amplitude, N m.
        ripple_period: ``(n,)`` ripple period in joint position, rad (> 0 where the amplitude is).

    Empty arrays mean zeros (``payload_com``/``payload_inertia`` of size 0 mean ``(0, 0, 0)``).
    """

    payload_mass: float = 0.0
    payload_com: np.ndarray = field(default_factory=lambda: np.zeros(0))
    payload_inertia: np.ndarray = field(default_factory=lambda: np.zeros(0))
    damping: np.ndarray = field(default_factory=lambda: np.zeros(0))
    frictionloss: np.ndarray = field(default_factory=lambda: np.zeros(0))
    armature: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mass_scale: float = 1.0
    payload_body: str = "tool0"
    link_mass_scale: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stribeck_static: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stribeck_velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ripple_amplitude: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ripple_period: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        mass = float(self.payload_mass)
        if not np.isfinite(mass) or mass < 0:
            raise PlantMismatchError(f"payload_mass must be finite and >= 0, got {mass}")
        scale = float(self.mass_scale)
        if not np.isfinite(scale) or scale <= 0:
            raise PlantMismatchError(f"mass_scale must be finite and > 0, got {scale}")
        if not isinstance(self.payload_body, str) or not self.payload_body:
            raise PlantMismatchError("payload_body must be a non-empty body name")
        com = _vector("payload_com", self.payload_com, 3)
        inertia = _vector("payload_inertia", self.payload_inertia, 3)
        com = np.zeros(3) if com.size == 0 else com
        inertia = np.zeros(3) if inertia.size == 0 else inertia
        if (inertia < 0).any():
            raise PlantMismatchError(f"payload_inertia must be >= 0, got {inertia.tolist()}")
        a, b, c = np.sort(inertia)
        if a + b < c * (1 - 1e-9):
            raise PlantMismatchError(
                f"payload_inertia {inertia.tolist()} violates the triangle inequality "
                "(I1 + I2 >= I3) of a physical body"
            )
        object.__setattr__(self, "payload_mass", mass)
        object.__setattr__(self, "mass_scale", scale)
        object.__setattr__(self, "payload_com", com)
        object.__setattr__(self, "payload_inertia", inertia)
        sizes = set()
        for key in ("damping", "frictionloss", "armature"):
            arr = _vector(key, getattr(self, key))
            if (arr < 0).any():
                i = int(np.flatnonzero(arr < 0)[0])
                raise PlantMismatchError(f"{key}[{i}] must be >= 0, got {arr[i]}")
            if arr.size:
                sizes.add(arr.size)
            object.__setattr__(self, key, arr)
        for key in _EXTRA_KEYS:
            arr = _vector(key, getattr(self, key))
            bad = arr <= 0 if key == "link_mass_scale" else arr < 0
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                rel = ">" if key == "link_mass_scale" else ">="
                raise PlantMismatchError(f"{key}[{i}] must be {rel} 0, got {arr[i]}")
            if arr.size:
                sizes.add(arr.size)
            object.__setattr__(self, key, arr)
        if len(sizes) > 1:
            keys = ("damping", "frictionloss", "armature", *_EXTRA_KEYS)
            raise PlantMismatchError(f"the per-joint plant arrays have different sizes "
                                     f"{[getattr(self, k).size for k in keys]}")

    def joint_arrays(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(damping, frictionloss, armature)`` as ``(n,)`` arrays (empty -> zeros)."""
        out = []
        for key in ("damping", "frictionloss", "armature"):
            arr = getattr(self, key)
            if arr.size == 0:
                arr = np.zeros(n)
            elif arr.size != n:
                raise PlantMismatchError(f"{key} has {arr.size} entries but the robot has {n} "
                                         "joints")
            out.append(arr.copy())
        return out[0], out[1], out[2]


_EXTRA_KEYS = ("link_mass_scale", "stribeck_static", "stribeck_velocity", "ripple_amplitude",
               "ripple_period")


def _joint_array(arr: np.ndarray, n: int, fill: float, key: str) -> np.ndarray:
    if arr.size == 0:
        return np.full(n, fill)
    if arr.size == 1:
        return np.full(n, float(arr[0]))
    if arr.size != n:
        raise PlantMismatchError(f"{key} has {arr.size} entries but the robot has {n} joints")
    return arr.copy()


@dataclass(frozen=True)
class JointLoad:
    """Joint torques the plant adds beyond MuJoCo's joint model (Stribeck excess and ripple).

    :meth:`__call__` gives the *load* torque (N m) the motors must overcome at ``q`` rad,
    ``qd`` rad/s: ``(f_s - f_c) exp(-(qd/v_s)^2) sign(qd) + A sin(2 pi q / P)``; the plant
    applies ``tau - load``.
    """

    stribeck_excess: np.ndarray
    stribeck_velocity: np.ndarray
    ripple_amplitude: np.ndarray
    ripple_period: np.ndarray

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        out = ripple_torque(self, q)
        if self.stribeck_excess.any():
            out = out + self.stribeck_excess * np.exp(
                -(qd / self.stribeck_velocity) ** 2) * np.sign(qd)
        return out

    def at(self) -> Callable[[list[float], list[float]], list[float]]:
        """The load of one state as a function of Python floats: ``f(q, qd)`` takes the ``n``
        joint positions (rad) and velocities (rad/s) as lists and gives the ``n`` load torques
        (N m) that :meth:`__call__` gives, operation for operation, with ``math.sin`` and
        ``math.exp`` for numpy's: bit for bit where numpy's SIMD versions agree with libm (the
        x86-64 AVX2 machines here), else to within an ulp (``robot_sim/test/
        test_plant_options.py``). For the plant's step loop, where each of the
        dozen numpy calls of :meth:`__call__` on a 6-vector costs more than the arithmetic.
        ``math.sin`` of an infinite position raises ValueError."""
        two_pi = 2.0 * np.pi  # as ripple_torque: (2 pi q) / P
        ripple = tuple(zip(self.ripple_amplitude.tolist(), self.ripple_period.tolist()))
        if not self.stribeck_excess.any():
            def ripple_only(q: list[float], qd: list[float]) -> list[float]:
                return [a * sin(two_pi * qj / p) for qj, (a, p) in zip(q, ripple)]
            return ripple_only
        joints = tuple(zip(self.ripple_amplitude.tolist(), self.ripple_period.tolist(),
                           self.stribeck_excess.tolist(), self.stribeck_velocity.tolist()))

        def load(q: list[float], qd: list[float]) -> list[float]:
            out = []
            for qj, vj, (a, p, e, v) in zip(q, qd, joints):
                x = vj / v
                # np.sign: -1, 0, 1, and NaN for NaN (the comparisons give 0: e * NaN * 0 is NaN)
                out.append(a * sin(two_pi * qj / p) + e * exp(-(x * x)) * ((vj > 0) - (vj < 0)))
            return out
        return load

    @property
    def active(self) -> bool:
        return bool(self.stribeck_excess.any() or self.ripple_amplitude.any())


def ripple_torque(load: JointLoad, q: np.ndarray) -> np.ndarray:
    """Ripple load ``A sin(2 pi q / P)`` (N m) at positions ``q`` (rad, ``(..., n)``)."""
    return load.ripple_amplitude * np.sin(2.0 * np.pi * np.asarray(q, float) / load.ripple_period)


def joint_load(mismatch: PlantMismatch, n: int) -> JointLoad:
    """The :class:`JointLoad` of ``mismatch`` for ``n`` joints (checks the Stribeck/ripple
    values)."""
    _, fc, _ = mismatch.joint_arrays(n)
    fs = _joint_array(mismatch.stribeck_static, n, 0.0, "stribeck_static")
    vs = _joint_array(mismatch.stribeck_velocity, n, 1.0, "stribeck_velocity")
    amp = _joint_array(mismatch.ripple_amplitude, n, 0.0, "ripple_amplitude")
    per = _joint_array(mismatch.ripple_period, n, 1.0, "ripple_period")
    on = fs > 0
    if (fs[on] < fc[on]).any():
        j = int(np.flatnonzero(on & (fs < fc))[0])
        raise PlantMismatchError(f"stribeck_static[{j}] = {fs[j]} N m is below the Coulomb "
                                 f"level frictionloss[{j}] = {fc[j]} N m")
    if (vs[on] <= 0).any():
        raise PlantMismatchError("stribeck_velocity must be > 0 rad/s where stribeck_static > 0")
    if (per[amp > 0] <= 0).any():
        raise PlantMismatchError("ripple_period must be > 0 rad where ripple_amplitude > 0")
    return JointLoad(np.where(on, fs - fc, 0.0), np.where(vs > 0, vs, 1.0), amp,
                     np.where(per > 0, per, 1.0))


def mismatch_from_dict(data: dict, joint_names: tuple[str, ...]) -> PlantMismatch:
    """Build a :class:`PlantMismatch` from parsed YAML.

    Keys as the dataclass fields; ``damping``/``frictionloss``/``armature`` may be a scalar (all
    joints), a list in ``joint_names`` order, or a mapping ``{joint_name: value}`` (missing
    joints 0).
    """
    if not isinstance(data, dict):
        raise PlantMismatchError("plant mismatch must be a mapping")
    known = {"payload_mass", "payload_com", "payload_inertia", "damping", "frictionloss",
             "armature", "mass_scale", "payload_body", *_EXTRA_KEYS}
    unknown = sorted(set(data) - known)
    if unknown:
        raise PlantMismatchError(f"unknown plant mismatch keys {unknown} (known: {sorted(known)})")
    kwargs = dict(data)
    n = len(joint_names)
    for key in ("damping", "frictionloss", "armature", *_EXTRA_KEYS):
        value = data.get(key)
        if value is None:
            continue
        if isinstance(value, dict):
            extra = sorted(set(value) - set(joint_names))
            if extra:
                raise PlantMismatchError(f"{key} names joints {extra} that the robot does not "
                                         f"have ({list(joint_names)})")
            kwargs[key] = np.array([float(value.get(j, 0.0)) for j in joint_names])
        elif np.ndim(value) == 0:
            kwargs[key] = np.full(n, float(value))
        else:
            kwargs[key] = np.asarray(value, dtype=float)
    return PlantMismatch(**kwargs)


def _arm_joints(spec: mujoco.MjSpec) -> list:
    return [j for j in spec.joints
            if j.type in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)]


def plant_spec(description: str | Path | RobotModel) -> tuple[mujoco.MjSpec, str]:
    """MjSpec of the plant without mismatch, and the file name for messages.

    An MJCF with every joint controlled is loaded as it is (all its attributes kept); a URDF, or
    an MJCF with locked joints, is built from the nominal pinocchio model
    (:func:`robot_sim.mjcf_from_model.spec_from_model`), so the locked joints are locked alike.
    """
    robot = description if isinstance(description, RobotModel) else None
    path = robot.description if robot is not None else resolve_description(str(description))[0]
    if path is None:
        raise PlantMismatchError(f"robot '{robot.name}' has no description file")
    path = Path(path)
    if path.suffix.lower() == ".xml" and (robot is None or not robot.locked):
        try:
            return mujoco.MjSpec.from_file(str(path)), path.name
        except Exception as e:  # mujoco raises ValueError with the parser's message
            raise PlantMismatchError(f"{path}: MuJoCo cannot load it: {e}") from None
    if robot is None:
        robot = load_robot(str(path))
    return spec_from_model(robot.model), path.name


def make_plant_xml(description: str | Path | RobotModel, mismatch: PlantMismatch) -> str:
    """MJCF text of the true plant: ``description`` (nominal :class:`RobotModel`, shipped name,
    MJCF or URDF path) plus ``mismatch``.

    Link masses and inertias are multiplied by ``mass_scale`` (every body gets an explicit
    inertial, so this also works for inertias computed from geoms); the mismatch's joint damping,
    frictionloss and armature are *added* to the description's own; the payload becomes a child
    body ``payload`` of ``payload_body`` with an explicit inertial. Contacts stay as in the
    description (off for a URDF, which has no geometry here).
    """
    spec, fname = plant_spec(description)
    path = Path(fname)
    try:
        model = spec.compile()
    except Exception as e:  # mujoco raises ValueError with the parser's message
        raise PlantMismatchError(f"{fname}: MuJoCo cannot compile it: {e}") from None
    joints = _arm_joints(spec)
    if len(joints) != model.nv:
        raise PlantMismatchError(
            f"{path.name}: only fixed-base arms with hinge/slide joints are supported "
            f"({len(joints)} such joints, nv = {model.nv})"
        )
    damping, frictionloss, armature = mismatch.joint_arrays(len(joints))

    link_scale = _joint_array(mismatch.link_mass_scale, len(joints), 1.0, "link_mass_scale")
    for body in spec.bodies:
        bid = body.id
        if bid <= 0 or model.body_mass[bid] <= 0:
            continue
        owner = bid  # the body whose joint moves this one (itself or a joint-less ancestor)
        while owner > 0 and model.body_jntnum[owner] == 0:
            owner = int(model.body_parentid[owner])
        scale = mismatch.mass_scale * (link_scale[int(model.body_jntadr[owner])]
                                       if owner > 0 else 1.0)
        body.explicitinertial = True
        body.mass = scale * float(model.body_mass[bid])
        body.ipos = model.body_ipos[bid].copy()
        body.iquat = model.body_iquat[bid].copy()
        body.inertia = scale * model.body_inertia[bid]
        body.fullinertia = np.full(6, np.nan)
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE

    for j, b, f, a in zip(joints, damping, frictionloss, armature):
        dmp = np.zeros(3)
        dmp[0] = float(np.asarray(j.damping).ravel()[0]) + b  # on top of the description's
        j.damping = dmp
        j.frictionloss = float(j.frictionloss) + float(f)
        j.armature = float(j.armature) + float(a)

    if mismatch.payload_mass > 0:
        parent = spec.body(mismatch.payload_body)
        if parent is None:
            names = [b.name for b in spec.bodies if b.name]
            raise PlantMismatchError(
                f"payload body '{mismatch.payload_body}' is not in {path.name} (bodies: {names})"
            )
        if spec.body("payload") is not None:
            raise PlantMismatchError(f"{path.name} already has a body named 'payload'")
        parent.add_body(
            name="payload",
            explicitinertial=True,
            mass=mismatch.payload_mass,
            ipos=mismatch.payload_com.tolist(),
            inertia=mismatch.payload_inertia.tolist(),
        )
    try:
        spec.compile()
    except Exception as e:
        raise PlantMismatchError(f"true plant of {path.name} does not compile: {e}") from None
    return spec.to_xml()


def true_plant_model(
    description: str | RobotModel, limits: str | None, mismatch: PlantMismatch
) -> RobotModel:
    """The oracle's model: pinocchio on :func:`make_plant_xml` text, friction from the plant.

    ``rnea`` includes the payload, the mass scale and the armature; the modelled friction is
    the plant's total ``coulomb = frictionloss`` (N m) and ``viscous = damping`` (N m s/rad),
    the description's own plus the mismatch. ``description`` is the nominal
    :class:`RobotModel` (its joint selection is kept) or a shipped name / file path; ``limits``
    the limits YAML path (None: the default one).
    """
    xml = make_plant_xml(description, mismatch)
    if isinstance(description, RobotModel):
        nominal = description
        robot = load_robot(str(nominal.description), limits, joints=nominal.joint_names,
                           locked_positions=list(nominal.locked.values()), xml_text=xml)
    else:
        robot = load_robot(str(description), limits, xml_text=xml)
    return robot.with_friction(robot.model.friction.copy(), robot.model.damping.copy())


class PlantConsistencyError(PlantMismatchError):
    """The nominal model and the plant without mismatch disagree."""


def check_plant_consistency(robot: RobotModel, samples: int = 20, seed: int = 0,
                            rtol: float = 1e-4) -> float:
    """Compare the nominal model with the plant built without mismatch; return the worst error.

    Bodies: mass (kg) of each joint's body in both (after pinocchio merged fixed links).
    Dynamics: rigid-body inverse dynamics (armature included, friction and damping excluded) at
    ``samples`` random states, pinocchio ``rnea`` vs MuJoCo ``mj_inverse``. An error larger than
    ``rtol`` times (1 + the joint's effort limit) N m raises :class:`PlantConsistencyError`
    naming the joint (``MjSpec.to_xml`` rounds to 6 digits, hence the tolerance).
    """
    xml = make_plant_xml(robot, PlantMismatch())
    m = mujoco.MjModel.from_xml_string(xml)
    names = tuple(m.joint(j).name for j in range(m.njnt))
    if names != robot.joint_names:
        raise PlantConsistencyError(f"plant joints {list(names)} differ from the model's "
                                    f"{list(robot.joint_names)}")
    pm = robot.model
    for jid in range(pm.njoints - 1, 0, -1):  # leaves first: the first mismatch names its body
        body = int(m.jnt_bodyid[jid - 1])
        mj_mass = float(m.body_subtreemass[body])
        pin_mass = float(sum(pm.inertias[k].mass for k in range(jid, pm.njoints)
                             if _descends(pm, k, jid)))
        if abs(mj_mass - pin_mass) > rtol * (1.0 + pin_mass):
            raise PlantConsistencyError(
                f"body '{m.body(body).name}' (joint '{names[jid - 1]}'): the plant carries "
                f"{mj_mass:.6g} kg, the nominal model {pin_mass:.6g} kg")
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_DAMPER)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SPRING)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    lo, hi = robot.limits.lower, robot.limits.upper
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    worst = 0.0
    scale = 1.0 + robot.limits.effort
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-1.0, 1.0, robot.dof) * np.minimum(robot.limits.velocity, 3.0)
        qdd = rng.uniform(-5.0, 5.0, robot.dof)
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        err = np.abs(d.qfrc_inverse - robot.rnea(q, qd, qdd)) / scale
        j = int(np.argmax(err))
        worst = max(worst, float(err[j]))
        if err[j] > rtol:
            raise PlantConsistencyError(
                f"joint '{robot.joint_names[j]}': the plant's inverse dynamics differ from the "
                f"nominal model's by {err[j] * scale[j]:.3g} N m at q = {np.round(q, 3).tolist()}")
    return worst


def _descends(model, k: int, root: int) -> bool:
    while k > 0:
        if k == root:
            return True
        k = model.parents[k]
    return False
