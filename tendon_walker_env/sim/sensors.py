"""Block (d): the measurement system, i.e. what the controller sees instead of the true state.

Readings come from the model's named MuJoCo sensors (``<joint>_pos`` joint and boom
encoders, ``trunk_gyro``, ``<heel|toe>_<side>_touch`` foot switches), sampled once per
control tick.  Non-ideal pipeline (``SensorConfig.ideal = False``), per tick:

1. encoders: reading = round((true + noise) / step) * step, with step 2 pi / counts for
   angles and 1 / counts for the boom's x and z; the gyro adds white noise; a foot switch
   closes when its touch force exceeds ``contact_threshold_n_per_kg * mass``;
2. latency: the controller gets the reading taken ``latency_ticks`` ticks earlier
   (``latency_s`` rounded to whole control periods; default one period); with
   ``latency_jitter_ticks`` J > 0, ``latency_ticks + j`` ticks earlier (at least 0), j
   drawn per tick uniform in [-J, J] from one more standard normal draw binned at its
   ``j / (2 J + 1)`` quantiles (``jitter_thresholds``);
3. velocities: backward difference of successive delayed encoder readings, through a
   first-order low-pass filter with cut-off ``velocity_filter_hz`` (default 0.2 x the
   control rate); the trunk pitch rate
   is the gyro's;
4. with a ``predictor.DelayPredictor`` (``ControllerConfig.delay_compensation``): the
   controller sees that delayed estimate carried forward to the present through its own
   model and the commands sent since; the estimator itself (2-3) runs on unchanged.

Ideal (``ideal = True``): true positions and velocities, no added delay.

Timing: the controller ticks right after ``mj_step``, and MuJoCo's ``sensordata`` (like
``xpos``) is computed at the start of the step it has just taken, so every sensor reading
is one physics timestep older than the state: the effective latency is ``latency_s`` plus
one timestep (2 ms at 30 kg), and with ideal sensors the positions are one timestep old
while the velocities (``qvel``) are current.  This is part of the model as tested and
benchmarked; changing it changes the walk.

At ``reset`` the
estimator's history is filled with the current reading and the filtered velocities start
at the true initial velocities (the launch state is known, as on a boom-mounted robot).
"""

from __future__ import annotations

import math
from statistics import NormalDist

import mujoco
import numpy as np

from tendon_walker_env.config import SensorConfig
from tendon_walker_env.sim.model import LEG_JOINTS, ROOT_JOINTS, SIDES, contiguous_index
from tendon_walker_env.sim.predictor import DelayPredictor

POSITION_JOINTS = ROOT_JOINTS + tuple(f"{j}_{s}" for s in SIDES for j in LEG_JOINTS)
"""Order of the measured coordinates: root x [m], z [m], pitch [rad], then leg joints [rad]."""
CONTACT_SWITCHES = tuple(f"{part}_{side}" for side in SIDES for part in ("heel", "toe"))
"""Order of the foot switches."""


def _sensor_adr(model: mujoco.MjModel, name: str) -> int:
    """Address in ``sensordata`` of the model's sensor ``name``."""
    try:
        return int(model.sensor(name).adr[0])
    except KeyError:
        raise ValueError(f"model has no sensor named {name!r}") from None


def _indices(index: slice | np.ndarray) -> np.ndarray:
    """The indices a ``model.contiguous_index`` result selects, as an array."""
    if isinstance(index, slice):
        return np.arange(index.start, index.stop)
    return np.asarray(index)


