"""What the robot's joint_states report, as opposed to what the plant did (pure, no ROS).

A real ``joint_state_broadcaster`` publishes below the controller rate, with jittered stamps and
occasional loss; its effort lags the applied torque and carries a scale error and a bias, and the
positions come from encoders of finite resolution. :class:`Sensing` holds these effects and
:class:`SensorStream` applies them to one execution of the plant, identically for the offline
loop (:meth:`SensorStream.run`) and the simulator node (:meth:`SensorStream.rows` on each batch
of new controller samples), so both see the same samples for the same seed.

Effects, applied to controller sample ``k`` (time ``t_k = k dt``):

- decimation: only samples ``k = 0, m, 2m, ...`` are published, ``m = round(rate_controller /
  joint_states_rate_hz)`` (0 = every sample);
- drop: each published sample is lost with probability ``drop_rate``;
- stamp jitter: the stamp is ``t_k + e``, ``e ~ N(0, stamp_jitter_std)`` clipped to +-0.4 of the
  publish period so that stamps stay in order (s), in whole nanoseconds as a message holds it
  (:mod:`robot_path.stamps`: the simulator adds them to the run's start in nanoseconds, so the
  learner gets these times back exactly);
- torque delay: the effort is the applied torque at ``t_k - torque_delay`` (the controller holds
  each torque for one period, so this is the torque applied in period ``floor(k - delay / dt)``;
  before the run start, the first one);
- torque scale error and bias: ``effort = (1 + scale) * tau + bias + noise`` per joint (N m);
- encoder resolution: positions rounded to multiples of ``encoder_resolution`` (rad), after the
  position noise; velocities are not quantized.

Random draws (drops, jitter) come from their own generator, seeded from the run seed, so the
measurement-noise sequence of a run does not change when sensing effects are switched on.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from robot_path.measured_run import MeasuredRun
from robot_path.stamps import from_ns, to_ns


class SensingError(ValueError):
    """A sensing setting is malformed."""


#: Second seed word of the sensing generator (the first is the run seed).
SENSING_STREAM = 0x5E45


@dataclass(frozen=True)
class Sensing:
    """Sensing effects of the joint_states (see the module docstring for each).

    Attributes:
        rate_hz: joint_states publish rate, Hz (0: the controller rate).
        stamp_jitter_std: stamp jitter standard deviation, s.
        drop_rate: fraction of joint_states lost, in [0, 1).
        torque_delay: lag of the measured effort behind the applied torque, s.
        torque_scale_error: relative scale error of the measured effort, one value or ``(n,)``.
        torque_bias: bias of the measured effort, N m, one value or ``(n,)``.
        encoder_resolution: position quantization step, rad (0: none).
    """

    rate_hz: float = 0.0
    stamp_jitter_std: float = 0.0
    drop_rate: float = 0.0
    torque_delay: float = 0.0
    torque_scale_error: np.ndarray = field(default_factory=lambda: np.zeros(1))
    torque_bias: np.ndarray = field(default_factory=lambda: np.zeros(1))
    encoder_resolution: float = 0.0

    def __post_init__(self) -> None:
        for key in ("rate_hz", "stamp_jitter_std", "torque_delay", "encoder_resolution"):
            v = float(getattr(self, key))
            if not (np.isfinite(v) and v >= 0):
                raise SensingError(f"sim.{_PARAM[key]} must be finite and >= 0, got {v}")
            object.__setattr__(self, key, v)
        drop = float(self.drop_rate)
        if not (0.0 <= drop < 1.0):
            raise SensingError(f"sim.drop_rate must be in [0, 1), got {drop}")
        object.__setattr__(self, "drop_rate", drop)
        for key in ("torque_scale_error", "torque_bias"):
            arr = np.atleast_1d(np.asarray(getattr(self, key), dtype=float)).ravel()
            if arr.size == 0:
                arr = np.zeros(1)
            if not np.isfinite(arr).all():
                raise SensingError(f"sim.{key} has non-finite values {arr.tolist()}")
            object.__setattr__(self, key, arr)
        if (self.torque_scale_error <= -1.0).any():
            raise SensingError(f"sim.torque_scale_error must be > -1, got "
                               f"{self.torque_scale_error.tolist()}")

    def decimation(self, dt: float) -> int:
        """Controller periods per published sample (``dt`` the controller period, s)."""
        if self.rate_hz == 0.0:
            return 1
        ratio = 1.0 / (self.rate_hz * dt)
        m = round(ratio)
        if m < 1 or abs(ratio - m) > 1e-6 * ratio:
            raise SensingError(f"sim.joint_states_rate_hz = {self.rate_hz:g} Hz must divide the "
                               f"controller rate {1.0 / dt:g} Hz (an integer number of periods)")
        return m

    def per_joint(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(scale, bias)`` as ``(n,)`` arrays."""
        out = []
        for key in ("torque_scale_error", "torque_bias"):
            arr = getattr(self, key)
            if arr.size == 1:
                arr = np.full(n, arr[0])
            elif arr.size != n:
                raise SensingError(f"sim.{key} has {arr.size} values, the robot has {n} joints")
            out.append(arr)
        return out[0], out[1]


