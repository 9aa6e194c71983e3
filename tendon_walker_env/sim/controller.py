"""Blocks (b) and (c) of the paper's Fig. 3: inverse-dynamics feedforward and tracking regulator.

``NominalController`` runs once per control tick (every ``control_substeps`` physics
steps; the command is held in between) and returns the actuator command:

1. **Measurement** (block d, ``sensors.MeasurementSystem``): joint and boom encoders,
   gyro, foot switches.
2. **Phase**: a step begins when the swing foot's switch closes, after it has opened, with
   the swing foot ahead of the stance foot and at least 40 % of the step's duration gone
   (heel strike switches stance; toe scuffs do not); two steps make one cycle.  Each
   touchdown sets the next step's duration ``step_duration_s`` from the speed it is
   planned for, ``v* + dv_step``, by the cadence law (``gait.NominalGait.step_duration_s``;
   the nominal swing time at the default ``cadence_exponent=0``); the references are
   timed by it.  A
   swing that is over (``SWING_RESTART_TAU``) with its foot still behind the stance foot
   or on the ground starts again from the measured pose, so the walk cannot stall in
   double support with the swing foot dragging behind.  With the capture step
   (``ControllerConfig.capture_step``) a foot behind the stance foot is a step too while the
   centre of mass moves backward faster than ``CAPTURE_BACKWARD_SPEED``, the capture point
   (below) is more than ``CAPTURE_BACKWARD_L`` behind the stance foot and the foot is inside
   the capture window (below): the walker steps backward.
3. **References** (block a, ``gait.NominalGait``): swing thigh (world angle), swing knee,
   swing foot pitch (world), stance knee, stance-ankle push-off.  The swing thigh's final
   angle is the nominal angle for the planned step speed ``v* + dv_step`` plus SIMBICON
   foot placement ``c_d d / L + c_v (v - v*) / sqrt(g L)`` (d: hip ahead of the stance
   ankle; v: measured forward speed), which is how the walker balances, minus
   ``c_a a* / g`` (a*: the target acceleration; ``placement_ca``, default 0).  With the
   capture step, the touchdown point this angle aims at, ``x_f = h tan(angle)`` ahead of the
   hip (h = 0.95 L, the step geometry's hip height), is held in the window
   ``[x_c - capture_behind_l L, x_c + capture_ahead_l L]`` around the instantaneous capture
   point of the measured motion, ``x_c = x_com + v_com sqrt(h / g)`` ahead of the hip (the
   whole walker's centre of mass and its forward velocity, from the internal model at the
   measured state: where a linear inverted pendulum of that height would come to rest over
   its foot), and within ``CAPTURE_REACH_L`` of the hip: a shove forward lengthens the step,
   a shove backward shortens it or puts the foot behind.  Inside the window the angle is the
   gait's own.
4. **Speed**: the target acceleration plus a proportional term on the speed error (v_mean:
   the boom's x rate averaged over about a swing) plus a once-per-step integral of the
   step-speed error (the boom's x travel over the step) is the acceleration demanded of
   the stance foot's centre of pressure (below); the trunk leans with the same error; and
   a second once-per-step integral ``dv_step`` lengthens the planned steps when the walker
   is too slow and (down to ``-step_speed_min_fraction v*``, default 0) shortens them when
   it is too fast.
5. **Feedforward** (block b): ``mj_inverse`` on the controller's internal model (the same
   robot with its constraints, contacts and joint limits, disabled) at the measured state,
   with the reference joint accelerations and the demanded forward acceleration of the
   trunk.  The floating base is unactuated: its vertical generalised force is put on the
   stance foot at the centre of pressure, as a ground force pointing at the centre of
   mass (an inverted pendulum; its horizontal part limited by friction), and
   ``-J_joints^T f`` is added to the joint torques, so the stance leg gets the torques that
   let the ground carry the body.  The centre of pressure sits under the ankle, shifted
   along the sole by ``-a h / g`` (a: the demanded acceleration, h: COM height) within the
   heel-toe support, which is the walker's direct horizontal-force actuator (the paper's
   contact torque of eq. 7).  The base's pitch residual is left to the trunk regulator.
   With the pre-emptive push-off on (``ControllerConfig.pre_push_accel_g`` > 0, off by
   default), while the swing foot is lifted, past ``PRE_PUSH_MIN_TAU`` of the step, and its
   heel is predicted to strike within ``pre_push_lead_ts sqrt(L/g)``, the trunk is asked
   to accelerate upwards by ``pre_push_accel_g g`` and the centre of pressure sits at
   ``pre_push_cop`` of the support (the toe bound at 1), so the stance leg pushes the body
   up and forward into the next step.  With the brake guard (``ControllerConfig.brake_guard``,
   off by default) the demanded acceleration is at least the target's own while the
   measured speed is below the target: the speed feedback, on a lagging step-long mean,
   does not brake a walker that is already slow.  With the speed governor
   (``ControllerConfig.speed_max_froude``, off by default) a target speed above
   sqrt(Fr g L) is walked at that speed with no target acceleration.
6. **Regulator** (block c): PD on the tracking error of every leg joint, gains in units of
   m g L (so they scale with the walker).  The stance hip does not track a joint angle: it
   holds the trunk pitch, ``tau_stance_hip = tau_trunk - tau_swing_hip`` (SIMBICON).
7. **Actuators**: joint torques are clipped to the torque limits and mapped onto the
   actuators: hip motors directly; in proximal actuation each knee and ankle torque goes to
   the one cable of its antagonistic pair that pulls the right way (tension = |tau| / r,
   the other cable 0); in direct actuation to the joint motor.

The returned command is already clipped to the model's ``actuator_ctrlrange``; adding a zero
residual and clipping again gives the same command.

This module is the reference implementation.  ``native.NativeController`` runs the same
per-tick code compiled (``_native.c``) and is what ``simulation.make_controller`` (so the
env, the rollouts and the benchmarks) uses by default; ``tests/test_native.py`` holds the
two equal bit for bit, so a change to the per-tick code here must be made there too.  The
compiled core gets every constant from ``export_parameters`` and its state from
``export_state``: a new constant or state variable is added there and to ``_native.c``'s
X-macros (a mismatch is an error naming the field).

Exposed after each ``update`` (arrays are overwritten in place each tick; copy to keep):
``q_meas`` and ``qd_meas`` (leg joints, ``LEG_JOINT_NAMES`` order) [rad, rad/s],
``trunk_pitch_rad``, ``trunk_pitch_rate_radps``, ``forward_speed_mps`` (boom-x rate
estimate), ``q_ref``, ``qd_ref``, ``qdd_ref`` [rad, rad/s, rad/s^2], ``tracking_error_rad``
(``q_ref - q_meas``), ``tau_feedforward_nm``, ``tau_feedback_nm``, ``tau_command_nm`` (after
limits), ``command_feedforward`` (property: the feedforward alone mapped to actuators),
``phase`` in [0, 1) of the cycle, ``step_duration_s`` (this step's planned duration [s]),
``stance_side``, ``target_speed_mps``,
``target_accel_mps2``, ``accel_demand_mps2`` (asked of the centre of pressure),
``cop_offset_m`` (its shift ahead of the ankle along the sole), ``pre_push`` (whether the
last feedforward update had the pre-emptive push-off on), ``capture_point_m`` (the
instantaneous capture point ahead of the hip [m]), ``capture_foot_m`` (the touchdown point
the swing aims at, ahead of the hip, after the window [m]; both 0 without the capture step)
and ``capture_active`` (whether the capture window moved this tick's foot placement),
``speed_integral_mps2``, ``step_speed_mps`` (boom x travel / duration of the last step),
``step_speed_offset_mps``, ``swing_restarts``, ``step_count``, ``cycle_count``,
``step_completed`` and ``cycle_completed`` (True on the tick of the touchdown that ends a
step / a cycle), and the gait command ``gait_duration_fraction``, ``gait_placement_rad``,
``gait_lean_rad`` (``set_gait_command``: a step-duration factor ``1 + fraction`` at each
touchdown, an offset of the swing thigh's touchdown angle, an offset of the trunk's target
lean; 0 at reset).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from tendon_walker_env.config import (
    PROFILE_FIELDS,
    ControllerConfig,
    GaitConfig,
    SensorConfig,
    WalkerConfig,
)
from tendon_walker_env.sim import gait as nominal_gait
from tendon_walker_env.sim import model as walker_model
from tendon_walker_env.sim.gait import NominalGait, SpeedProfile
from tendon_walker_env.sim.model import LEG_JOINTS, SIDES, contiguous_index
from tendon_walker_env.sim.sensors import MeasurementSystem

LEG_JOINT_NAMES = tuple(f"{j}_{s}" for s in SIDES for j in LEG_JOINTS)
"""Order of every per-joint array of the controller."""
HIP, KNEE, ANKLE = 0, 1, 2
MAX_PUSH_OFF_RAD = 0.5
"""Largest push-off the speed regulator may ask for [rad]."""
TOUCHDOWN_MIN_TAU = 0.4
"""Fraction of the nominal swing time before a foot switch may end the step [-]."""
SWING_RESTART_TAU = 1.0
"""Fraction of the nominal swing time after which a swing that has not landed ahead of the
stance foot starts again from the measured pose (lift, swing forward) [-]."""
PRE_PUSH_MIN_TAU = 0.5
"""Fraction of the step's duration the swing clock must pass before the pre-emptive
push-off may start (``ControllerConfig.pre_push_accel_g``) [-]."""
CAPTURE_REACH_L = 0.6
"""Furthest the capture step puts the swing foot from the hip, ahead or behind [L]."""
CAPTURE_BACKWARD_SPEED = 0.1
"""How fast the centre of mass must move backward for a touchdown behind the stance foot to
end the step [sqrt(g L)] (0.27 m/s at 30 kg): a walker that a long step has stopped rocks
back more slowly and walks on from its stance foot."""
CAPTURE_BACKWARD_L = 0.1
"""How far behind the stance foot the capture point must be for a touchdown behind the
stance foot to end the step (a step backward) [L]: in an unperturbed walk it is never
more than 0.04 L behind (the default walk at 30 kg, 6 seeds of 16 s)."""
PHASE_FRACTION_MAX = 0.999
"""Largest fraction of a step the gait phase may show before the touchdown ends it [-]
(a late step holds its phase just short of the next step's instead of overrunning it)."""


STATE_OUTPUTS = (
    "time_s",
    "step_time_s",
    "step_duration_s",
    "swing_clock_s",
    "stance_side",
    "step_count",
    "cycle_count",
    "step_completed",
    "cycle_completed",
    "swing_restarts",
    "phase",
    "target_speed_mps",
    "target_accel_mps2",
    "accel_demand_mps2",
    "speed_integral_mps2",
    "step_speed_offset_mps",
    "step_speed_mps",
    "cop_offset_m",
    "pre_push",
    "capture_point_m",
    "capture_foot_m",
    "capture_active",
    "trunk_pitch_rad",
    "trunk_pitch_rate_radps",
    "forward_speed_mps",
    "mean_speed_mps",
    "trunk_lean_ref_rad",
    "push_off_ref_rad",
    "gait_duration_fraction",
    "gait_placement_rad",
    "gait_lean_rad",
    "q_meas",
    "qd_meas",
    "q_ref",
    "qd_ref",
    "qdd_ref",
    "tracking_error_rad",
    "tau_feedback_nm",
    "tau_feedforward_nm",
    "tau_command_nm",
    "command",
)
"""The controller's public state variables (attributes of the same name)."""
STATE_INTERNAL = (
    "swing_lifted",
    "ticks_since_feedforward",
    "step_start_x_m",
    "reach_m",
    "com_speed_mps",
    "touchdown_speed_mps",
    "touchdown_thigh_rad",
    "swing_start_rad",
    "swing_knee_start_rad",
    "stance_knee_start_rad",
)
"""Its internal state variables (attributes with a leading underscore)."""
PROFILE_STATE = (
    "ramp_start_speed_mps",
    "ramp_end_speed_mps",
    "ramp_accel_mps2",
    "hold_speed_mps",
    "segment",
    "hold_cycles_done",
    "accel_draws",
    "level_draws",
)
"""The speed profile's state variables (attributes of ``gait.SpeedProfile``) beside
``ramp_start_s``."""


def check_same_model(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Raise ``ValueError`` unless ``data`` was made from ``model``."""
    if data.model is not model:
        raise ValueError(
            "data belongs to another model than the controller's; pass an MjData made "
            "from the model the controller was built with"
        )


@dataclass(frozen=True)
class SpeedGovernor:
    """The speed governor: a target speed above ``cap_mps`` is walked at it
    (``NominalController.update``), and the walker starts at most at it
    (``simulation.initial_state``); ``cap_mps`` 0: no cap."""

    cap_mps: float

    @classmethod
    def of(cls, cfg: ControllerConfig, leg_length_m: float, gravity_mps2: float) -> SpeedGovernor:
        """The governor of ``cfg``: a cap of sqrt(``cfg.speed_max_froude`` g L) [m/s], none
        when that is None."""
        if cfg.speed_max_froude is None:
            return cls(0.0)
        return cls(math.sqrt(cfg.speed_max_froude * gravity_mps2 * leg_length_m))

    def __call__(self, speed_mps: float) -> float:
        """``speed_mps`` under the cap [m/s]."""
        cap_mps = self.cap_mps
        return cap_mps if 0.0 < cap_mps < speed_mps else speed_mps


class NominalController:
    """The paper's nominal controller (Fig. 3 a-d) for the planar tendon biped.

    Args:
        model: The walker, from ``model.build_model(walker_cfg)``.
        walker_cfg: The config the model was built from.
        gait_cfg: Speed profile and step shape; default ``GaitConfig()``.  Its ``None``
            speeds are derived for this walker: ``self.gait_cfg`` is the resolved copy.
        sensor_cfg: Measurement system; default ``SensorConfig()`` (non-ideal).
        controller_cfg: Gains and control period; default ``ControllerConfig()``.

    Raises:
        ValueError: if a target speed is not a walk for this leg length.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        walker_cfg: WalkerConfig,
        gait_cfg: GaitConfig | None = None,
        sensor_cfg: SensorConfig | None = None,
        controller_cfg: ControllerConfig | None = None,
    ) -> None:
        self.model = model
        self.walker_cfg = walker_cfg
        self.sensor_cfg = SensorConfig() if sensor_cfg is None else sensor_cfg
        self.cfg = ControllerConfig() if controller_cfg is None else controller_cfg
        self.gravity_mps2 = -float(model.opt.gravity[2])
        self.mass_kg = float(mujoco.mj_getTotalmass(model))
        self.leg_length_m = walker_cfg.leg_length_m
        self.gait_cfg = (GaitConfig() if gait_cfg is None else gait_cfg).resolved(
            self.leg_length_m, self.gravity_mps2
        )
        self.time_scale_s = math.sqrt(self.leg_length_m / self.gravity_mps2)
        self.control_period_s = self.cfg.control_substeps * float(model.opt.timestep)
        self.swing_time_s = self.cfg.swing_time_ts * self.time_scale_s
        self.gait = NominalGait(
            self.gait_cfg,
            self.leg_length_m,
            self.swing_time_s,
            self.cfg.cadence_exponent,
            self.gravity_mps2,
        )
        self.profile = SpeedProfile(self.gait_cfg)
        self.sensors = MeasurementSystem(
            model,
            self.sensor_cfg,
            self.control_period_s,
            self.cfg.control_substeps if self.cfg.delay_compensation else None,
        )
        self._index_model(model)
        self._set_gains()
        # The controller's internal dynamics model: the same robot without constraints.
        # Contact forces are what the stance-foot wrench stands for; joint-limit forces
        # would turn measurement noise near a limit into huge torques.
        # Its sensors are off: mj_inverse would compute them, and nothing reads them.
        self.id_model = copy.deepcopy(model)
        self.id_model.opt.disableflags |= int(
            mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_SENSOR
        )
        self.id_data = mujoco.MjData(self.id_model)
        self._jacp = np.zeros((3, model.nv))
        n = len(LEG_JOINT_NAMES)
        self.q_meas = np.zeros(n)
        self.qd_meas = np.zeros(n)
        # The per-joint outputs are views of a few buffers, each filled by one assignment
        # per tick: (q_ref, qd_ref, qdd_ref), (tracking error, feedback), (command torques,
        # actuator command).
        self._references_buffer = np.zeros(3 * n)
        self.q_ref, self.qd_ref, self.qdd_ref = self._references_buffer.reshape(3, n)
        self._feedback_buffer = np.zeros(2 * n)
        self.tracking_error_rad, self.tau_feedback_nm = self._feedback_buffer.reshape(2, n)
        self.tau_feedforward_nm = np.zeros(n)
        self._command_buffer = np.zeros(n + model.nu)
        self.tau_command_nm = self._command_buffer[:n]
        self.command = self._command_buffer[n:]
        self._point = np.zeros(3)
        self._sensor_leg_q = self.sensors.q[3:]  # views: the sensors overwrite in place
        self._sensor_leg_qd = self.sensors.qd[3:]
        self._reset_state()

    # ----------------------------------------------------------------- construction
    def _index_model(self, model: mujoco.MjModel) -> None:
        """The ids, addresses and limits of ``model`` that every tick reads."""
        self.root_dofs = np.array([model.joint(j).dofadr[0] for j in walker_model.ROOT_JOINTS])
        self.leg_dofs = np.array([model.joint(j).dofadr[0] for j in LEG_JOINT_NAMES])
        self.leg_qpos = np.array([model.joint(j).qposadr[0] for j in LEG_JOINT_NAMES])
        self.root_qpos = np.array([model.joint(j).qposadr[0] for j in walker_model.ROOT_JOINTS])
        self.foot_body = [model.body(f"foot_{s}").id for s in SIDES]
        self.trunk_body = model.body("trunk").id
        heel = model.geom("heel_left")
        self.sole_depth_m = float(heel.pos[2]) - float(heel.size[0])  # under the ankle, foot frame
        heel_m, toe_m = walker_model.foot_contact_offsets_m(self.walker_cfg)
        margin_m = self.cfg.cop_margin_per_l * self.leg_length_m
        self.cop_range_m = (heel_m + margin_m, toe_m - margin_m)
        self.heel_x_m = heel_m  # the heel contact's offset from the ankle along the foot
        self.measured_qpos = contiguous_index(np.concatenate([self.root_qpos, self.leg_qpos]))
        self.measured_dofs = contiguous_index(np.concatenate([self.root_dofs, self.leg_dofs]))
        self.root_x_dof, self.root_z_dof = int(self.root_dofs[0]), int(self.root_dofs[1])
        self.thigh_m = walker_model.THIGH_LENGTH * self.leg_length_m
        self.shank_m = walker_model.SHANK_LENGTH * self.leg_length_m
        self.torque_limit_nm = np.array(
            [self.walker_cfg.torque_limit_nm(j) for _ in SIDES for j in LEG_JOINTS]
        )
        self._torque_limits = self.torque_limit_nm.tolist()
        self._leg_dof_list = self.leg_dofs.tolist()
        self._qacc_zero = [0.0] * model.nv
        self._actuator_map(model)

    def _actuator_map(self, model: mujoco.MjModel) -> None:
        """For each leg joint: the actuator that pushes it positive and the one negative.

        Moments come from MuJoCo's (sparse) actuator_moment at the neutral pose; they are
        constant for joint motors and fixed-tendon cables.
        """
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        moment = np.zeros((model.nu, model.nv))
        mujoco.mju_sparse2dense(
            moment,
            data.actuator_moment,
            data.moment_rownnz,
            data.moment_rowadr,
            data.moment_colind,
        )
        self.ctrl_low = model.actuator_ctrlrange[:, 0].copy()
        self.ctrl_high = model.actuator_ctrlrange[:, 1].copy()
        n = len(LEG_JOINT_NAMES)
        self.positive_actuator = np.zeros(n, dtype=int)
        self.negative_actuator = np.zeros(n, dtype=int)
        self.positive_gain = np.zeros(n)  # joint torque per unit of control [N m / unit]
        self.negative_gain = np.zeros(n)
        for i, dof in enumerate(self.leg_dofs):
            column = moment[:, dof]
            for a in np.flatnonzero(np.abs(column) > 1e-12):
                if (self.ctrl_high[a] > 0 and column[a] > 0) or (
                    self.ctrl_low[a] < 0 and column[a] < 0
                ):
                    self.positive_actuator[i], self.positive_gain[i] = a, abs(column[a])
                if (self.ctrl_high[a] > 0 and column[a] < 0) or (
                    self.ctrl_low[a] < 0 and column[a] > 0
                ):
                    self.negative_actuator[i], self.negative_gain[i] = a, abs(column[a])
            if self.positive_gain[i] == 0 or self.negative_gain[i] == 0:
                raise ValueError(f"joint {LEG_JOINT_NAMES[i]} cannot be driven both ways")
        # Each sign of each joint torque goes to the actuator that produces it, divided by
        # its moment arm: (positive actuator, 1 / arm, negative actuator, 1 / arm) per joint.
        self._routes = [
            (
                int(self.positive_actuator[i]),
                float(1.0 / moment[self.positive_actuator[i], dof]),
                int(self.negative_actuator[i]),
                float(1.0 / moment[self.negative_actuator[i], dof]),
            )
            for i, dof in enumerate(self.leg_dofs)
        ]
        self._ctrl_range = list(zip(self.ctrl_low.tolist(), self.ctrl_high.tolist(), strict=True))

    def _set_gains(self) -> None:
        c = self.cfg
        mgl = self.mass_kg * self.gravity_mps2 * self.leg_length_m
        self.kp = np.tile([c.hip_kp, c.knee_kp, c.ankle_kp], len(SIDES)) * mgl
        self.kd = self.kp * c.joint_damping_ts * self.time_scale_s
        self.kp_stance_knee = c.stance_knee_kp * mgl
        self.kd_stance_knee = self.kp_stance_knee * c.joint_damping_ts * self.time_scale_s
        self.stance_ankle_kp = c.stance_ankle_kp * mgl
        self.stance_ankle_kd = self.stance_ankle_kp * c.joint_damping_ts * self.time_scale_s
        # Per stance side: every joint's (kp, kd), the stance knee's and ankle's their own.
        self._joint_gains = []
        for stance in range(len(SIDES)):
            kp, kd = self.kp.tolist(), self.kd.tolist()
            kp[3 * stance + KNEE], kd[3 * stance + KNEE] = self.kp_stance_knee, self.kd_stance_knee
            kp[3 * stance + ANKLE] = self.stance_ankle_kp
            kd[3 * stance + ANKLE] = self.stance_ankle_kd
            self._joint_gains.append((kp, kd))
        self.trunk_kp = c.trunk_kp * mgl
        self.trunk_kd = self.trunk_kp * c.trunk_damping_ts * self.time_scale_s
        self.placement_cd_per_m = c.placement_cd / self.leg_length_m
        speed_unit = math.sqrt(self.gravity_mps2 * self.leg_length_m)
        self.lean_per_mps = c.speed_lean_gain / speed_unit
        self.push_per_mps = c.speed_push_gain / speed_unit
        self._speed_alpha = self.control_period_s / (self.control_period_s + self.swing_time_s)
        self.cop_gain_per_s = c.cop_speed_gain / self.time_scale_s
        self.pre_push_accel_mps2 = c.pre_push_accel_g * self.gravity_mps2
        self.pre_push_lead_s = c.pre_push_lead_ts * self.time_scale_s
        self.governor = SpeedGovernor.of(c, self.leg_length_m, self.gravity_mps2)
        self.governor_speed_mps = self.governor.cap_mps
        self.speed_ki_per_s = c.speed_ki / self.time_scale_s
        self.speed_integral_max_mps2 = c.speed_integral_max_g * self.gravity_mps2
        self.placement_ca_per_mps2 = c.placement_ca / self.gravity_mps2
        self.capture_hip_m = nominal_gait.TOUCHDOWN_LEG_FRACTION * self.leg_length_m
        self.capture_time_s = math.sqrt(self.capture_hip_m / self.gravity_mps2)
        self.capture_behind_m = c.capture_behind_l * self.leg_length_m
        self.capture_ahead_m = c.capture_ahead_l * self.leg_length_m
        self.capture_reach_m = CAPTURE_REACH_L * self.leg_length_m
        self.capture_backward_m = CAPTURE_BACKWARD_L * self.leg_length_m
        self.capture_backward_mps = CAPTURE_BACKWARD_SPEED * speed_unit
        self.placement_cv_per_mps = c.placement_cv / math.sqrt(
            self.gravity_mps2 * self.leg_length_m
        )

    # ----------------------------------------------------------------- export
    def export_parameters(self) -> dict[str, object]:
        """Every constant the per-tick code reads, by the compiled core's parameter names.

        Values are numbers or sequences of numbers (indices, gains, limits, the gait's and
        the controller's module constants); ``native.NativeController`` copies them into
        the compiled core, which checks that the names are exactly its parameters.
        """
        cfg, gait_cfg = self.cfg, self.gait_cfg
        routes = np.array(self._routes)
        kp_left, kd_left = self._joint_gains[0]
        kp_right, kd_right = self._joint_gains[1]
        return {
            **self.sensors.export_parameters(),
            "control_period_s": self.control_period_s,
            "swing_time_s": self.swing_time_s,
            "leg_length_m": self.gait.leg_length_m,
            "gravity_mps2": self.gravity_mps2,
            "thigh_m": self.thigh_m,
            "shank_m": self.shank_m,
            "speed_alpha": self._speed_alpha,
            "touchdown_min_tau": TOUCHDOWN_MIN_TAU,
            "swing_restart_tau": SWING_RESTART_TAU,
            "phase_fraction_max": PHASE_FRACTION_MAX,
            "steady_cycles": gait_cfg.steady_cycles,
            "profile_mode": nominal_gait.PROFILE_MODES.index(gait_cfg.speed_profile),
            "hold_cycles": gait_cfg.hold_cycles,
            "profile_draws": nominal_gait.PROFILE_DRAWS,
            "accel_mps2": gait_cfg.accel_mps2,
            "speed_max_mps": gait_cfg.speed_max_mps,
            "speed_min_mps": gait_cfg.speed_min_mps,
            "speed_ki_per_s": self.speed_ki_per_s,
            "speed_integral_max_mps2": self.speed_integral_max_mps2,
            "step_speed_ki": cfg.step_speed_ki,
            "step_speed_max_fraction": cfg.step_speed_max_fraction,
            "step_speed_min_fraction": cfg.step_speed_min_fraction,
            "cadence_exponent": cfg.cadence_exponent,
            "cadence_reference_speed_mps": self.gait.cadence_reference_speed_mps,
            "cadence_factor_range": nominal_gait.CADENCE_FACTOR_RANGE,
            "placement_cd_per_m": self.placement_cd_per_m,
            "placement_cv_per_mps": self.placement_cv_per_mps,
            "placement_ca_per_mps2": self.placement_ca_per_mps2,
            "swing_thigh_tau": nominal_gait.SWING_THIGH_TAU,
            "swing_knee_peak_tau": nominal_gait.SWING_KNEE_PEAK_TAU,
            "swing_knee_extended_tau": nominal_gait.SWING_KNEE_EXTENDED_TAU,
            "swing_knee_touchdown_rad": nominal_gait.SWING_KNEE_TOUCHDOWN_RAD,
            "swing_knee_flexion_rad": gait_cfg.swing_knee_flexion_rad,
            "touchdown_leg_fraction": nominal_gait.TOUCHDOWN_LEG_FRACTION,
            "swing_foot_pitch_rad": gait_cfg.swing_foot_pitch_rad,
            "swing_ankle_max_rad": nominal_gait.SWING_ANKLE_MAX_RAD,
            "stance_knee_settle_tau": nominal_gait.STANCE_KNEE_SETTLE_TAU,
            "stance_knee_flexion_rad": gait_cfg.stance_knee_flexion_rad,
            "push_off_start_tau": nominal_gait.PUSH_OFF_START_TAU,
            "trunk_lean_rad": gait_cfg.trunk_lean_rad,
            "lean_per_mps": self.lean_per_mps,
            "max_lean_rad": cfg.max_lean_rad,
            "push_off_rad": gait_cfg.push_off_rad,
            "push_per_mps": self.push_per_mps,
            "max_push_off_rad": MAX_PUSH_OFF_RAD,
            "cop_gain_per_s": self.cop_gain_per_s,
            "pre_push_accel_mps2": self.pre_push_accel_mps2,
            "pre_push_lead_s": self.pre_push_lead_s,
            "pre_push_cop": cfg.pre_push_cop,
            "brake_guard": cfg.brake_guard,
            "capture_step": cfg.capture_step,
            "capture_hip_m": self.capture_hip_m,
            "capture_time_s": self.capture_time_s,
            "capture_behind_m": self.capture_behind_m,
            "capture_ahead_m": self.capture_ahead_m,
            "capture_reach_m": self.capture_reach_m,
            "capture_backward_m": self.capture_backward_m,
            "capture_backward_mps": self.capture_backward_mps,
            "governor_speed_mps": self.governor_speed_mps,
            "pre_push_min_tau": PRE_PUSH_MIN_TAU,
            "heel_x_m": self.heel_x_m,
            "inverse_dynamics": cfg.inverse_dynamics,
            "feedforward_substeps": cfg.feedforward_substeps,
            "nv": self.model.nv,
            "nu": self.model.nu,
            "measured_qpos": np.concatenate([self.root_qpos, self.leg_qpos]),
            "measured_dofs": np.concatenate([self.root_dofs, self.leg_dofs]),
            "leg_dofs": self.leg_dofs,
            "root_x_dof": self.root_x_dof,
            "root_z_dof": self.root_z_dof,
            "foot_body": self.foot_body,
            "trunk_body": self.trunk_body,
            "sole_depth_m": self.sole_depth_m,
            "cop_range_m": self.cop_range_m,
            "friction": self.walker_cfg.friction,
            "torque_limit_nm": self._torque_limits,
            "kp": kp_left + kp_right,
            "kd": kd_left + kd_right,
            "trunk_kp": self.trunk_kp,
            "trunk_kd": self.trunk_kd,
            "push_actuator": routes[:, 0],
            "push_gain": routes[:, 1],
            "pull_actuator": routes[:, 2],
            "pull_gain": routes[:, 3],
            "ctrl_low": self.ctrl_low,
            "ctrl_high": self.ctrl_high,
        }

    def export_state(self) -> dict[str, np.ndarray]:
        """Every state variable of the per-tick code (copies, as float arrays), by the
        compiled core's state names: the outputs listed in the module docstring, the
        internal variables (``STATE_INTERNAL``) and the measurement system's outputs
        (``sensor_*``), and the speed profile's (``ramp_start_s``, NaN while no ramp runs, and
        ``PROFILE_STATE``).
        """
        state = {name: getattr(self, name) for name in STATE_OUTPUTS}
        state.update({name: getattr(self, "_" + name) for name in STATE_INTERNAL})
        profile = self.profile
        start = profile.ramp_start_s
        state["ramp_start_s"] = math.nan if start is None else start
        for name in PROFILE_STATE:
            state[name] = getattr(profile, name)
        sensors = self.sensors.export_state()
        state.update(
            {
                f"sensor_{name}": sensors[name]
                for name in (
                    "q",
                    "qd",
                    "q_estimate",
                    "qd_estimate",
                    "contact",
                    "head",
                    "predictor_head",
                )
            }
        )
        return {name: np.array(value, dtype=float).ravel() for name, value in state.items()}

    # ----------------------------------------------------------------- episode state
    def _reset_state(self) -> None:
        # Nothing of the previous walk may leak into the next (references, errors, commands).
        for array in (
            self.q_ref,
            self.qd_ref,
            self.qdd_ref,
            self.tracking_error_rad,
            self.tau_feedforward_nm,
            self.tau_feedback_nm,
            self.tau_command_nm,
            self.command,
        ):
            array[:] = 0.0
        self.time_s = 0.0
        self._ticks_since_feedforward = self.cfg.feedforward_substeps
        self.stance_side = 1
        start_mps = self.governor(self.gait_cfg.speed_mps)
        self.step_duration_s = self.gait.step_duration_s(start_mps)
        self.step_time_s = 0.5 * self.step_duration_s
        self.swing_clock_s = self.step_time_s
        self.swing_restarts = 0
        self.step_count = 0
        self.cycle_count = 0
        self.step_completed = False
        self.cycle_completed = False
        self._swing_lifted = False
        self.phase = 0.0
        self.target_speed_mps = start_mps
        self.target_accel_mps2 = 0.0
        self.accel_demand_mps2 = 0.0
        self.speed_integral_mps2 = 0.0
        self.step_speed_offset_mps = 0.0
        self.step_speed_mps = start_mps
        self._step_start_x_m = 0.0
        self.cop_offset_m = 0.0
        self.pre_push = False
        self.capture_point_m = 0.0
        self.capture_foot_m = 0.0
        self.capture_active = False
        self.trunk_pitch_rad = 0.0
        self.trunk_pitch_rate_radps = 0.0
        self.forward_speed_mps = 0.0
        self._reach_m = (0.0, 0.0)
        self._com_speed_mps = 0.0
        self._touchdown_speed_mps = math.nan  # the nominal touchdown angle's cache
        self._touchdown_thigh_rad = math.nan
        self.mean_speed_mps = start_mps
        self.trunk_lean_ref_rad = self.gait_cfg.trunk_lean_rad
        self.push_off_ref_rad = self.gait_cfg.push_off_rad
        self.gait_duration_fraction = 0.0
        self.gait_placement_rad = 0.0
        self.gait_lean_rad = 0.0
        self._swing_start_rad = 0.0
        self._swing_knee_start_rad = self.gait_cfg.stance_knee_flexion_rad
        self._stance_knee_start_rad = self.gait_cfg.stance_knee_flexion_rad
        self.profile.reset()

    def reset(self, data: mujoco.MjData, rng: np.random.Generator) -> None:
        """Start a walk from ``data`` (state set, ``mj_forward`` done); noise from ``rng``.

        The stance foot is the one whose switches are closed (the right one if both or
        neither are); the step timer starts at mid-swing, the state ``initial_state`` makes.
        """
        check_same_model(self.model, data)
        self._reset_state()
        self.profile.reset(rng)  # the random profile's draws, before any sensor noise
        self.sensors.reset(data, rng)
        contact = self.sensors.contact
        left, right = bool(contact[0] or contact[1]), bool(contact[2] or contact[3])
        self.stance_side = 0 if left and not right else 1
        self._read_measurement()
        swing = 1 - self.stance_side
        start = self._thigh_forward_rad(swing)
        end = self.gait.touchdown_thigh_angle_rad(self.target_speed_mps, self.step_duration_s)
        # Mid-swing: choose the start of the blend so that it passes the current angle now.
        self._swing_start_rad = 2.0 * start - end
        self._swing_knee_start_rad = self.gait_cfg.stance_knee_flexion_rad
        self._stance_knee_start_rad = self.q_meas[3 * self.stance_side + KNEE]
        # The walk starts mid-step: where the boom would have been at the step's start.
        self._step_start_x_m = float(self.sensors.q[0]) - self.step_time_s * self.gait_cfg.speed_mps
        self.command[:] = 0.0

    # ----------------------------------------------------------------- per tick
    # The per-tick code works on Python floats (lists from ``tolist``): on arrays of six
    # joints, numpy's per-call overhead costs more than the arithmetic.  Every expression
    # keeps the operation order of the recorded reference that tests/test_controller.py
    # replays, so results are bit-identical to it.
    def _read_measurement(self) -> None:
        s = self.sensors
        self.q_meas[:] = self._sensor_leg_q
        self.qd_meas[:] = self._sensor_leg_qd
        q, qd = s.q.tolist(), s.qd.tolist()
        self.trunk_pitch_rad = q[2]
        self.trunk_pitch_rate_radps = qd[2]
        self.forward_speed_mps = qd[0]
        # A step-long average: speed feedback acts on the gait, not on the sway within it.
        self.mean_speed_mps += self._speed_alpha * (self.forward_speed_mps - self.mean_speed_mps)

    def _thigh_forward_rad(self, side: int) -> float:
        """World angle of a thigh ahead of vertical [rad], from measured angles."""
        return float(self.q_meas[3 * side + HIP]) - self.trunk_pitch_rad

    def _leg_reach_m(self, q: list[float]) -> tuple[float, float]:
        """Per side: how far the hip is ahead of that leg's ankle [m], from angles ``q``."""
        pitch, sin, thigh_m, shank_m = self.trunk_pitch_rad, math.sin, self.thigh_m, self.shank_m
        left = pitch - q[HIP]  # the thighs' and shanks' world angles
        right = pitch - q[3 + HIP]
        left_shank = left + q[KNEE]
        right_shank = right + q[3 + KNEE]
        return (
            thigh_m * sin(left) + shank_m * sin(left_shank),
            thigh_m * sin(right) + shank_m * sin(right_shank),
        )

    def _advance_phase(self) -> None:
        period = self.control_period_s
        self.time_s += period
        self.step_time_s += period
        self.swing_clock_s += period
        self.step_completed = False
        self.cycle_completed = False
        swing = 1 - self.stance_side
        contact = self.sensors.contact.tolist()
        touching = contact[2 * swing] or contact[2 * swing + 1]
        self._swing_lifted = self._swing_lifted or not touching
        reach = self._reach_m = self._leg_reach_m(self.q_meas.tolist())
        ahead = -reach[swing] + reach[self.stance_side] > 0.0
        if self.cfg.capture_step:
            self._measure_capture_point()
            if not ahead:  # a step backward, when the body falls back past the stance foot
                ahead = self._steps_back(reach)
        if (
            touching
            and self._swing_lifted
            and ahead
            and self.step_time_s >= TOUCHDOWN_MIN_TAU * self.step_duration_s
        ):
            self._swing_lifted = False
            self._swing_start_rad = self._thigh_forward_rad(self.stance_side)
            self._swing_knee_start_rad = float(self.q_meas[3 * self.stance_side + KNEE])
            self._stance_knee_start_rad = float(self.q_meas[3 * swing + KNEE])
            self.stance_side = swing
            self._integrate_step_speed()
            self.step_duration_s = self.gait.step_duration_s(
                self.target_speed_mps + self.step_speed_offset_mps
            ) * (1.0 + self.gait_duration_fraction)
            self._touchdown_speed_mps = math.nan  # the touchdown angle follows the duration
            self.step_time_s = 0.0
            self.swing_clock_s = 0.0
            self.step_count += 1
            self.step_completed = True
            if self.step_count % 2 == 0:
                self.cycle_count += 1
                self.cycle_completed = True
                self.profile.cycle_completed(self.time_s, self.cycle_count)
        elif self.swing_clock_s >= SWING_RESTART_TAU * self.step_duration_s and (
            touching or not ahead
        ):
            # A swing foot left behind (or dragging) when the swing is over would stall the
            # walk in double support: lift it and swing it forward again.
            self._swing_lifted = False
            self._swing_start_rad = self._thigh_forward_rad(swing)
            self._swing_knee_start_rad = float(self.q_meas[3 * swing + KNEE])
            self.swing_clock_s = 0.0
            self.swing_restarts += 1
        half = min(self.step_time_s / self.step_duration_s, PHASE_FRACTION_MAX)
        self.phase = 0.5 * ((self.step_count % 2) + half)

    def _steps_back(self, reach: tuple[float, float]) -> bool:
        """Whether a swing foot behind the stance foot ends the step (a step backward): the
        centre of mass moves backward faster than ``CAPTURE_BACKWARD_SPEED``, the capture
        point is more than ``CAPTURE_BACKWARD_L`` behind the stance foot and the swing foot
        is inside the capture window (``reach``: the hip ahead of each ankle [m])."""
        capture_m = self.capture_point_m
        if (
            self._com_speed_mps >= -self.capture_backward_mps
            or reach[self.stance_side] + capture_m >= -self.capture_backward_m
        ):
            return False
        foot_m = -reach[1 - self.stance_side]  # the swing foot ahead of the hip
        return capture_m - self.capture_behind_m <= foot_m <= capture_m + self.capture_ahead_m

    def _measure_capture_point(self) -> None:
        """Set ``capture_point_m``: the instantaneous capture point of the measured state,
        ``x_com - x_hip + v_com sqrt(h / g)`` [m] ahead of the hip, with the whole walker's
        centre of mass and its forward velocity (its Jacobian times the measured velocities,
        summed in a fixed order) from the internal model at the measured state."""
        m, d = self.id_model, self.id_data
        s = self.sensors
        d.qpos[self.measured_qpos] = s.q
        d.qvel[self.measured_dofs] = s.qd
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jacp = self._jacp
        mujoco.mj_jacSubtreeCom(m, d, jacp, self.trunk_body)
        speed_mps = 0.0
        for j, v in zip(jacp[0].tolist(), d.qvel.tolist(), strict=True):
            speed_mps += j * v
        self._com_speed_mps = speed_mps
        offset_m = float(d.subtree_com[self.trunk_body, 0]) - float(s.q[0])
        self.capture_point_m = offset_m + speed_mps * self.capture_time_s

    def _integrate_step_speed(self) -> None:
        """Outer speed loop, once per step: integrate the step's mean-speed error."""
        x_m = float(self.sensors.q[0])
        self.step_speed_mps = (x_m - self._step_start_x_m) / max(self.step_time_s, 1e-9)
        self._step_start_x_m = x_m
        grown = self.speed_integral_mps2 + self.speed_ki_per_s * (
            self.target_speed_mps - self.step_speed_mps
        )
        bound = self.speed_integral_max_mps2
        self.speed_integral_mps2 = min(max(grown, -bound), bound)
        error = self.target_speed_mps - self.step_speed_mps
        grown = self.step_speed_offset_mps + self.cfg.step_speed_ki * error
        bound = self.cfg.step_speed_max_fraction * self.target_speed_mps
        low = -(self.cfg.step_speed_min_fraction * self.target_speed_mps)
        self.step_speed_offset_mps = min(max(grown, low), bound)

    def _references(self) -> tuple[list[float], list[float]]:
        """Fill ``q_ref``, ``qd_ref``, ``qdd_ref``; returns the first two as lists.

        Uses the leg reaches ``_advance_phase`` computed from this tick's measurement.
        """
        gait = self.gait
        duration = self.step_duration_s
        tau = self.step_time_s / duration
        swing_tau = self.swing_clock_s / duration
        stance = self.stance_side
        st, sw = 3 * stance, 3 * (1 - stance)
        pitch, pitch_rate = self.trunk_pitch_rad, self.trunk_pitch_rate_radps
        q, qd = self.q_meas.tolist(), self.qd_meas.tolist()
        q_ref, qd_ref, qdd_ref = [0.0] * 6, [0.0] * 6, [0.0] * 6

        step_speed = self.target_speed_mps + self.step_speed_offset_mps
        if step_speed != self._touchdown_speed_mps:  # it changes once per step or in a ramp
            self._touchdown_speed_mps = step_speed
            self._touchdown_thigh_rad = gait.touchdown_thigh_angle_rad(step_speed, duration)
        placement = (
            self._touchdown_thigh_rad
            + self.placement_cd_per_m * self._reach_m[stance]
            + self.placement_cv_per_mps * (self.forward_speed_mps - self.target_speed_mps)
            - self.placement_ca_per_mps2 * self.target_accel_mps2
            + self.gait_placement_rad
        )
        if self.cfg.capture_step:
            placement = self._capture_placement(placement)
        thigh, thigh_rate, thigh_acc = gait.swing_thigh(
            swing_tau, self._swing_start_rad, placement, duration
        )
        q_ref[sw + HIP] = thigh + pitch
        qd_ref[sw + HIP] = thigh_rate + pitch_rate
        qdd_ref[sw + HIP] = thigh_acc
        q_ref[sw + KNEE], qd_ref[sw + KNEE], qdd_ref[sw + KNEE] = gait.swing_knee(
            swing_tau, self._swing_knee_start_rad, duration
        )
        # The shanks' world rotations and rates.
        shank = pitch - q[sw + HIP] + q[sw + KNEE]
        shank_rate = pitch_rate - qd[sw + HIP] + qd[sw + KNEE]
        q_ref[sw + ANKLE], qd_ref[sw + ANKLE], qdd_ref[sw + ANKLE] = gait.swing_ankle(
            shank, shank_rate
        )

        # Stance hip: the angle that would put the trunk at its target pitch.
        speed_error = self.target_speed_mps - self.mean_speed_mps
        lean = self.gait_cfg.trunk_lean_rad + self.lean_per_mps * speed_error + self.gait_lean_rad
        bound = self.cfg.max_lean_rad
        lean = self.trunk_lean_ref_rad = min(max(lean, -bound), bound)
        demand = (
            self.target_accel_mps2 + self.cop_gain_per_s * speed_error + self.speed_integral_mps2
        )
        if self.cfg.brake_guard and self.forward_speed_mps < self.target_speed_mps:
            demand = max(demand, self.target_accel_mps2)  # no feedback braking when slow
        self.accel_demand_mps2 = demand
        push = self.gait_cfg.push_off_rad + self.push_per_mps * speed_error
        self.push_off_ref_rad = min(max(push, 0.0), MAX_PUSH_OFF_RAD)
        q_ref[st + HIP] = (q[st + HIP] - pitch) + lean
        qd_ref[st + HIP] = qd[st + HIP] - pitch_rate
        q_ref[st + KNEE], qd_ref[st + KNEE], qdd_ref[st + KNEE] = gait.stance_knee(
            tau, self._stance_knee_start_rad, duration
        )
        shank = pitch - q[st + HIP] + q[st + KNEE]
        shank_rate = pitch_rate - qd[st + HIP] + qd[st + KNEE]
        push, push_rate, push_acc = gait.push_off(tau, self.push_off_ref_rad, duration)
        q_ref[st + ANKLE] = shank - push  # flat foot, then plantar-flex to push off
        qd_ref[st + ANKLE] = shank_rate - push_rate
        qdd_ref[st + ANKLE] = -push_acc
        self._references_buffer[:] = q_ref + qd_ref + qdd_ref
        return q_ref, qd_ref

    def _capture_placement(self, placement: float) -> float:
        """The capture step: the swing thigh's touchdown angle [rad] for the gait's
        ``placement``, its foot held in the window around the capture point (module
        docstring, 3) from this tick's ``capture_point_m``; sets ``capture_active``."""
        hip_m = self.capture_hip_m
        capture_m = self.capture_point_m
        foot_m = hip_m * math.tan(placement)
        window_m = min(
            max(foot_m, capture_m - self.capture_behind_m), capture_m + self.capture_ahead_m
        )
        reach_m = self.capture_reach_m
        window_m = self.capture_foot_m = min(max(window_m, -reach_m), reach_m)
        self.capture_active = window_m != foot_m
        if self.capture_active:
            return math.atan2(window_m, hip_m)
        return placement

    def _feedforward(self) -> None:
        ff = self.tau_feedforward_nm
        if not self.cfg.inverse_dynamics:
            ff[:] = 0.0
            return
        m, d = self.id_model, self.id_data
        s = self.sensors
        d.qpos[self.measured_qpos] = s.q
        d.qvel[self.measured_dofs] = s.qd
        qacc = self._qacc_zero.copy()  # a list: the root at rest but for the demanded x
        qacc[self.root_x_dof] = self.accel_demand_mps2
        push = self.pre_push = self.pre_push_accel_mps2 > 0.0 and self._pre_push_active()
        if push:  # the stance leg pushes the body up just before the heel strikes
            qacc[self.root_z_dof] = self.pre_push_accel_mps2
        for dof, acc in zip(self._leg_dof_list, self.qdd_ref.tolist(), strict=True):
            qacc[dof] = acc
        d.qacc[:] = qacc
        mujoco.mj_inverse(m, d)
        # Unactuated base: the stance foot carries it.  The vertical force the base needs
        # acts at the centre of pressure, directed at the centre of mass (no moment about
        # it, as in an inverted pendulum; its horizontal part limited by friction).  The
        # centre of pressure sits under the ankle, shifted within the foot so that the
        # line of force gives the demanded extra horizontal acceleration (a = g d / h);
        # the base's pitch residual is left to the trunk regulator.
        frc = d.qfrc_inverse.tolist()
        body = self.foot_body[self.stance_side]
        pos, rot = d.xpos[body].tolist(), d.xmat[body].tolist()
        com = d.subtree_com[self.trunk_body].tolist()
        sole = self.sole_depth_m
        height_m = max(com[2] - pos[2] - sole * rot[8], 1e-6)
        low, high = self.cop_range_m
        if push:  # a fixed point of the support, towards the toe: the push's lever
            cop = low + self.cfg.pre_push_cop * (high - low)
        else:
            shift = -self.accel_demand_mps2 * height_m / self.gravity_mps2
            cop = min(max(shift, low), high)
        self.cop_offset_m = cop
        point = [
            pos[0] + sole * rot[2] + cop * rot[0],
            pos[1] + sole * rot[5] + cop * rot[3],
            pos[2] + sole * rot[8] + cop * rot[6],
        ]
        self._point[:] = point
        vertical_n = frc[self.root_z_dof]
        lean = (com[0] - point[0]) / max(com[2] - point[2], 1e-6)
        friction = self.walker_cfg.friction  # the ground cannot push harder sideways
        horizontal_n = vertical_n * min(max(lean, -friction), friction)
        jacp = self._jacp
        mujoco.mj_jac(m, d, jacp, None, self._point, body)
        jac_x, jac_z = jacp[0].tolist(), jacp[2].tolist()
        torques = []
        for dof, limit in zip(self._leg_dof_list, self._torque_limits, strict=True):
            tau = frc[dof] - jac_x[dof] * horizontal_n - jac_z[dof] * vertical_n
            torques.append(-limit if tau < -limit else limit if tau > limit else tau)
        ff[:] = torques

    def _pre_push_active(self) -> bool:
        """Whether the pre-emptive push-off is on: the swing foot lifted, its swing clock past
        ``PRE_PUSH_MIN_TAU`` of the step and its heel point predicted to touch the floor
        within ``pre_push_lead_s`` (height / downward speed; never while it is not coming
        down).  The heel point and its velocity are the internal model's at the measured
        state (its ``qpos`` and ``qvel`` already set), in scalar arithmetic in a fixed
        order, as the compiled core computes them."""
        if not self._swing_lifted or self.swing_clock_s < PRE_PUSH_MIN_TAU * self.step_duration_s:
            return False
        m, d = self.id_model, self.id_data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)  # the Jacobian's subtree centres of mass and motion axes
        body = self.foot_body[1 - self.stance_side]
        pos, rot = d.xpos[body].tolist(), d.xmat[body].tolist()
        heel, sole = self.heel_x_m, self.sole_depth_m
        point = [
            pos[0] + sole * rot[2] + heel * rot[0],
            pos[1] + sole * rot[5] + heel * rot[3],
            pos[2] + sole * rot[8] + heel * rot[6],
        ]
        self._point[:] = point
        jacp = self._jacp
        mujoco.mj_jac(m, d, jacp, None, self._point, body)
        vertical_mps = 0.0
        for j, v in zip(jacp[2].tolist(), d.qvel.tolist(), strict=True):
            vertical_mps += j * v
        if vertical_mps >= -1e-6:
            return False
        return point[2] / -vertical_mps < self.pre_push_lead_s

    def actuator_command(self, tau: list[float]) -> list[float]:
        """Joint torques [N m] (``LEG_JOINT_NAMES`` order) mapped onto actuator commands,
        clipped to ctrlrange (each torque's sign goes to the actuator that produces it)."""
        out = [0.0] * len(self._ctrl_range)
        for t, (push, push_gain, pull, pull_gain) in zip(tau, self._routes, strict=True):
            if t > 0.0:
                out[push] += t * push_gain
            elif t < 0.0:
                out[pull] += t * pull_gain
            elif t != t:  # NaN reaches both actuators of the joint
                out[push] = out[pull] = t
        return [
            low if u < low else high if u > high else u
            for u, (low, high) in zip(out, self._ctrl_range, strict=True)
        ]

    def _regulate(self, q_ref: list[float], qd_ref: list[float]) -> None:
        """Regulator (block c), torque limits and actuator mapping, in one pass.

        Fills ``tracking_error_rad``, ``tau_feedback_nm``, ``tau_command_nm`` (feedforward
        + feedback, clipped) and ``command``.  ``q_ref``, ``qd_ref``: this tick's references
        as ``_references`` returns them.
        """
        stance = self.stance_side
        st, sw = 3 * stance, 3 * (1 - stance)
        kp, kd = self._joint_gains[stance]  # the stance knee and ankle have their own
        q, qd = self.q_meas.tolist(), self.qd_meas.tolist()
        error = [r - m for r, m in zip(q_ref, q)]  # noqa: B905 (all of length 6)
        rate_error = [r - m for r, m in zip(qd_ref, qd)]  # noqa: B905
        fb = [p * e + d * de for p, e, d, de in zip(kp, error, kd, rate_error)]  # noqa: B905
        trunk = (
            self.trunk_kp * (self.trunk_lean_ref_rad - self.trunk_pitch_rad)
            - self.trunk_kd * self.trunk_pitch_rate_radps
        )
        # The hips' torques are the only ones on the trunk (hip axes are -y, so a hip torque
        # pitches the trunk forward): the stance hip supplies what the swing hip does not.
        fb[st + HIP] = trunk - fb[sw + HIP]
        self._feedback_buffer[:] = error + fb
        tau = []
        for f, b, limit in zip(
            self.tau_feedforward_nm.tolist(), fb, self._torque_limits, strict=True
        ):
            t = f + b
            tau.append(-limit if t < -limit else limit if t > limit else t)
        self._command_buffer[:] = tau + self.actuator_command(tau)

    def set_speed_profile(self, gait_cfg: GaitConfig) -> None:
        """Command the walks that start from the next ``reset`` with ``gait_cfg``'s target-
        speed profile (a command drawn per episode, ``tasks.command``).

        Only the profile's fields (``PROFILE_FIELDS``: the speeds, the acceleration, the
        profile and its cycle counts) may differ from the gait the controller was built
        with; the step's shape, the gains and the speed governor stay.  ``ValueError``
        names a field outside the profile that differs.
        """
        resolved = gait_cfg.resolved(self.leg_length_m, self.gravity_mps2)
        changed = [
            f.name
            for f in dataclasses.fields(resolved)
            if f.name not in PROFILE_FIELDS
            and getattr(resolved, f.name) != getattr(self.gait_cfg, f.name)
        ]
        if changed:
            raise ValueError(
                f"set_speed_profile: {', '.join(changed)} differ from the controller's gait; "
                f"only the profile's fields ({', '.join(PROFILE_FIELDS)}) may change"
            )
        self.gait_cfg = resolved
        self.gait = dataclasses.replace(self.gait, gait=resolved)
        self.profile = SpeedProfile(resolved)

    def set_gait_command(
        self, duration_fraction: float, placement_rad: float, lean_rad: float
    ) -> None:
        """Corrections of the gait on top of the nominal plan, held until set again.

        ``duration_fraction`` [-] lengthens (> 0) or shortens every step that starts from
        now by that fraction of the cadence law's duration (read at each touchdown);
        ``placement_rad`` moves the swing thigh's touchdown angle forward (a longer step);
        ``lean_rad`` adds to the trunk's target pitch (forward).  All zero (the reset
        state) is the nominal gait exactly.  The values are taken as given: bounds are the
        caller's (``simulation.GAIT_ACTION_LIMITS``).
        """
        self.gait_duration_fraction = float(duration_fraction)
        self.gait_placement_rad = float(placement_rad)
        self.gait_lean_rad = float(lean_rad)

    @property
    def command_feedforward(self) -> np.ndarray:
        """The feedforward torques alone mapped to actuator commands (a new array)."""
        return np.array(self.actuator_command(self.tau_feedforward_nm.tolist()))

    def update(self, data: mujoco.MjData) -> np.ndarray:
        """One control tick: measure ``data``, update phase and references, return the command.

        Returns the actuator command (length ``model.nu``, actuator units: N m for motors,
        N of tension for cables), already clipped to ``actuator_ctrlrange``.  The same
        array is reused every tick.
        """
        check_same_model(self.model, data)
        self.sensors.measure(data)
        self._read_measurement()
        self._advance_phase()
        target_mps, accel_mps2 = self.profile.target(self.time_s)
        governed_mps = self.governor(target_mps)
        if governed_mps != target_mps:  # capped: walked at the cap, no acceleration
            target_mps, accel_mps2 = governed_mps, 0.0
        self.target_speed_mps, self.target_accel_mps2 = target_mps, accel_mps2
        q_ref, qd_ref = self._references()
        if self._ticks_since_feedforward >= self.cfg.feedforward_substeps - 1:
            self._feedforward()
            self._ticks_since_feedforward = 0
        else:
            self._ticks_since_feedforward += 1
        self._regulate(q_ref, qd_ref)
        return self.command
