"""Identified parametric mismatch: a payload's 10 inertial parameters and joint friction/armature.

The hybrid learner (``learner.mode: hybrid``) identifies what the nominal model misses as a
:class:`ParametricCorrection` and the planner plans with ``nominal + identified + alpha``:
:meth:`ParametricCorrection.apply` returns a :class:`~robot_path.robot_model.RobotModel` whose
pinocchio model carries the payload inertia on the payload body's joint and the extra armature,
and whose friction adds the identified Coulomb and viscous coefficients. Its path-dynamics
coefficients (``robot_path.path_dynamics``) then hold the identified terms, linear in
(sdd, sd^2, 1) like the nominal ones.

Payload parameters (pinocchio's dynamic-parameter order, in the payload body frame)::

    phi = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)

kg, kg m, kg m^2; the inertia is about the body frame origin, not the COM. They are physically
consistent when the pseudo-inertia ``J = [[Sigma, h], [h', m]]`` (``Sigma = tr(I)/2 1 - I``,
``h = m c``) is positive semidefinite (mass >= 0, inertia about the COM PSD with the triangle
inequalities); friction and armature must be >= 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot_path.params import ParamSpec
from robot_path.robot_model import RobotModel

PAYLOAD_NAMES = ("m", "mcx", "mcy", "mcz", "ixx", "ixy", "iyy", "ixz", "iyz", "izz")
JOINT_KINDS = ("coulomb", "viscous", "armature")
LEARNER_MODES = ("alpha", "hybrid")

#: Declared by the learner and by the planner (the planner waits for the identification of an
#: iteration in hybrid mode before re-planning).
MODE_PARAMS = (
    ParamSpec("learner.mode", "alpha",
              "alpha (the paper's nonparametric correction) or hybrid (identified payload, "
              "friction, armature + alpha on the residual)"),
    ParamSpec("learner.payload_body", "",
              "body whose payload the hybrid mode identifies ('': the tip of the controlled "
              "chain)"),
)


class ParametricError(ValueError):
    """A parametric correction is malformed or does not fit the robot."""


def phi_to_pseudo(phi: np.ndarray) -> np.ndarray:
    """Pseudo-inertia ``(4, 4)`` of dynamic parameters ``phi`` ``(10,)``."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = np.asarray(phi, float)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    j = np.zeros((4, 4))
    j[:3, :3] = sigma
    j[:3, 3] = j[3, :3] = (hx, hy, hz)
    j[3, 3] = m
    return j