class MeasurementSystem:
    """Encoders, gyro and foot switches with quantisation, noise, latency and filtering.

    After ``measure`` the attributes below hold the controller's view (read-only by
    convention; they are overwritten in place every tick):

    * ``q`` (9,): measured coordinates in ``POSITION_JOINTS`` order [m or rad].
    * ``qd`` (9,): estimated velocities in the same order [m/s or rad/s]; entry 2 (pitch
      rate) is the gyro's.
    * ``contact`` (4,) bool: foot switches in ``CONTACT_SWITCHES`` order.

    Without a predictor ``q`` / ``qd`` are the delayed estimate; with one (``predict_substeps``
    given), its prediction of the present from that estimate.

    Args:
        model: The robot the sensors are on.
        cfg: The sensors.
        control_period_s: The control tick [s].
        predict_substeps: Physics steps per control tick, to compensate the latency with a
            ``predictor.DelayPredictor`` on ``model``; None (default): no compensation.

    Raises:
        ValueError: for a predictor with ideal sensors (there is no latency).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        cfg: SensorConfig,
        control_period_s: float,
        predict_substeps: int | None = None,
    ) -> None:
        self.cfg = cfg
        self.control_period_s = float(control_period_s)
        latency_s = cfg.resolved_latency_s(self.control_period_s)
        self.latency_ticks = 0 if cfg.ideal else round(latency_s / self.control_period_s)
        self.jitter_ticks = 0 if cfg.ideal else cfg.latency_jitter_ticks
        bins = 2 * self.jitter_ticks + 1  # the standard normal's quantiles between the bins
        self.jitter_thresholds = [NormalDist().inv_cdf(k / bins) for k in range(1, bins)]
        self.dof_adr = contiguous_index([model.joint(j).dofadr[0] for j in POSITION_JOINTS])
        self._qpos_adr = np.array([model.joint(j).qposadr[0] for j in POSITION_JOINTS])
        self.pos_adr = contiguous_index([_sensor_adr(model, f"{j}_pos") for j in POSITION_JOINTS])
        self.gyro_pitch_adr = _sensor_adr(model, "trunk_gyro") + 1  # site y axis = pitch axis
        self.touch_adr = contiguous_index(
            [_sensor_adr(model, f"{n}_touch") for n in CONTACT_SWITCHES]
        )
        self.contact_threshold_n = cfg.contact_threshold_n_per_kg * mujoco.mj_getTotalmass(model)
        n = len(POSITION_JOINTS)
        self.step = np.full(n, cfg.angle_step_rad)
        self.step[:2] = cfg.position_step_m
        self.noise_std = np.full(n, cfg.angle_noise_std_rad)
        self.noise_std[:2] = cfg.position_noise_std_m
        cutoff_hz = cfg.resolved_velocity_filter_hz(self.control_period_s)
        tau_filter_s = 1.0 / (2.0 * math.pi * cutoff_hz)
        self.filter_alpha = self.control_period_s / (self.control_period_s + tau_filter_s)
        depth = self.latency_ticks + self.jitter_ticks + 1
        self._pos_history = np.zeros((depth, n))
        self._gyro_history = [0.0] * depth
        self._contact_history = np.zeros((depth, len(CONTACT_SWITCHES)), dtype=bool)
        # Row views of the ring buffers and scratch space, so that a tick allocates nothing.
        self._pos_rows = list(self._pos_history)
        self._contact_rows = list(self._contact_history)
        # One tick's draws: the encoders', the gyro's, then (with jitter) the latency's.
        self.noise_per_tick = n + 1 + (1 if self.jitter_ticks else 0)
        self._noise = np.zeros(self.noise_per_tick)
        self._encoder_noise = self._noise[:n]
        self._rate = np.zeros(n)
        self._head = 0
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self.contact = np.zeros(len(CONTACT_SWITCHES), dtype=bool)
        self._q_estimate = np.zeros(n)  # the estimator's state: the delayed estimate
        self._qd_estimate = np.zeros(n)
        self._rng = np.random.default_rng(0)
        self.predictor: DelayPredictor | None = None
        if predict_substeps is not None:
            if cfg.ideal:
                raise ValueError(
                    "delay compensation is not allowed with ideal sensors: they have no latency "
                    "to compensate"
                )
            compensated_s = cfg.resolved_compensated_latency_s(self.control_period_s)
            self.predictor = DelayPredictor(
                model,
                round(compensated_s / self.control_period_s),
                predict_substeps,
                self._qpos_adr,
                _indices(self.dof_adr),
            )

    @property
    def rng(self) -> np.random.Generator:
        """The generator the noise is drawn from (the one ``reset`` was given)."""
        return self._rng

    def export_parameters(self) -> dict[str, object]:
        """The measurement system's constants, by the compiled core's parameter names."""
        return {
            "ideal": self.cfg.ideal,
            "depth": len(self._gyro_history),
            "latency_ticks": self.latency_ticks,
            "jitter_ticks": self.jitter_ticks,
            "jitter_thresholds": self.jitter_thresholds,
            "noise_per_tick": self.noise_per_tick,
            "pos_adr": _indices(self.pos_adr),
            "dof_adr": _indices(self.dof_adr),
            "qpos_adr": self._qpos_adr,
            "touch_adr": _indices(self.touch_adr),
            "gyro_pitch_adr": self.gyro_pitch_adr,
            "contact_threshold_n": self.contact_threshold_n,
            "encoder_step": self.step,
            "noise_std": self.noise_std,
            "gyro_noise_std_radps": self.cfg.gyro_noise_std_radps,
            "filter_alpha": self.filter_alpha,
            "predict": self.predictor is not None,
            "predict_substeps": 0 if self.predictor is None else self.predictor.substeps,
            "predict_depth": 0 if self.predictor is None else self.predictor.depth,
        }

    def export_state(self) -> dict[str, np.ndarray]:
        """The outputs (``q``, ``qd``, ``contact``), the estimator's delayed estimate
        (``q_estimate``, ``qd_estimate``), the ring buffers' head and the histories
        (``pos_history``, ``gyro_history``, ``contact_history``, and the predictor's
        ``command_history``, no columns without one, and its ``predictor_head``; one row per
        tick), as float arrays (copies)."""
        return {
            "q": self.q.astype(float),
            "qd": self.qd.copy(),
            "q_estimate": self._q_estimate.copy(),
            "qd_estimate": self._qd_estimate.copy(),
            "contact": self.contact.astype(float),
            "head": np.array([float(self._head)]),
            "predictor_head": np.array([0.0 if self.predictor is None else self.predictor.head]),
            "pos_history": self._pos_history.copy(),
            "gyro_history": np.array(self._gyro_history, dtype=float),
            "contact_history": self._contact_history.astype(float),
            "command_history": (
                np.zeros((1, 0)) if self.predictor is None else self.predictor.commands.copy()
            ),
        }

    def reset(self, data: mujoco.MjData, rng: np.random.Generator) -> None:
        """Start a new walk from ``data`` (after ``mj_forward``); noise drawn from ``rng``."""
        self._rng = rng
        self._head = 0
        if self.cfg.ideal:
            self.q[:] = data.sensordata[self.pos_adr]
            np.greater(data.sensordata[self.touch_adr], self.contact_threshold_n, out=self.contact)
        else:
            gyro = self._sample(data, 0)
            self._pos_history[:] = self._pos_rows[0]
            self._gyro_history[:] = [gyro] * len(self._gyro_history)
            self._contact_history[:] = self._contact_rows[0]
            self.q[:] = self._pos_rows[0]
            self.contact[:] = self._contact_rows[0]
        self.qd[:] = data.qvel[self.dof_adr]
        self._q_estimate[:] = self.q
        self._qd_estimate[:] = self.qd
        if self.predictor is not None:
            self.predictor.reset(data)

    def _sample(self, data: mujoco.MjData, row: int) -> float:
        """Non-ideal readings of ``data`` into history row ``row``; returns the gyro's.

        Draws the encoders' noise, then the gyro's (then, with jitter, the latency's), from
        the rng (in that order).
        """
        sensordata = data.sensordata
        noise = self._rng.standard_normal(out=self._noise)
        reading = self._pos_rows[row]
        np.multiply(self.noise_std, self._encoder_noise, out=reading)
        np.add(sensordata[self.pos_adr], reading, out=reading)
        # Quantise: round((true + noise) / step) * step.
        np.divide(reading, self.step, out=reading)
        np.rint(reading, out=reading)
        np.multiply(reading, self.step, out=reading)
        np.greater(
            sensordata[self.touch_adr], self.contact_threshold_n, out=self._contact_rows[row]
        )
        return float(sensordata[self.gyro_pitch_adr]) + self.cfg.gyro_noise_std_radps * float(
            noise[len(self.step)]
        )

    def measure(self, data: mujoco.MjData) -> None:
        """Sample the sensors of ``data`` once (one control tick) and update the estimates."""
        if self.cfg.ideal:
            sensordata = data.sensordata
            self.q[:] = sensordata[self.pos_adr]
            self.qd[:] = data.qvel[self.dof_adr]
            np.greater(sensordata[self.touch_adr], self.contact_threshold_n, out=self.contact)
            return
        depth = len(self._gyro_history)
        head = self._head + 1
        if head == depth:
            head = 0
        self._head = head
        self._gyro_history[head] = self._sample(data, head)
        age = self.latency_ticks
        if self.jitter_ticks:  # this tick's latency: its last draw, binned
            draw = float(self._noise[-1])
            age -= self.jitter_ticks
            for threshold in self.jitter_thresholds:
                if draw > threshold:
                    age += 1
            if age < 0:
                age = 0
        oldest = head - age  # the reading taken age ticks ago
        if oldest < 0:
            oldest += depth
        delayed, rate = self._pos_rows[oldest], self._rate
        q, qd = self._q_estimate, self._qd_estimate
        # Backward difference of the delayed readings (q still holds the previous one),
        # low-passed: qd += alpha (rate - qd).
        np.subtract(delayed, q, out=rate)
        np.divide(rate, self.control_period_s, out=rate)
        np.subtract(rate, qd, out=rate)
        np.multiply(rate, self.filter_alpha, out=rate)
        np.add(qd, rate, out=qd)
        q[:] = delayed
        qd[2] = self._gyro_history[oldest]
        self.q[:] = q
        self.qd[:] = qd
        self.contact[:] = self._contact_rows[oldest]
        if self.predictor is not None:
            self.predictor.predict(data, self.q, self.qd)
