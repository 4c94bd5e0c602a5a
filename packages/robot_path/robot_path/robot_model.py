"""Robot descriptions (MJCF or URDF) loaded into pinocchio, with datasheet limits and friction.

Descriptions are read by :mod:`robot_path.description` (vendor URDFs, ``package://`` URIs, joint
selection with the other joints locked); limits come from the URDF's ``<limit>`` plus a limits
file (project or MoveIt format, :func:`robot_path.limits.resolve_limits`).

A :class:`RobotModel` is what the planner and the learner *believe* about the robot: rigid-body
dynamics from pinocchio (``rnea`` includes armature read from MJCF, not damping or frictionloss)
plus an optional modelled joint friction ``tau_f = coulomb * sign(qd) + viscous * qd``.

All joint quantities are in the order of ``RobotModel.joint_names`` and in SI units:
positions rad, velocities rad/s, accelerations rad/s^2, torques N m.
"""

from __future__ import annotations

import tempfile
from dataclasses import KW_ONLY, dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from robot_path.description import (
    PACKAGE_SCHEME,
    DescriptionError,
    load_description,
    movable_joints,
    read_full_model,
    resolve_package_uri,
)
from robot_path.limits import (
    JointLimits,
    LimitsError,
    limit_file_table,
    resolve_limits,
    urdf_limit_table,
)

SHIPPED_ROBOTS = ("ur5e", "panda", "planar2")


class RobotModelError(ValueError):
    """A robot description or limits file cannot be used."""


def models_dir() -> Path:
    """Directory of the robot models shipped with this package."""
    return Path(str(resources.files("robot_path") / "models"))


def resolve_description(name_or_path: str) -> tuple[Path, Path | None]:
    """Return ``(description_path, default_limits_path)`` for a shipped name or a file path."""
    if name_or_path in SHIPPED_ROBOTS:
        d = models_dir() / name_or_path
        return d / f"{name_or_path}.xml", d / "limits.yaml"
    if name_or_path.startswith(PACKAGE_SCHEME):
        try:
            p = resolve_package_uri(name_or_path)
        except DescriptionError as e:
            raise RobotModelError(str(e)) from None
    else:
        p = Path(name_or_path).expanduser()
    if not p.is_file():
        raise RobotModelError(
            f"robot description '{name_or_path}' is neither a shipped robot "
            f"{SHIPPED_ROBOTS} nor an existing MJCF/URDF file"
        )
    for cand in (p.parent / "limits.yaml", p.parent / "joint_limits.yaml",
                 p.parent.parent / "config" / "joint_limits.yaml"):
        if cand.is_file():
            return p, cand
    return p, None


def build_pinocchio_model(description: Path | str, xml_text: str | None = None) -> pin.Model:
    """Build a fixed-base pinocchio model from an MJCF (``.xml``) or URDF (``.urdf``) file.

    ``xml_text`` builds from an MJCF string instead (written to a temporary file, because the
    pinocchio MJCF parser reads files).
    """
    if xml_text is not None:
        with tempfile.NamedTemporaryFile("w", suffix=".xml", delete=True) as f:
            f.write(xml_text)
            f.flush()
            return build_pinocchio_model(f.name)
    path = Path(description)
    if path.suffix.lower() == ".urdf":
        model = pin.buildModelFromUrdf(str(path))
    elif path.suffix.lower() == ".xml":
        model = pin.buildModelFromMJCF(str(path))
    else:
        raise RobotModelError(f"unknown robot description type '{path.suffix}' (use .xml or .urdf)")
    if model.nq != model.nv:
        raise RobotModelError(
            f"{path.name}: only fixed-base arms with revolute/prismatic joints are supported "
            f"(nq={model.nq}, nv={model.nv})"
        )
    return model


