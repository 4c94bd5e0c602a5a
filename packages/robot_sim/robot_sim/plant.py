"""A MuJoCo plant under a JointTrajectoryController-style joint controller.

:class:`MujocoPlant` simulates the true-plant MJCF at the controller period ``dt`` (the MuJoCo
timestep) with contacts and MuJoCo actuators disabled: the joint torque is written to
``qfrc_applied``. Each step the controller reads the *measured* (noisy) ``q``, ``qd``, computes
``tau = sat(tau_ff + kp (q_r - q_m) + kd (qd_r - qd_m) [+ g(q_m)])`` and holds it for one step
(zero-order hold). The reference is interpolated like ros2_controllers' JTC
(``robot_path.jtc_interpolation``).

Command interfaces (``interface``), as the JTC has them: ``effort`` takes the reference's effort
field as ``tau_ff``; ``position`` is the drive's own position servo: the PD of ``gains`` (stiff
ones, for a drive) at the controller rate on the interpolated reference, with an integral term
(:mod:`robot_sim.controller`), plus the feed-forward of the drive's own dynamic model when it has
one (``drive_model``'s inverse dynamics of the interpolated reference, as industrial controllers
compute it from the vendor's model, which knows neither the payload nor the plant's friction),
torque-saturated at the effort limit. It rejects a reference with an effort field with the JTC's
error (:data:`EFFORT_FIELD_ERROR`). ``gravity_compensation``: the drive adds ``g(q_m)`` of the
true plant (MuJoCo's bias force at zero velocity) to every command, as Franka and UR torque
modes do.

Start (:meth:`MujocoPlant.start`): ``teleport`` resets the plant to the reference's first point at
rest; without it the plant goes on from its current state, and before the first point's time
the reference is the JTC's segment from the measured state at the execution's first sample to
the first point (cubic Hermite in positions and velocities), with the feed-forward the
controller held before (``hold_effort``; the reference's effort from the first point on). ``lead``
controller periods before the reference's start belong to that segment (the time between the
controller taking the reference and its ``header.stamp``). :meth:`MujocoPlant.hold` holds a
pose (the last point of the last reference) from the current state for a number of steps.

Sample pairing (docs/architecture.md): sample ``k`` at ``t_k = k dt`` holds ``q(t_k)``,
``qd(t_k)`` (measured) and the torque applied from ``t_k`` to ``t_k + dt``, so that
``tau_m[k]`` (noise-free) equals MuJoCo's inverse dynamics at ``(q_k, qd_k, (qd_(k+1) - qd_k)/dt)``.

:meth:`MujocoPlant.start` returns an :class:`Execution` that advances step by step (for a node
that streams joint states) or all at once; :meth:`MujocoPlant.run` is ``start`` + ``advance`` +
``result``. Both use the single step loop of :meth:`Execution.advance`.

Protective stop (``max_following_error`` > 0, rad): as on a real controller, a sample whose
measured position is farther than that from the reference on any joint stops the run: from that
sample on the controller holds the position measured there (velocity reference 0, feed-forward
held), which brings the arm to rest, and the record ends ``settle_time`` later.
:attr:`Execution.abort_reason` then says when, which joint and by how much.
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import add

import mujoco
import numpy as np
from robot_path.jtc_interpolation import interpolate_effort, interpolate_reference
from robot_path.limits import JointLimits
from robot_path.measured_run import MeasuredRun
from robot_path.reference import JointReference, ReferenceError, validate_reference
from robot_path.robot_model import RobotModel

from robot_sim.controller import ControllerGains, control_law, saturated_rows
from robot_sim.noise import MeasurementNoise
from robot_sim.true_plant import JointLoad

#: Controller steps per chunk of :meth:`Execution.advance` (bounds its per-step Python lists).
CHUNK = 256
#: The command interfaces a joint controller claims.
COMMAND_INTERFACES = ("effort", "position")
#: The position servo's integral term: ``ki = kp * 2 pi f`` with this corner frequency, Hz (well
#: below the servo's bandwidth, so it removes a constant load without shaping the motion).
POSITION_SERVO_INTEGRAL_HZ = 1.0
#: The Jazzy JTC's error for a trajectory with effort fields on a position command interface.
EFFORT_FIELD_ERROR = ("Trajectories with effort fields are only supported for controllers using "
                      "the 'effort' command interface")


class PlantError(RuntimeError):
    """The plant cannot be built from the description, or the simulation diverged."""


class _DivergedError(Exception):
    """The joint load cannot be computed at the state (``math.sin`` of an infinite position)."""


@dataclass(frozen=True, kw_only=True)
class PlantSample:
    """One controller sample: time s, measured ``q_m`` rad / ``qd_m`` rad/s, torques N m (``(n,)``).

    ``tau_m`` = applied torque + sensor noise, ``tau_cmd`` = commanded before saturation,
    ``saturated`` = any joint clipped, ``q_ref`` = interpolated reference position.
    """

    t: float
    q_m: np.ndarray
    qd_m: np.ndarray
    tau_m: np.ndarray
    tau_cmd: np.ndarray
    saturated: bool
    q_ref: np.ndarray


class MujocoPlant:
    """MuJoCo true plant + PD/feed-forward controller with saturation and measurement noise.

    Args:
        xml: MJCF text of the plant (e.g. ``robot_sim.true_plant.make_plant_xml``).
        limits: datasheet limits in the plant's joint order (``limits.names`` must equal the MJCF
            hinge/slide joints in order); effort saturates the torque, positions validate
            references.
        gains: PD gains ``(n,)``.
        noise: measurement noise (None: noise-free).
        dt: controller period = MuJoCo timestep, s.
        max_following_error: protective stop threshold on ``|q_r - q_m|``, rad (0: off).
        load: joint load torques beyond MuJoCo's joint model (Stribeck excess, ripple;
            ``robot_sim.true_plant.joint_load``): the plant applies ``tau - load(q, qd)`` at
            the true state every step (deterministic). None: none.
        interface: command interface, :data:`COMMAND_INTERFACES` (module docstring).
        gravity_compensation: the drive adds the true plant's ``g(q_m)`` to every command.
        drive_model: the drive's own model whose inverse dynamics of the reference feeds the
            position servo forward (None: a plain PD).
    """

    def __init__(
        self,
        xml: str,
        limits: JointLimits,
        gains: ControllerGains,
        noise: MeasurementNoise | None = None,
        dt: float = 0.001,
        max_following_error: float = 0.0,
        load: JointLoad | None = None,
        interface: str = "effort",
        gravity_compensation: bool = False,
        drive_model: RobotModel | None = None,
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise PlantError(f"controller period dt must be finite and > 0, got {dt}")
        if not (np.isfinite(max_following_error) and max_following_error >= 0):
            raise PlantError(f"controller.max_following_error must be finite and >= 0 rad, got "
                             f"{max_following_error}")
        self.max_following_error = float(max_following_error)
        if interface not in COMMAND_INTERFACES:
            raise PlantError(f"controller.command_interface must be one of "
                             f"{list(COMMAND_INTERFACES)}, got '{interface}'")
        self.interface = interface
        self.gravity_compensation = bool(gravity_compensation)
        self.drive_model = drive_model if interface == "position" else None
        try:
            self._model = mujoco.MjModel.from_xml_string(xml)
        except Exception as e:  # mujoco raises ValueError with the parser's message
            raise PlantError(f"MuJoCo cannot load the plant XML: {e}") from None
        m = self._model
        names = tuple(m.joint(j).name for j in range(m.njnt))
        types = {int(m.jnt_type[j]) for j in range(m.njnt)}
        if m.nq != m.nv or not types <= {int(mujoco.mjtJoint.mjJNT_HINGE),
                                         int(mujoco.mjtJoint.mjJNT_SLIDE)}:
            raise PlantError("the plant must be a fixed-base arm of hinge/slide joints")
        if names != tuple(limits.names):
            raise PlantError(f"plant joints {list(names)} differ from the limits' joints "
                             f"{list(limits.names)} (same names, same order needed)")
        n = len(names)
        if gains.dof != n:
            raise PlantError(f"gains have {gains.dof} entries, the plant has {n} joints")
        m.opt.timestep = float(dt)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)  # divergence -> NaN
        self._data = mujoco.MjData(m)
        self.joint_names = names
        self.limits = limits
        self.gains = gains
        self.noise = noise if noise is not None else MeasurementNoise()
        self.noise.draw(np.random.default_rng(0), 1, n)  # checks per-joint sizes now
        self.dt = float(dt)
        self.load = load if load is not None and load.active else None
        #: the load as a function of one state's Python floats (Execution's step loop)
        self.load_at = self.load.at() if self.load is not None else None
        #: the controller's law of one step on Python floats (Execution's step loop)
        # the drive's position servo integrates its error (robot_sim.controller)
        ki = gains.kp * 2 * np.pi * POSITION_SERVO_INTEGRAL_HZ \
            if interface == "position" else None
        self.law = control_law(gains, limits.effort, ki, dt)
        self._rng = self.noise.generator()
        self._active: Execution | None = None
        self._gravity_data = mujoco.MjData(m) if self.gravity_compensation else None

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def mj_model(self) -> mujoco.MjModel:
        """The MuJoCo model as simulated (timestep ``dt``, contacts and actuators disabled)."""
        return self._model

    @property
    def mj_data(self) -> mujoco.MjData:
        """The MuJoCo state (for inspection; the plant owns and overwrites it)."""
        return self._data

    def reseed(self, seed: int | None) -> None:
        """Restart the noise generator from ``seed``."""
        self._rng = np.random.default_rng(seed)

    def reset(self, q0: np.ndarray) -> None:
        """Put the plant at rest at ``q0`` (rad, ``(n,)``), time 0."""
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.dof,) or not np.isfinite(q0).all():
            raise PlantError(f"reset position must be {self.dof} finite values, got {q0}")
        d = self._data
        getattr(self.law, "reset", lambda: None)()  # a drive's integral term starts at 0
        mujoco.mj_resetData(self._model, d)
        d.qpos[:] = q0
        mujoco.mj_forward(self._model, d)

    def gravity(self, q: list[float]) -> list[float]:
        """The true plant's gravity torque ``g(q)`` (N m) at positions ``q`` (rad)."""
        m, d = self._model, self._gravity_data
        if d is None:
            d = self._gravity_data = mujoco.MjData(m)
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        out = np.empty(m.nv)
        mujoco.mj_rne(m, d, 0, out)
        return out.tolist()

    def check_interface(self, reference: JointReference) -> None:
        """Raise ReferenceError (the JTC's text) for an effort field on a position interface."""
        if self.interface == "position" and reference.effort is not None:
            raise ReferenceError(EFFORT_FIELD_ERROR)

    def start(self, reference: JointReference, settle_time: float = 0.2, *,
              teleport: bool = True, lead: int = 0,
              hold_effort: np.ndarray | None = None) -> Execution:
        """Validate ``reference`` and prepare its execution: reset to its first point at rest
        (``teleport``), else from the current state, ``lead`` controller periods before its
        start (module docstring), holding the feed-forward ``hold_effort`` (N m, None: none)
        until its first point.

        Raises ``robot_path.reference.ReferenceError`` (nothing is simulated) for a reference
        that breaks the controller contract. Samples run from t = -lead dt to
        ``reference.duration + settle_time`` (s); after the last point it is held.
        """
        validate_reference(reference, self.joint_names, self.limits)
        self.check_interface(reference)
        if not (np.isfinite(settle_time) and settle_time >= 0):
            raise PlantError(f"settle_time must be finite and >= 0, got {settle_time}")
        if lead < 0 or (teleport and lead):
            raise PlantError(f"lead must be >= 0 controller periods (0 with teleport), got {lead}")
        ex = Execution(self, reference, float(settle_time), teleport=teleport, lead=int(lead),
                       hold_effort=hold_effort)
        self._active = ex
        return ex

    def hold(self, q: np.ndarray, effort: np.ndarray | None, steps: int) -> Execution:
        """Hold the pose ``q`` (rad, at rest; ``effort`` N m the feed-forward, None: none) from
        the current state for ``steps`` controller periods (the JTC after a trajectory's end)."""
        q = np.asarray(q, float)
        ref = JointReference(self.joint_names, np.array([0.0, max(1, steps) * self.dt]),
                             np.array([q, q]), np.zeros((2, self.dof)), np.zeros((2, self.dof)),
                             effort=None if effort is None or self.interface == "position"
                             else np.array([effort, effort], float))
        ex = Execution(self, ref, 0.0, teleport=False, samples=max(1, int(steps)))
        self._active = ex
        return ex

    def run(self, reference: JointReference, settle_time: float = 0.2, *,
            teleport: bool = True) -> MeasuredRun:
        """Execute ``reference`` (from rest at its first point with ``teleport``); the measured
        run at every step."""
        ex = self.start(reference, settle_time, teleport=teleport)
        ex.advance()
        return ex.result()