def pseudo_to_phi(j: np.ndarray) -> np.ndarray:
    """Dynamic parameters ``(10,)`` of a pseudo-inertia ``(4, 4)``."""
    j = 0.5 * (np.asarray(j, float) + np.asarray(j, float).T)
    sigma = j[:3, :3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array([j[3, 3], *j[:3, 3], inertia[0, 0], inertia[0, 1], inertia[1, 1],
                     inertia[0, 2], inertia[1, 2], inertia[2, 2]])


def transform_phi(phi: np.ndarray, placement: pin.SE3) -> np.ndarray:
    """Parameters of the same body expressed in the frame ``placement`` maps *from*: for
    ``placement`` = parent_M_child and ``phi`` in the child frame, the result is in the parent
    frame (``J_parent = T J_child T'``, T the 4x4 homogeneous matrix). Linear in ``phi``."""
    t = placement.homogeneous
    return pseudo_to_phi(t @ phi_to_pseudo(phi) @ t.T)


def consistency_problem(phi: np.ndarray, tol: float = 1e-9) -> str:
    """'' if ``phi`` is physically consistent (pseudo-inertia PSD within ``tol``), else why not."""
    eig = np.linalg.eigvalsh(phi_to_pseudo(phi))
    scale = max(1.0, float(np.abs(eig).max()))
    if eig[0] < -tol * scale:
        return f"pseudo-inertia not positive semidefinite (smallest eigenvalue {eig[0]:.3g})"
    return ""


@dataclass(frozen=True)
class ParametricCorrection:
    """Identified mismatch on top of the nominal model.

    Attributes:
        joint_names: joint order of the per-joint arrays.
        payload_body: body (pinocchio frame) the payload parameters are expressed in.
        payload: ``(10,)`` dynamic parameters of the payload in that body's frame (see module).
        coulomb: ``(n,)`` extra Coulomb friction, N m (``coulomb * sign(qd)``).
        viscous: ``(n,)`` extra viscous friction, N m s/rad.
        armature: ``(n,)`` extra rotor inertia, kg m^2.
        iteration: the run (iteration) it was identified after; -1 for none.
    """

    joint_names: tuple[str, ...]
    payload_body: str
    payload: np.ndarray
    coulomb: np.ndarray
    viscous: np.ndarray
    armature: np.ndarray
    iteration: int = -1

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for name, size in (("payload", 10), ("coulomb", n), ("viscous", n), ("armature", n)):
            arr = np.asarray(getattr(self, name), float).ravel()
            if arr.shape != (size,):
                raise ParametricError(f"{name} has {arr.size} values, expected {size}")
            if not np.isfinite(arr).all():
                raise ParametricError(f"{name} has non-finite values {arr.tolist()}")
            object.__setattr__(self, name, arr)
        if not self.payload_body:
            raise ParametricError("payload_body must be a body name")

    @classmethod
    def zero(cls, joint_names: tuple[str, ...], payload_body: str = "tool0"
             ) -> ParametricCorrection:
        n = len(joint_names)
        return cls(tuple(joint_names), payload_body, np.zeros(10), np.zeros(n), np.zeros(n),
                   np.zeros(n))

    # ------------------------------------------------------------ flat form (the message)
    def labels(self) -> list[str]:
        """Names of :meth:`vector`'s entries: ``<body>:m`` .. ``<body>:izz``, then
        ``coulomb:<joint>``, ``viscous:<joint>``, ``armature:<joint>``."""
        return ([f"{self.payload_body}:{p}" for p in PAYLOAD_NAMES]
                + [f"{k}:{j}" for k in JOINT_KINDS for j in self.joint_names])

    def vector(self) -> np.ndarray:
        return np.concatenate([self.payload, self.coulomb, self.viscous, self.armature])

    @classmethod
    def from_labels(cls, labels: list[str], values: np.ndarray, iteration: int = -1
                    ) -> ParametricCorrection:
        """Inverse of (:meth:`labels`, :meth:`vector`); raises :class:`ParametricError`."""
        values = np.asarray(values, float)
        if len(labels) != values.size or len(labels) < 10 or (len(labels) - 10) % 3:
            raise ParametricError(f"{len(labels)} labels for {values.size} values: need 10 "
                                  "payload labels and 3 per joint")
        body = labels[0].split(":", 1)[0]
        if labels[:10] != [f"{body}:{p}" for p in PAYLOAD_NAMES]:
            raise ParametricError(f"the first 10 labels must be <body>:{','.join(PAYLOAD_NAMES)}"
                                  f", got {labels[:10]}")
        n = (len(labels) - 10) // 3
        joints = tuple(lb.split(":", 1)[-1] for lb in labels[10:10 + n])
        expected = [f"{k}:{j}" for k in JOINT_KINDS for j in joints]
        if labels[10:] != expected:
            raise ParametricError(f"joint labels must be {expected}, got {labels[10:]}")
        return cls(joints, body, values[:10], values[10:10 + n], values[10 + n:10 + 2 * n],
                   values[10 + 2 * n:], int(iteration))

    # ------------------------------------------------------------ figures
    @property
    def payload_mass(self) -> float:
        """kg."""
        return float(self.payload[0])

    @property
    def payload_com(self) -> np.ndarray:
        """COM in the payload body frame, m (zeros for a zero mass)."""
        m = self.payload[0]
        return self.payload[1:4] / m if m > 1e-12 else np.zeros(3)

    def figures(self) -> dict[str, float]:
        """Flat figures for diagnostics and summaries (payload mass kg, COM m, friction,
        armature per joint)."""
        out = {"payload_mass_kg": self.payload_mass}
        out.update({f"payload_com_{a}_m": float(c) for a, c in zip("xyz", self.payload_com)})
        for kind in JOINT_KINDS:
            out.update({f"{kind}:{j}": float(v)
                        for j, v in zip(self.joint_names, getattr(self, kind))})
        return out

    # ------------------------------------------------------------ the corrected model
    def apply(self, robot: RobotModel) -> RobotModel:
        """``robot`` plus this correction: payload inertia on the payload body's joint, armature
        added to the model's, friction coefficients added."""
        if tuple(self.joint_names) != robot.joint_names:
            raise ParametricError(f"identified parameters for joints {list(self.joint_names)}, "
                                  f"the robot has {list(robot.joint_names)}")
        model = pin.Model(robot.model)
        joint, placement = payload_joint(model, self.payload_body)
        if self.payload[0] > 1e-12:
            phi_joint = transform_phi(self.payload, placement)
            model.inertias[joint] = model.inertias[joint] + pin.Inertia.FromDynamicParameters(
                phi_joint)
        model.armature = np.asarray(model.armature) + self.armature
        return RobotModel(robot.name, model, robot.limits, coulomb=robot.coulomb + self.coulomb,
                          viscous=robot.viscous + self.viscous, description=robot.description,
                          locked=dict(robot.locked))


def payload_joint(model: pin.Model, body: str) -> tuple[int, pin.SE3]:
    """(joint index, joint_M_body placement) of pinocchio frame ``body``."""
    if not model.existFrame(body):
        names = sorted({f.name for f in model.frames})
        raise ParametricError(f"payload body '{body}' is not a frame of the model ({names})")
    frame = model.frames[model.getFrameId(body)]
    return int(frame.parentJoint), pin.SE3(frame.placement)


@dataclass(frozen=True)
class NormalEquations:
    """The hybrid identification's accumulated data, per run: what a restarted learner needs
    to go on identifying where it stopped (``ilc_learner.identification``).

    Attributes:
        joint_names, payload_body: the identification's joints and payload body.
        blocks: ``(B, 2 + p + p^2)`` rows ``(iteration, samples, A'b (p,), A'A (p*p, row-major))``
            with ``p`` = 10 + 3n parameters (weighted rows, see the identification). Row 0 is the
            base: every run folded together, its iteration the newest of them (-1: none); rows
            1.. are single runs, oldest first (kept apart so that a repeated run replaces its
            first try's data).
    """

    joint_names: tuple[str, ...]
    payload_body: str
    blocks: np.ndarray

    def __post_init__(self) -> None:
        p = 10 + 3 * len(self.joint_names)
        blocks = np.atleast_2d(np.asarray(self.blocks, float))
        if blocks.ndim != 2 or blocks.shape[0] < 1 or blocks.shape[1] != 2 + p + p * p:
            raise ParametricError(f"normal equations of {len(self.joint_names)} joints need rows "
                                  f"of {2 + p + p * p} values, got shape {blocks.shape}")
        if not np.isfinite(blocks).all():
            raise ParametricError("normal equations hold non-finite values")
        its = blocks[1:, 0]
        if (np.diff(its) <= 0).any() or (its.size and its[0] <= blocks[0, 0]):
            raise ParametricError(f"run iterations must rise after the base's "
                                  f"{int(blocks[0, 0])}, got {its.astype(int).tolist()}")
        object.__setattr__(self, "blocks", blocks)

    @property
    def n_params(self) -> int:
        return 10 + 3 * len(self.joint_names)

    @property
    def iteration(self) -> int:
        """The newest run's iteration (-1: none)."""
        return int(self.blocks[-1, 0])

    def label(self) -> str:
        """Self-describing layout label: ``<body>;<joint>,<joint>,...``."""
        return f"{self.payload_body};{','.join(self.joint_names)}"

    @classmethod
    def from_label(cls, label: str, blocks: np.ndarray) -> NormalEquations:
        """Inverse of :meth:`label`; raises :class:`ParametricError`."""
        body, sep, joints = label.partition(";")
        if not sep or not body or not joints:
            raise ParametricError(f"normal-equations label must be '<body>;<joints>', got "
                                  f"'{label}'")
        return cls(tuple(joints.split(",")), body, blocks)