@dataclass
class RobotModel:
    """Dynamic model of a serial arm: pinocchio rigid-body dynamics, limits and friction.

    Attributes:
        name: robot name (shipped name or file stem).
        model: pinocchio model (fixed base, ``nq == nv``).
        limits: joint limits in the model's joint order.
        coulomb: Coulomb friction per joint, N m (``coulomb * sign(qd)``).
        viscous: viscous friction per joint, N m s/rad (``viscous * qd``).
        description: path of the MJCF/URDF it was built from.
        locked: joints of the description that are not controlled, ``{name: position}`` (rad
            or m), locked in the model and in the plant.
    """

    name: str
    model: pin.Model
    limits: JointLimits
    _: KW_ONLY
    coulomb: np.ndarray = field(default_factory=lambda: np.zeros(0))
    viscous: np.ndarray = field(default_factory=lambda: np.zeros(0))
    description: Path | None = None
    locked: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.model.nv
        self.coulomb = np.zeros(n) if self.coulomb.size == 0 else np.asarray(self.coulomb, float)
        self.viscous = np.zeros(n) if self.viscous.size == 0 else np.asarray(self.viscous, float)
        if self.coulomb.shape != (n,) or self.viscous.shape != (n,):
            raise RobotModelError(f"friction vectors must have {n} entries")
        model_names = tuple(self.model.names[1:])
        if tuple(self.limits.names) != model_names:
            raise RobotModelError(
                f"limits joints {list(self.limits.names)} do not match the description's "
                f"joints {list(model_names)}"
            )
        self.data = self.model.createData()
        self._pool: pin.ModelPool | None = None  # for the batched rnea, made on first use

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_pool"] = None  # pinocchio's ModelPool does not pickle; rebuilt on demand
        return state

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.model.names[1:])

    @property
    def dof(self) -> int:
        return self.model.nv

    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Rigid-body inverse dynamics (incl. armature), N m; rows of ``(K, n)`` arrays or ``(n,)``.

        Batches run in pinocchio's C++ loop (``rneaInParallel`` with one thread), no Python loop.
        """
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        if q.ndim == 1:
            return pin.rnea(self.model, self.data, q, qd, qdd).copy()
        n = self.model.nv
        if q.ndim != 2 or q.shape[1] != n or qd.shape != q.shape or qdd.shape != q.shape:
            raise ValueError(f"rnea needs q, qd, qdd of one shape (K, {n}), got {q.shape}, "
                             f"{qd.shape}, {qdd.shape}")
        if q.shape[0] < 2:  # rneaInParallel squeezes a batch of one
            m, d = self.model, self.data
            out = [pin.rnea(m, d, x, y, z) for x, y, z in zip(q, qd, qdd)]
            return np.array(out).reshape(q.shape)
        if self._pool is None:  # model copies for pinocchio's batched C++ rnea (one thread)
            self._pool = pin.ModelPool(self.model, 1)
        tau = pin.rneaInParallel(1, self._pool, q.T, qd.T, qdd.T)
        return np.ascontiguousarray(np.reshape(tau, (n, q.shape[0])).T)  # 1 joint: squeezed

    def friction(self, qd: np.ndarray, coulomb_sign: np.ndarray | None = None) -> np.ndarray:
        """Modelled joint friction torque, N m, for velocities ``qd`` (rad/s); ``coulomb_sign``
        (same shape) replaces ``sign(qd)`` when given (a smoothed sign)."""
        qd = np.asarray(qd, dtype=float)
        sign = np.sign(qd) if coulomb_sign is None else coulomb_sign
        return self.coulomb * sign + self.viscous * qd

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                         coulomb_sign: np.ndarray | None = None) -> np.ndarray:
        """Model torque T(q, qd, qdd) = rnea + friction, N m (the learner's nominal T);
        ``coulomb_sign`` as in :meth:`friction`."""
        return self.rnea(q, qd, qdd) + self.friction(qd, coulomb_sign)

    def with_friction(self, coulomb: np.ndarray, viscous: np.ndarray) -> RobotModel:
        """Copy of this model with other friction coefficients."""
        return RobotModel(self.name, self.model, self.limits, coulomb=np.asarray(coulomb, float),
                          viscous=np.asarray(viscous, float), description=self.description,
                          locked=dict(self.locked))


def _check_urdf_limits(path: Path, limits_path: Path | None) -> None:
    """Name a URDF joint without effort/velocity limit (in the URDF or the limits file) before
    the URDF parser refuses the whole file."""
    table = urdf_limit_table(path)
    extra = limit_file_table(limits_path)[0] if limits_path is not None else {}
    for joint, entry in table.items():
        for key in ("effort", "velocity"):
            if key not in entry and key not in extra.get(joint, {}):
                where = str(path) + (f" or {limits_path}" if limits_path else "")
                raise LimitsError(f"joint '{joint}' has no {key} limit in {where} (the URDF "
                                  "parser needs <limit effort velocity> on every revolute and "
                                  "prismatic joint)")


def robot_limits(path: Path, limits_path: Path | None, joint_names: tuple[str, ...],
                 all_joints: tuple[str, ...]) -> tuple[JointLimits, dict[str, dict]]:
    """Limits of ``joint_names``: the URDF's ``<limit>`` (URDF descriptions) overridden by the
    limits file; also the file's raw table (for its friction entries)."""
    sources = []
    if path.suffix.lower() == ".urdf":
        sources.append((str(path), urdf_limit_table(path)))
    table: dict[str, dict] = {}
    if limits_path is not None:
        table, _ = limit_file_table(limits_path)
        sources.append((str(limits_path), table))
    if not sources:
        raise RobotModelError(
            f"no limits file for '{path}': an MJCF carries no effort and velocity limits; pass a "
            "limits YAML as robot.limits (project or MoveIt joint_limits.yaml format, see "
            "docs/robots.md)")
    return resolve_limits(joint_names, all_joints, sources), table


def load_robot(
    description: str,
    limits: str | None = None,
    *,
    joints: tuple[str, ...] = (),
    locked_positions: list[float] | None = None,
    xml_text: str | None = None,
    coulomb: np.ndarray | None = None,
    viscous: np.ndarray | None = None,
) -> RobotModel:
    """Load a robot: shipped name (``ur5e``, ``panda``, ``planar2``), MJCF/URDF path or
    ``package://`` URI, plus limits.

    Args:
        description: shipped robot name, path to an MJCF ``.xml`` / URDF ``.urdf``, or
            ``package://<package>/<path>``.
        limits: limits YAML path (project or MoveIt format); default the shipped one, else
            ``limits.yaml`` / ``joint_limits.yaml`` beside the file or ``../config/
            joint_limits.yaml``. A URDF's own ``<limit>`` values are the base it overrides.
        joints: controlled joints (default every movable joint); the others are locked.
        locked_positions: positions of the locked joints (one value, or one per locked joint in
            model order; default 0).
        xml_text: build the dynamics from this MJCF string instead (e.g. a true-plant variant,
            which holds only the controlled joints); names and limits still come from
            ``description``/``limits``.
        coulomb, viscous: friction to model (default: ``coulomb``/``viscous`` of the limits file
            per joint, else the description's own: URDF ``<dynamics friction damping>``, MJCF
            ``frictionloss``/``damping``).
    """
    path, default_limits = resolve_description(description)
    if limits and limits.startswith(PACKAGE_SCHEME):
        try:
            limits = str(resolve_package_uri(limits))
        except DescriptionError as e:
            raise RobotModelError(f"robot.limits: {e}") from None
    limits_path = Path(limits).expanduser() if limits else default_limits
    if limits_path is not None and not limits_path.is_file():
        raise RobotModelError(f"limits file {limits_path} does not exist")
    try:
        if path.suffix.lower() == ".urdf":
            _check_urdf_limits(path, limits_path)
        full = read_full_model(path)
        reduced, locked = load_description(path, tuple(joints), locked_positions)
        model = reduced if xml_text is None else build_pinocchio_model(path, xml_text)
        names = tuple(reduced.names[1:])
        if tuple(model.names[1:]) != names:
            raise RobotModelError(f"plant joints {list(model.names[1:])} differ from the "
                                  f"description's {list(names)}")
        lim, table = robot_limits(path, limits_path, names, movable_joints(full))
    except DescriptionError as e:
        raise RobotModelError(str(e)) from None

    def friction(key: str, own: np.ndarray) -> np.ndarray:
        return np.array([float(table.get(j, {}).get(key, own[i])) for i, j in enumerate(names)])

    c = friction("coulomb", reduced.friction) if coulomb is None else np.asarray(coulomb, float)
    v = friction("viscous", reduced.damping) if viscous is None else np.asarray(viscous, float)
    return RobotModel(path.stem, model, lim, coulomb=c, viscous=v, description=path,
                      locked=locked)