_PARAM = {"rate_hz": "joint_states_rate_hz", "stamp_jitter_std": "stamp_jitter_std",
          "torque_delay": "torque_delay", "encoder_resolution": "encoder_resolution"}


class SensorStream:
    """The published samples of one execution (``n_samples`` controller samples of period
    ``dt`` s, ``n`` joints): which are published, with which stamps; ``seed`` the run seed;
    ``first``: the sample at the reference's start (the decimation keeps it)."""

    def __init__(self, sensing: Sensing, dt: float, n_samples: int, n: int, seed: int | None,
                 first: int = 0) -> None:
        self.sensing = sensing
        self.dt = float(dt)
        m = sensing.decimation(dt)
        ks = np.arange(first % m, n_samples, m)
        rng = np.random.default_rng([SENSING_STREAM] + ([] if seed is None else [int(seed)]))
        if sensing.drop_rate > 0:
            ks = ks[rng.random(ks.size) >= sensing.drop_rate]
        jitter = np.zeros(ks.size)
        if sensing.stamp_jitter_std > 0:
            bound = 0.4 * m * dt
            jitter = np.clip(rng.standard_normal(ks.size) * sensing.stamp_jitter_std,
                             -bound, bound)
        self._published = np.zeros(n_samples, dtype=bool)
        self._published[ks] = True
        self._jitter = np.zeros(n_samples)
        self._jitter[ks] = jitter
        self._scale, self._bias = sensing.per_joint(n)
        self._lag = sensing.torque_delay / self.dt

    def published(self, ks: range | np.ndarray) -> np.ndarray:
        """The published ones among the controller sample indices ``ks``."""
        ks = np.asarray(ks, dtype=int)
        return ks[self._published[ks]]

    def measure(self, ks: np.ndarray, t: np.ndarray, q_m: np.ndarray, qd_m: np.ndarray,
                tau_applied: np.ndarray, tau_noise: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(stamp s, position rad, velocity rad/s, effort N m)`` of samples ``ks`` (all
        published), from the execution's arrays (``t`` ``(K,)``, the others ``(K, n)``); the
        stamps are whole nanoseconds."""
        s = self.sensing
        stamps = from_ns(to_ns(t[ks] + self._jitter[ks]))
        q = q_m[ks]
        if s.encoder_resolution > 0:
            q = np.round(q / s.encoder_resolution) * s.encoder_resolution
        lagged = np.maximum(np.floor(ks - self._lag + 1e-9).astype(int), 0)
        tau = (1.0 + self._scale) * tau_applied[lagged] + self._bias + tau_noise[ks]
        return stamps, q, qd_m[ks].copy(), tau

    def rows(self, execution, ks: range) -> tuple[np.ndarray, ...]:
        """Published samples among the new indices ``ks`` of ``execution`` (a
        :class:`robot_sim.plant.Execution`), as :meth:`measure` returns them."""
        pub = self.published(ks)
        return self.measure(pub, execution.t, execution.q_m, execution.qd_m,
                            execution.tau_applied, execution.tau_noise)

    def run(self, execution) -> MeasuredRun:
        """The joint_states of the samples done so far of ``execution`` as a measured run
        (``t`` = stamps, s since the reference start)."""
        stamps, q, qd, tau = self.rows(execution, range(execution.k))
        return MeasuredRun(execution.joint_names, stamps, q, qd, tau)
