"""PD gains from the model and their stability at the controller rate.

The simulator's joint controller (``robot_sim.controller``) computes, once per period ``dt`` (s),
``tau = tau_ff + kp e + kd de`` from the measured error ``e = q_r - q`` (rad) and holds it for the
period; MuJoCo integrates with semi-implicit Euler (``Euler``/``implicitfast``: the velocity is
updated first, the position with the new velocity). For one joint of inertia ``m`` (kg m^2) the
error then follows, with ``w = dt de`` and the feed-forward cancelling the rest of the dynamics::

    w_(k+1) = w_k - a e_k - b w_k            a = kp dt^2 / m,  b = kd dt / m
    e_(k+1) = e_k + w_(k+1)

    A = [[1 - a, 1 - b], [-a, 1 - b]],   det(zI - A) = z^2 - (2 - a - b) z + (1 - b)

Jury's conditions for both roots inside the unit circle are ``|1 - b| < 1``, ``a > 0`` and
``4 - a - 2b > 0``; with ``kp, kd > 0`` the first follows from the third, so the loop is stable
exactly when::

    kp dt^2 + 2 kd dt < 4 m              (kd = 0: undamped, |z| = 1)

Joint damping (integrated implicitly) and dry friction only add dissipation; the bound leaves
them out. ``m`` includes the armature: the model's own plus the one the scenario knows
(``plant.armature``).

The bound is tightest where the joint is lightest, so a gain pair is checked against the
smallest inertia the joint has along the path: the effective inertia ``1 / (M(q)^-1)_jj`` (the
other joints free, the lower bound of what the joint sees), minimised over a grid of the path;
then the whole arm's linearised loop (``M(q)^-1`` coupling all joints) at every grid point, so
that two light joints that load each other are caught too. The damping of a stable loop is read
from the discrete poles ``z``: ``s = ln(z) / dt``, ``zeta = -Re(s) / |s|``.

Designed gains place the continuous poles of ``m e'' + kd e' + kp e = 0`` at bandwidth
``omega = 2 pi bandwidth_hz`` and damping ratio ``zeta`` for the largest inertia of the joint
along the path (the largest diagonal ``M_jj(q)``, armature included): ``kp = m_max omega^2``,
``kd = 2 zeta sqrt(kp m_max)``, with ``kp`` at least ``effort limit / STIFFNESS_ANGLE`` (a light
distal joint still holds its position against torque errors that scale with its torque range:
measurement bias, unmodelled load). Where that pair would use more than
:data:`STABILITY_MARGIN` of the stable range at the smallest inertia (``a + 2 b > 4
STABILITY_MARGIN`` there), the joint gets the discrete-time design at the smallest inertia
instead: a double pole ``z = p`` (critical damping of the discrete loop), ``b = 1 - p^2``,
``a = (1 - p)^2``, with ``p = sqrt(4 - 4 STABILITY_MARGIN) - 1`` so that ``a + 2 b`` uses exactly
that share (``kp`` no larger than the continuous design's). Twice the chosen gains therefore stay
within the bound; at larger inertias the same gains are slower and stay stable.

Units: kp N m/rad, kd N m s/rad, inertia kg m^2, dt s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from robot_path.params import ParamsError, ParamSpec, controller_period, get, vector
from robot_path.path import JointPath
from robot_path.robot_model import RobotModel

GAIN_PARAMS = (
    ParamSpec("controller.kp", [0.0],
              "PD position gains, N m/rad (per joint or one value; 0: from the model)"),
    ParamSpec("controller.kd", [0.0],
              "PD velocity gains, N m s/rad (per joint or one value; 0: from the model)"),
    ParamSpec("controller.bandwidth_hz", 3.0,
              "closed-loop bandwidth of the gains designed from the model, Hz"),
    ParamSpec("controller.damping_ratio", 1.0,
              "damping ratio of the gains designed from the model"),
)

#: Designed gains use at most this fraction of the stable range ``4 m_min``.
STABILITY_MARGIN = 0.4
#: A stable loop whose discrete poles are damped less than this gets a warning.
POOR_DAMPING = 0.3
#: Designed gains are at least ``effort limit / STIFFNESS_ANGLE`` N m/rad, rad.
STIFFNESS_ANGLE = 1.0
#: Path samples of the inertia range.
GRID_SAMPLES = 101


@dataclass(frozen=True)
class InertiaRange:
    """Per-joint inertia along a path, kg m^2, ``(n,)`` each: ``low`` the smallest effective
    inertia ``1/(M^-1)_jj``, ``high`` the largest diagonal ``M_jj``; ``mass_matrices``
    ``(K, n, n)`` on the grid (armature included)."""

    low: np.ndarray
    high: np.ndarray
    mass_matrices: np.ndarray


def inertia_range(robot: RobotModel, path: JointPath, armature: np.ndarray | None = None,
                  samples: int = GRID_SAMPLES) -> InertiaRange:
    """Inertia range of ``robot`` along ``path`` (``armature`` ``(n,)`` kg m^2 added to the
    diagonal on top of the model's own)."""
    model = robot.model
    data = model.createData()
    extra = np.zeros(robot.dof) if armature is None else np.asarray(armature, float)
    mats = []
    for q in path.q(np.linspace(0.0, 1.0, samples)):
        m = pin.crba(model, data, np.asarray(q, float))
        m = np.triu(m) + np.triu(m, 1).T
        mats.append(m + np.diag(extra))
    mats = np.array(mats)
    inv_diag = np.array([np.diag(np.linalg.inv(m)) for m in mats])
    diag = np.diagonal(mats, axis1=1, axis2=2)
    return InertiaRange(1.0 / inv_diag.max(axis=0), diag.max(axis=0), mats)


def stable_sum(kp: np.ndarray, kd: np.ndarray, dt: float) -> np.ndarray:
    """``kp dt^2 + 2 kd dt`` (kg m^2): stable while below ``4 m``."""
    return np.asarray(kp, float) * dt * dt + 2.0 * np.asarray(kd, float) * dt


def discrete_damping(kp: float, kd: float, m: float, dt: float) -> tuple[float, float]:
    """(spectral radius, damping ratio) of one joint's discrete PD loop (module docstring)."""
    a, b = kp * dt * dt / m, kd * dt / m
    z = np.roots([1.0, -(2.0 - a - b), 1.0 - b])
    radius = float(np.abs(z).max())
    if radius >= 1.0:
        return radius, 0.0
    s = np.log(z.astype(complex)) / dt
    zeta = -s.real / np.maximum(np.abs(s), 1e-300)
    return radius, float(zeta.min())


def coupled_radius(kp: np.ndarray, kd: np.ndarray, mass: np.ndarray, dt: float
                   ) -> tuple[float, int]:
    """Spectral radius of the whole arm's linearised loop at mass matrix ``mass`` ``(n, n)``
    and the joint that dominates its largest mode."""
    n = kp.size
    minv = np.linalg.inv(mass)
    ak, bd = dt * dt * minv * kp, dt * minv * kd  # M^-1 K dt^2, M^-1 D dt (columns scaled)
    eye = np.eye(n)
    a = np.block([[eye - ak, eye - bd], [-ak, eye - bd]])  # state (e, dt de)
    vals, vecs = np.linalg.eig(a)
    k = int(np.argmax(np.abs(vals)))
    return float(np.abs(vals[k])), int(np.argmax(np.abs(vecs[:n, k])))


@dataclass
class GainReport:
    """Gains of a scenario: ``kp`` ``(n,)`` N m/rad, ``kd`` ``(n,)`` N m s/rad, where they
    came from (``model`` or ``scenario``), the inertia range they were checked against and the
    warnings of the check."""

    joint_names: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    source: str
    inertia: InertiaRange
    rate_hz: float
    bandwidth_hz: float = float("nan")
    damping_ratio: float = float("nan")
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready figures (summary.json ``gains``)."""
        return {"source": self.source, "rate_hz": self.rate_hz,
                "bandwidth_hz": self.bandwidth_hz, "damping_ratio": self.damping_ratio,
                "joints": list(self.joint_names), "kp": self.kp.tolist(), "kd": self.kd.tolist(),
                "inertia_low": self.inertia.low.tolist(),
                "inertia_high": self.inertia.high.tolist(), "warnings": list(self.warnings)}

    def line(self) -> str:
        """One log line: the gains per joint."""
        pairs = ", ".join(f"{j} {p:.4g}/{d:.4g}" for j, p, d in zip(self.joint_names, self.kp,
                                                                    self.kd))
        what = (f"from the model ({self.bandwidth_hz:g} Hz, damping {self.damping_ratio:g})"
                if self.source == "model" else "from the scenario")
        return f"controller gains kp/kd {what} at {self.rate_hz:g} Hz: {pairs}"


def design_gains(inertia: InertiaRange, dt: float, bandwidth_hz: float, damping_ratio: float,
                 effort: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gains for ``bandwidth_hz`` and ``damping_ratio`` at the largest inertia, at least the
    stiffness floor ``effort / STIFFNESS_ANGLE``, within :data:`STABILITY_MARGIN` of the stable
    range at the smallest inertia (module docstring); ``effort`` ``(n,)`` N m."""
    omega = 2.0 * np.pi * bandwidth_hz
    m_hi, m_lo = inertia.high, inertia.low
    kp = np.maximum(m_hi * omega ** 2, np.asarray(effort, float) / STIFFNESS_ANGLE)
    kd = 2.0 * damping_ratio * np.sqrt(kp * m_hi)
    budget = 4.0 * STABILITY_MARGIN  # a + 2 b at the smallest inertia
    # discrete double pole p with (1 - p)^2 + 2 (1 - p^2) = budget
    p = -1.0 + np.sqrt(4.0 - budget)
    kp_d, kd_d = (1.0 - p) ** 2 * m_lo / dt ** 2, (1.0 - p * p) * m_lo / dt
    over = stable_sum(kp, kd, dt) > budget * m_lo
    return np.where(over, np.minimum(kp, kp_d), kp), np.where(over, kd_d, kd)


def check_gains(names: tuple[str, ...], kp: np.ndarray, kd: np.ndarray, inertia: InertiaRange,
                dt: float) -> list[str]:
    """Raise ParamsError for gains the controller rate cannot keep stable on some joint,
    naming the joint, its inertia and the largest stable gains; return warnings for poorly
    damped joints."""
    rate = 1.0 / dt
    total = stable_sum(kp, kd, dt)
    for j, name in enumerate(names):
        m = inertia.low[j]
        if not kp[j] > 0.0:
            raise ParamsError(f"controller.kp of joint '{name}' must be > 0 N m/rad for a stable "
                              f"position loop, got {kp[j]:g}")
        if total[j] >= 4.0 * m:
            f = 4.0 * m / total[j]
            raise ParamsError(
                f"controller.kp/kd of joint '{name}' ({kp[j]:.4g} N m/rad, {kd[j]:.4g} N m s/rad) "
                f"are unstable at controller.rate_hz {rate:g} Hz: the joint's inertia goes down "
                f"to {m:.4g} kg m^2 along the path, and kp dt^2 + 2 kd dt must stay below "
                f"4 x inertia; the largest stable gains at this kd/kp ratio are kp {kp[j] * f:.4g}"
                f", kd {kd[j] * f:.4g} (lower the gains, raise controller.rate_hz, or leave "
                "controller.kp/kd out to get gains from the model)")
    for mass in inertia.mass_matrices:
        radius, j = coupled_radius(kp, kd, mass, dt)
        if radius >= 1.0:
            m = 1.0 / np.linalg.inv(mass)[j, j]
            f = 4.0 * m / total[j]
            raise ParamsError(
                f"controller.kp/kd are unstable at controller.rate_hz {rate:g} Hz through the "
                f"coupling of the joints, worst on joint '{names[j]}' (inertia {m:.4g} kg m^2; "
                f"stable alone up to kp {kp[j] * f:.4g}, kd {kd[j] * f:.4g}): lower the gains "
                "or raise controller.rate_hz")
    warnings = []
    for j, name in enumerate(names):
        zeta = min(discrete_damping(kp[j], kd[j], m, dt)[1]
                   for m in (inertia.low[j], inertia.high[j]))
        if zeta < POOR_DAMPING:
            warnings.append(f"controller gains of joint '{name}' are poorly damped (damping ratio"
                            f" {zeta:.2f} at {rate:g} Hz over inertia {inertia.low[j]:.4g}-"
                            f"{inertia.high[j]:.4g} kg m^2): raise kd or lower kp")
    return warnings


def gains_from_params(params: dict[str, Any], robot: RobotModel, path: JointPath,
                      armature: np.ndarray | None = None) -> GainReport:
    """The scenario's gains: ``controller.kp``/``kd`` as given (checked), or designed from the
    model when absent (the default ``[0]``, or ``[]``). ``armature`` ``(n,)`` kg m^2: rotor
    inertia beyond the model's (the plant's ``plant.armature``)."""
    spec = {s.name: s for s in GAIN_PARAMS}
    dt = controller_period(params)
    n = robot.dof
    inertia = inertia_range(robot, path, armature)
    given = [get(params, spec[k]) not in ([], [0.0]) for k in ("controller.kp", "controller.kd")]
    if given[0] != given[1]:
        missing = "controller.kd" if given[0] else "controller.kp"
        raise ParamsError(f"{missing} is missing: give both controller.kp and controller.kd, or "
                          "neither (gains from the model)")
    bw = float(get(params, spec["controller.bandwidth_hz"]))
    zeta = float(get(params, spec["controller.damping_ratio"]))
    if given[0]:
        kp, kd = vector(params, spec["controller.kp"], n), vector(params, spec["controller.kd"], n)
        bad = np.flatnonzero(kd < 0)
        if bad.size:
            raise ParamsError(f"controller.kd of joint '{robot.joint_names[bad[0]]}' must be >= 0"
                              f", got {kd[bad[0]]:g}")
        source = "scenario"
    else:
        if not bw > 0:
            raise ParamsError(f"controller.bandwidth_hz must be > 0 Hz, got {bw:g}")
        if not zeta > 0:
            raise ParamsError(f"controller.damping_ratio must be > 0, got {zeta:g}")
        kp, kd = design_gains(inertia, dt, bw, zeta, robot.limits.effort)
        source = "model"
    warnings = check_gains(robot.joint_names, kp, kd, inertia, dt)
    report = GainReport(robot.joint_names, kp, kd, source, inertia, 1.0 / dt, warnings=warnings)
    if source == "model":
        report.bandwidth_hz, report.damping_ratio = bw, zeta
    return report