class Execution:
    """One reference being executed on a :class:`MujocoPlant` (made by :meth:`MujocoPlant.start`).

    The reference, feed-forward and noise are precomputed at all sample times; :meth:`advance`
    runs the control loop and fills the records. Attributes after construction: ``t`` ``(K,)``
    sample times s (since the reference's start; the ``lead`` first ones before it), ``n_samples``
    K, ``k`` samples done. ``samples``: K itself (a hold), instead of the reference's end +
    ``settle_time``.
    """

    def __init__(self, plant: MujocoPlant, ref: JointReference, settle_time: float, *,
                 teleport: bool = True, lead: int = 0, samples: int | None = None,
                 hold_effort: np.ndarray | None = None) -> None:
        self._plant = plant
        n, dt = plant.dof, plant.dt
        end = ref.duration + settle_time
        k_total = int(np.floor(end / dt + 1e-9)) + 1 + lead if samples is None else samples
        self.lead = lead
        self.t = (np.arange(k_total) - lead) * dt
        self.n_samples = k_total
        self.k = 0
        self._failed = False
        self.reference = ref
        self.q_r, self.qd_r, self._qdd_r = interpolate_reference(
            ref.t, ref.positions, ref.velocities, ref.accelerations, self.t)
        if ref.effort is not None and plant.interface == "effort":
            self.tau_ff = interpolate_effort(ref.t, ref.effort, self.t)
        else:
            self.tau_ff = np.zeros((k_total, n))
        self._nq, self._nqd, self._ntau = plant.noise.draw(plant._rng, k_total, n)
        self.tau_noise = self._ntau
        self.joint_names = plant.joint_names
        self.settle_time = settle_time
        self.abort_reason: str | None = None
        self.q_m = np.empty((k_total, n))
        self.qd_m = np.empty((k_total, n))
        self.tau_cmd = np.empty((k_total, n))
        self.tau_applied = np.empty((k_total, n))
        if teleport:
            plant.reset(ref.positions[0])
        else:
            self._from_measured_state(ref, hold_effort)
        if plant.drive_model is not None:  # the position servo's own model feed-forward
            self.tau_ff = plant.drive_model.inverse_dynamics(self.q_r, self.qd_r, self._qdd_r)

    def _from_measured_state(self, ref: JointReference, hold_effort: np.ndarray | None) -> None:
        """The JTC's segment before the first point: from the measured state at the first
        sample (time ``t[0]``) to the first point at its time, cubic Hermite in positions and
        velocities (the measured state has no acceleration)."""
        t0, t1 = float(self.t[0]), float(ref.t[0])
        before = self.t < t1 - 1e-12
        if t0 >= t1 - 1e-12 or not before.any():
            return
        d = self._plant._data
        q0 = np.asarray(d.qpos) + self._nq[0]
        v0 = np.asarray(d.qvel) + self._nqd[0]
        p1 = ref.positions[0]
        v1 = np.zeros_like(p1) if ref.velocities is None else ref.velocities[0]
        q, qd, qdd = interpolate_reference(np.array([t0, t1]), np.array([q0, p1]),
                                           np.array([v0, v1]), None, self.t[before])
        self.q_r[before], self.qd_r[before], self._qdd_r[before] = q, qd, qdd
        self.tau_ff[before] = 0.0 if hold_effort is None or self._plant.interface != "effort" \
            else np.asarray(hold_effort, float)

    @property
    def done(self) -> bool:
        return self.k >= self.n_samples

    def advance(self, max_steps: int | None = None) -> range:
        """Run up to ``max_steps`` controller steps (all remaining if None); new sample indices.

        The steps go in chunks of :data:`CHUNK`: each step computes the measured state, the
        control law (:func:`robot_sim.controller.control_law`) and the joint load with Python
        floats (numpy's per-call cost on 6-vectors would be most of a step; only the protective
        stop's check, when on, uses numpy), and the chunk's records (measured state, commanded
        and applied torque) are then written at once; the values are the ones a per-step numpy
        loop gives (``test_plant_options.py``). A diverged state raises :class:`PlantError`
        naming the span of the call it happened in."""
        plant = self._plant
        if plant._active is not self:
            raise PlantError("another reference was started on this plant since this one")
        if self._failed:
            raise PlantError("this execution diverged; start the reference again")
        if max_steps is not None and int(max_steps) < 0:
            raise PlantError(f"max_steps must be >= 0, got {max_steps}")
        k0 = self.k
        k1 = self.n_samples if max_steps is None else min(self.n_samples, k0 + int(max_steps))
        qpos, qvel = plant._data.qpos, plant._data.qvel
        k, diverged = k0, False
        try:
            while k < min(k1, self.n_samples):  # a protective stop shortens n_samples
                k = self._chunk(k, min(k1, self.n_samples, k + CHUNK))
        except _DivergedError:
            diverged = True
        k1 = min(k1, self.n_samples)
        if k1 > k0 and (diverged or not (np.isfinite(qpos).all() and np.isfinite(qvel).all())):
            self._failed = True
            raise PlantError(f"simulation diverged (NaN/huge acceleration) between t = "
                             f"{self.t[k0]:.3f} s and {self.t[k1 - 1]:.3f} s")
        self.k = k1
        return range(k0, k1)

    def _chunk(self, k0: int, k1: int) -> int:
        """Steps ``k0`` to ``k1 - 1``; returns where to go on: ``k1``, or, at a protective stop
        at step k, ``k`` before step k runs (the reference from k on is then the hold, and
        :attr:`n_samples` the stop's end)."""
        plant = self._plant
        m, d = plant._model, plant._data
        qpos, qvel, qfrc = d.qpos, d.qvel, d.qfrc_applied
        stop = plant.max_following_error if self.abort_reason is None else 0.0
        load, law = plant.load_at, plant.law
        gravity = plant.gravity if plant.gravity_compensation else None
        rows = zip(self._nq[k0:k1].tolist(), self._nqd[k0:k1].tolist(),
                   self.q_r[k0:k1].tolist(), self.qd_r[k0:k1].tolist(),
                   self.tau_ff[k0:k1].tolist())
        step, as_list = mujoco.mj_step, np.ndarray.tolist
        # per step, appended flat: the true state before it (rad, rad/s), commanded and applied
        # torque (N m); flat lists go to numpy several times faster than lists of rows
        records: tuple[list[float], ...] = ([], [], [], [])
        q_rec, qd_rec, cmd_rec, tau_rec = records
        for k, (nq, nqd, q_r, qd_r, tau_ff) in enumerate(rows, start=k0):
            q, qd = as_list(qpos), as_list(qvel)
            if stop > 0.0:
                qm = np.add(qpos, self._nq[k])
                if np.abs(self.q_r[k] - qm).max() > stop:  # NaN: no stop (divergence follows)
                    self._record(k0, k, records)
                    self._protective_stop(k, qm)
                    return k
            if gravity is not None:  # the drive adds g at its measured position
                tau_ff = list(map(add, tau_ff, gravity(list(map(add, q, nq)))))
            cmd, tau = law(tau_ff, q_r, qd_r, map(add, q, nq), map(add, qd, nqd))
            q_rec.extend(q)
            qd_rec.extend(qd)
            cmd_rec.extend(cmd)
            tau_rec.extend(tau)
            if load is not None:
                try:
                    tau = [t - f for t, f in zip(tau, load(q, qd))]
                except ValueError:  # math.sin(inf): the state diverged
                    raise _DivergedError from None
            qfrc[:] = tau
            step(m, d)
        self._record(k0, k1, records)
        return k1

    def _record(self, k0: int, k1: int, records: tuple[list[float], ...]) -> None:
        """Write samples ``k0`` to ``k1 - 1`` from the steps' flat ``(q, qd, tau_cmd, tau)``
        lists (true state before the step, rad and rad/s; commanded torque before and applied
        torque after saturation, N m): the measured state is the true one plus the run's
        noise, added as the step did."""
        if k1 <= k0:
            return
        rows, shape = slice(k0, k1), (k1 - k0, self.q_m.shape[1])
        q, qd, cmd, tau = (np.fromiter(r, float, shape[0] * shape[1]).reshape(shape)
                           for r in records)
        self.tau_cmd[rows] = cmd
        self.tau_applied[rows] = tau
        np.add(q, self._nq[rows], out=self.q_m[rows])
        np.add(qd, self._nqd[rows], out=self.qd_m[rows])

    def _protective_stop(self, k: int, qm: np.ndarray) -> None:
        """Stop at sample ``k``: hold ``qm`` from here, end ``settle_time`` later (the new
        :attr:`n_samples`)."""
        err = np.abs(self.q_r[k] - qm)
        j = int(np.argmax(err))
        self.abort_reason = (
            f"protective stop at t = {self.t[k]:.3f} s: following error {err[j]:.4g} rad on "
            f"joint '{self._plant.joint_names[j]}' exceeds controller.max_following_error = "
            f"{self._plant.max_following_error:g} rad")
        end = min(self.n_samples, k + int(np.floor(self.settle_time / self._plant.dt + 1e-9)) + 1)
        self.q_r[k:] = qm
        self.qd_r[k:] = 0.0
        self.tau_ff[k:] = self.tau_ff[k]
        self.n_samples = end
        self.t = self.t[:end]

    @property
    def aborted(self) -> bool:
        """True once the protective stop ended this execution early."""
        return self.abort_reason is not None

    def step(self) -> PlantSample:
        """Run one controller step and return its sample."""
        if self.done:
            raise PlantError("the reference has been executed completely")
        k = self.advance(1).start
        return self.sample(k)

    def sample(self, k: int) -> PlantSample:
        """Sample ``k`` (must be done)."""
        if not 0 <= k < self.k:
            raise IndexError(f"sample {k} not simulated yet ({self.k} done)")
        lim = self._plant.limits.effort
        return PlantSample(
            t=float(self.t[k]),
            q_m=self.q_m[k].copy(),
            qd_m=self.qd_m[k].copy(),
            tau_m=self.tau_applied[k] + self._ntau[k],
            tau_cmd=self.tau_cmd[k].copy(),
            saturated=bool(saturated_rows(self.tau_cmd[k], lim)),
            q_ref=self.q_r[k].copy(),
        )

    def measured(self, k: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """What a robot's joint_states carry for done sample ``k``: ``(t s, q_m rad, qd_m rad/s,
        tau_m N m)`` as in :meth:`sample`, without its copies and saturation check (the
        streaming node's per-sample path)."""
        if not 0 <= k < self.k:
            raise IndexError(f"sample {k} not simulated yet ({self.k} done)")
        return float(self.t[k]), self.q_m[k], self.qd_m[k], self.tau_applied[k] + self._ntau[k]

    def result(self) -> MeasuredRun:
        """The measured run over the samples done so far (all of them once :attr:`done`) from
        the reference's start on (the ``lead`` samples before it left out)."""
        k, a = self.k, min(self.lead, self.k)
        return MeasuredRun(
            joint_names=self._plant.joint_names,
            t=self.t[a:k].copy(),
            q_m=self.q_m[a:k].copy(),
            qd_m=self.qd_m[a:k].copy(),
            tau_m=self.tau_applied[a:k] + self._ntau[a:k],
            tau_cmd=self.tau_cmd[a:k].copy(),
            saturated=saturated_rows(self.tau_cmd[a:k], self._plant.limits.effort),
            q_ref=self.q_r[a:k].copy(),
        )
