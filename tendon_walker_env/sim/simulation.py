"""One walker in simulation: its starting pose, its nominal controller and the stepping loop.

Everything that advances the walker goes through ``Simulation.step``: the environment (one
step per policy period, with the policy's residual), the nominal-controller rollouts of
``rollout.py`` (one step per control tick, zero residual) and the benchmarks.  So a metric
added to ``StepResult`` once is computed the same way everywhere, with either controller
backend.

One step is: the residual ``clip(action, -1, 1) * residual_per_action`` [actuator units]
(with ``gait_actions``, the action's last ``len(GAIT_ACTION_NAMES)`` elements are instead
``clip(., -1, 1) * GAIT_ACTION_LIMITS``, given to the controller's ``set_gait_command``
and held until the next step), then ``ticks_per_step`` control ticks, each followed by
``ControllerConfig.control_substeps`` physics steps with
``ctrl = clip(command + residual, ctrlrange)``; the actuators' work summed over every
physics step and every actuator (``energetics.positive_work_j`` and ``absolute_work_j`` of
the per-step powers: one motor cannot be paid by another's braking);
then the divergence check (a MuJoCo instability warning or a non-finite state) and, if the
state is sound, ``mj_subtreeVel`` for the COM samples.  With the compiled controller
(``native.NativeController``) the whole step is one compiled call that gives the same
state bit for bit; its work sums add in another order (one by one rather than numpy's
pairwise sums), so they agree to about 1e-15 relative, not bit for bit.  A diverged step's
work counts only its finite powers (both backends).

The step's energy flow: the positive work of each leg joint's actuators
(``model.actuator_joints``; the three add up to ``positive_work_j`` to rounding), their
negative work (the sum of ``max(-force x velocity, 0) x timestep``, a positive number: the
energy they absorbed; positive minus negative work over the three joints is
``net_work_j`` to rounding) and, for
each kind of string (``model.STRINGS``, both sides together), the increments of each
string's elastic energy (stored) and its decreases (returned, a positive number), the
energy (``model.string_energy_j`` of that string alone) sampled before the first physics
step and after every one; a non-finite change is skipped.  Over consecutive steps stored
minus returned is the change of the strings' energy.  Both backends add these one by one
in the same order (physics step, then actuator or string in model order), so they agree
bit for bit.  MuJoCo computes ``ten_length`` at the start of ``mj_step``, so a sample after
a physics step is the strings' energy before that step's integration, as
``StepResult.string_energy_j`` is.

A walker has fallen (``Simulation.healthy`` is False) when its hip joints drop below
``healthy_height_fraction`` leg lengths or its trunk pitch leaves ``healthy_pitch_range_rad``
(defaults ``config.HEALTHY_HEIGHT_FRACTION`` and ``config.HEALTHY_PITCH_RANGE_RAD``), or
its simulation diverged.

Not thread-safe: one ``Simulation`` must not be stepped from two threads at once (MuJoCo
crashes on a shared ``MjData`` with either backend).
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import mujoco
import numpy as np

from tendon_walker_env.analysis import energetics
from tendon_walker_env.config import (
    HEALTHY_HEIGHT_FRACTION,
    HEALTHY_PITCH_RANGE_RAD,
    ControllerConfig,
    GaitConfig,
    SensorConfig,
    WalkerConfig,
)
from tendon_walker_env.sim import model as walker_model
from tendon_walker_env.sim.controller import (
    LEG_JOINT_NAMES,
    NominalController,
    SpeedGovernor,
)
from tendon_walker_env.sim.gait import SWING_ANKLE_MAX_RAD
from tendon_walker_env.sim.model import INSTABILITY_WARNINGS
from tendon_walker_env.sim.native import NativeController, NativeUnavailableError, load_error
from tendon_walker_env.sim.protocols import Controller

_INSTABILITY_WARNINGS = np.array(INSTABILITY_WARNINGS)

GAIT_ACTION_NAMES = ("step_duration", "foot_placement", "trunk_lean")
"""The gait actions, in the order they follow the actuator residuals in an action."""
GAIT_ACTION_LIMITS = (0.3, 0.15, 0.1)
"""What a gait action of +-1 asks of the controller (``NominalController.set_gait_command``):
steps 30 % longer or shorter than the cadence law's [-], the swing thigh's touchdown angle
0.15 rad further forward or back (about +-0.14 L of step length) [rad], the trunk's target
pitch 0.1 rad further forward or back [rad]."""

INITIAL_ANGLE_NOISE_RAD = 0.02
"""Half-width of the uniform noise on each joint angle at ``noise_scale = 1`` [rad]."""
INITIAL_VELOCITY_NOISE = 0.05
"""Half-width of the uniform noise on each velocity at ``noise_scale = 1`` [sqrt(g L)]."""
INITIAL_SWING_THIGH_RAD = 0.15
"""World angle of the swing thigh ahead of vertical in the starting pose [rad]."""


class StepResult(NamedTuple):
    """What one ``Simulation.step`` measured (the compiled core's ``TW_RESULT``, same order).

    Work sums run over every physics step of the step and every actuator; root values are
    the floating base's coordinates; COM values are the trunk subtree's (the whole walker).
    ``com_z_m`` to ``x_velocity_mps`` are 0.0 when the step diverged.  The energy flow
    (``hip_positive_work_j`` on) is the module docstring's.
    """

    positive_work_j: float
    """Actuators' positive work, each actuator's positive power counted [J]."""
    absolute_work_j: float
    """Actuators' absolute work [J]."""
    net_work_j: float
    """Actuators' net work [J]."""
    cycle_completed: float
    """1.0 if a walking cycle completed during the step, else 0.0."""
    diverged: float
    """1.0 on an instability warning or a non-finite qpos / qvel, else 0.0."""
    x_before_m: float
    """Root x before the step [m]."""
    x_after_m: float
    """Root x after the step [m]."""
    root_z_m: float
    """Root z after [m] (the trunk's displacement from its body position)."""
    root_pitch_rad: float
    """Trunk pitch after [rad], forward positive."""
    com_z_m: float
    """COM height [m]."""
    com_vx_mps: float
    """COM forward velocity [m/s]."""
    com_vz_mps: float
    """COM vertical velocity [m/s]."""
    string_energy_j: float
    """Elastic energy stored in the strings [J]."""
    com_x_m: float
    """COM forward position [m]."""
    x_velocity_mps: float
    """Root x velocity [m/s]."""
    hip_positive_work_j: float
    """Positive work of the hip actuators (both sides) [J]."""
    knee_positive_work_j: float
    """Positive work of the knee actuators (both sides) [J]."""
    ankle_positive_work_j: float
    """Positive work of the ankle actuators (both sides) [J]."""
    hip_negative_work_j: float
    """Negative work of the hip actuators (both sides): the energy they absorbed, >= 0 [J]."""
    knee_negative_work_j: float
    """Negative work of the knee actuators (both sides), >= 0 [J]."""
    ankle_negative_work_j: float
    """Negative work of the ankle actuators (both sides), >= 0 [J]."""
    achilles_stored_j: float
    """Energy stored in the Achilles strings (both sides): their energy's increments [J]."""
    achilles_returned_j: float
    """Energy the Achilles strings returned: their energy's decreases, >= 0 [J]."""
    knee_spring_stored_j: float
    """Energy stored in the knee springs (both sides) [J]."""
    knee_spring_returned_j: float
    """Energy the knee springs returned, >= 0 [J]."""
    hip_spring_stored_j: float
    """Energy stored in the hip springs (both sides) [J]."""
    hip_spring_returned_j: float
    """Energy the hip springs returned, >= 0 [J]."""


def make_controller(
    model: mujoco.MjModel,
    walker_cfg: WalkerConfig,
    gait_cfg: GaitConfig | None = None,
    sensor_cfg: SensorConfig | None = None,
    controller_cfg: ControllerConfig | None = None,
) -> NativeController | NominalController:
    """The nominal controller in the implementation ``controller_cfg.backend`` asks for.

    ``"auto"``: the compiled one if it loads, else the Python reference with a
    ``RuntimeWarning``.  ``"native"`` raises ``NativeUnavailableError`` if it cannot load.
    """
    cfg = ControllerConfig() if controller_cfg is None else controller_cfg
    args = (model, walker_cfg, gait_cfg, sensor_cfg, cfg)
    if cfg.backend == "python":
        return NominalController(*args)
    error = load_error()
    if error is None:
        return NativeController(*args)
    if cfg.backend == "native":
        raise NativeUnavailableError(str(error)) from error
    warnings.warn(
        f"{error}; using the Python reference controller (the same walk; the env about 5x "
        "slower, bench/bench_env.py)",
        RuntimeWarning,
        stacklevel=2,
    )
    return NominalController(*args)


def initial_state(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    walker_cfg: WalkerConfig,
    gait_cfg: GaitConfig,
    rng: np.random.Generator | None = None,
    noise_scale: float = 0.0,
    speed_max_mps: float = 0.0,
) -> None:
    """Put ``data`` at mid-stance on the right foot, moving at ``gait_cfg.speed_mps``
    (resolved for this walker, see ``GaitConfig.resolved``), or at ``speed_max_mps`` if
    that is positive and lower (the controller's speed governor,
    ``controller.SpeedGovernor``).

    The right leg stands with the nominal stance-knee flexion and a flat foot under the
    hip; the left leg is in mid-swing.  With ``noise_scale`` > 0, every joint angle gets
    uniform noise of +- ``noise_scale`` x ``INITIAL_ANGLE_NOISE_RAD`` and every velocity +-
    ``noise_scale`` x ``INITIAL_VELOCITY_NOISE`` sqrt(g L) (in m/s for the root, rad/s x L
    for the joints), drawn from ``rng``.  Ends with ``mj_forward``.
    """
    leg = walker_cfg.leg_length_m
    g = -float(model.opt.gravity[2])
    gait_cfg = gait_cfg.resolved(leg, g)  # speeds left None follow the walker's size
    speed = SpeedGovernor(speed_max_mps)(gait_cfg.speed_mps)
    lean = gait_cfg.trunk_lean_rad
    knee = gait_cfg.stance_knee_flexion_rad
    thigh_m = walker_model.THIGH_LENGTH * leg
    shank_m = walker_model.SHANK_LENGTH * leg

    def qadr(name: str) -> int:
        return int(model.joint(name).qposadr[0])

    def dadr(name: str) -> int:
        return int(model.joint(name).dofadr[0])

    mujoco.mj_resetData(model, data)
    # Stance thigh rotated so that the ankle sits under the hip (d = 0).
    thigh_rot = -math.atan2(shank_m * math.sin(knee), thigh_m + shank_m * math.cos(knee))
    shank_rot = thigh_rot + knee
    hip_height = (
        thigh_m * math.cos(thigh_rot)
        + shank_m * math.cos(shank_rot)
        + walker_model.ANKLE_HEIGHT * leg
    )
    data.qpos[qadr("root_z")] = hip_height - walker_model.standing_height_m(walker_cfg) + 1e-4 * leg
    data.qpos[qadr("root_pitch")] = lean
    data.qpos[qadr("hip_right")] = lean - thigh_rot
    data.qpos[qadr("knee_right")] = knee
    data.qpos[qadr("ankle_right")] = shank_rot
    swing_knee = gait_cfg.swing_knee_flexion_rad
    swing_thigh = INITIAL_SWING_THIGH_RAD
    data.qpos[qadr("hip_left")] = lean + swing_thigh
    data.qpos[qadr("knee_left")] = swing_knee
    data.qpos[qadr("ankle_left")] = min(
        swing_knee - swing_thigh - gait_cfg.swing_foot_pitch_rad, SWING_ANKLE_MAX_RAD
    )
    # The stance leg rotates forward over its foot at about v / leg.
    omega = speed / (thigh_m + shank_m)
    data.qvel[dadr("root_x")] = speed
    data.qvel[dadr("hip_right")] = -omega
    data.qvel[dadr("ankle_right")] = omega
    data.qvel[dadr("hip_left")] = 2.0 * omega
    if noise_scale > 0.0:
        if rng is None:
            raise ValueError("initial_state needs an rng when noise_scale > 0")
        joints = walker_model.ROOT_JOINTS[2:] + LEG_JOINT_NAMES
        for name in joints:
            data.qpos[qadr(name)] += noise_scale * INITIAL_ANGLE_NOISE_RAD * rng.uniform(-1, 1)
        speed_unit = math.sqrt(g * leg)
        velocity_noise = noise_scale * INITIAL_VELOCITY_NOISE * speed_unit
        data.qvel[dadr("root_x")] += velocity_noise * rng.uniform(-1.0, 1.0)
        for name in joints:
            data.qvel[dadr(name)] += velocity_noise / leg * rng.uniform(-1, 1)
    mujoco.mj_forward(model, data)


class Simulation:
    """The walker's MuJoCo model and data, its nominal controller and the residual.

    Args:
        walker_cfg: The robot; the model is built from it.
        gait_cfg, sensor_cfg, controller_cfg: The controller's configs (defaults as in
            ``NominalController``); ``controller_cfg.backend`` picks the implementation
            (``make_controller``).
        ticks_per_step: Control ticks per ``step`` (>= 1): 1 for a per-tick record, the
            env's policy period in ticks for the env.
        residual_scale: Residual per unit of action, as a fraction of each actuator's limit
            ``max(|low|, |high|)`` of its ctrlrange [-]; 0 makes every action nominal.
        gait_actions: Whether an action carries the gait actions (``GAIT_ACTION_NAMES``)
            after the nu actuator residuals; default False.

    Attributes after construction: ``model``, ``data``, ``controller`` (a
    ``protocols.Controller``), ``gait_cfg`` (the controller's, every speed resolved),
    ``native`` (whether the compiled core steps), ``native_controller`` (the controller
    if it is the compiled one, else None: what only it has, ``step_env`` and its state
    buffer),
    ``dt_s`` (simulated time per step [s]), ``mass_kg``, ``gravity_mps2``,
    ``leg_length_m``, ``actuator_limit`` and ``residual_per_action`` [actuator units],
    ``gait_actions`` and ``action_size`` (nu, plus the gait actions with them).
    """

    def __init__(
        self,
        walker_cfg: WalkerConfig,
        gait_cfg: GaitConfig | None = None,
        sensor_cfg: SensorConfig | None = None,
        controller_cfg: ControllerConfig | None = None,
        *,
        ticks_per_step: int = 1,
        residual_scale: float = 0.0,
        gait_actions: bool = False,
    ) -> None:
        if isinstance(ticks_per_step, bool) or not isinstance(ticks_per_step, int):
            raise ValueError(f"ticks_per_step={ticks_per_step!r} is not an integer")
        if ticks_per_step < 1:
            raise ValueError(f"ticks_per_step={ticks_per_step} must be >= 1")
        self.walker_cfg = walker_cfg
        self.model = m = walker_model.build_model(walker_cfg)
        self.data = mujoco.MjData(m)
        controller = make_controller(m, walker_cfg, gait_cfg, sensor_cfg, controller_cfg)
        self.controller: Controller = controller
        self.gait_cfg = controller.gait_cfg
        self.native_controller = controller if isinstance(controller, NativeController) else None
        self.native = self.native_controller is not None
        self.ticks_per_step = ticks_per_step
        self.physics_substeps = self.controller.cfg.control_substeps
        self.timestep_s = float(m.opt.timestep)
        self.dt_s = ticks_per_step * self.physics_substeps * self.timestep_s
        self.mass_kg = float(mujoco.mj_getTotalmass(m))
        self.gravity_mps2 = -float(m.opt.gravity[2])
        self.leg_length_m = walker_cfg.leg_length_m
        self.trunk_body = m.body("trunk").id
        self._root_qpos = [int(m.joint(j).qposadr[0]) for j in walker_model.ROOT_JOINTS]
        self._root_x_dof = int(m.joint("root_x").dofadr[0])
        # root_z measures the trunk's displacement from its body position; hip height adds it.
        self.root_z_offset_m = float(m.body_pos[self.trunk_body, 2])
        self.string_ids = walker_model.string_ids(m)
        joints = walker_model.actuator_joints(m)
        self._joint_actuators = tuple(
            np.flatnonzero(joints == j) for j in range(len(walker_model.LEG_JOINTS))
        )
        kinds = np.array(walker_model.string_kinds())
        self._kind_strings = tuple(
            np.flatnonzero(kinds == k) for k in range(len(walker_model.STRINGS))
        )
        self.ctrl_low = m.actuator_ctrlrange[:, 0].copy()
        self.ctrl_high = m.actuator_ctrlrange[:, 1].copy()
        self.actuator_limit = np.maximum(np.abs(self.ctrl_low), np.abs(self.ctrl_high))
        self.residual_per_action = float(residual_scale) * self.actuator_limit
        self.gait_actions = bool(gait_actions)
        self.action_size = m.nu + (len(GAIT_ACTION_NAMES) if self.gait_actions else 0)
        self._gait_limits = np.array(GAIT_ACTION_LIMITS)
        if self.native_controller is not None:
            self.native_controller.set_residual_scale(self.residual_per_action)
            if tuple(self.native_controller.result_fields) != StepResult._fields:
                raise NativeUnavailableError(
                    f"the compiled core's step results {self.native_controller.result_fields} are "
                    f"not simulation.StepResult's {StepResult._fields}; rebuild the extension"
                )
        # Python backend: buffers of the inner loop, so that a step allocates little.
        self._ctrl = np.zeros(m.nu)
        self._power_w = np.zeros((ticks_per_step * self.physics_substeps, m.nu))
        self._data_ctrl = self.data.ctrl
        self._actuator_force = self.data.actuator_force
        self._actuator_velocity = self.data.actuator_velocity
        self._ten_length = self.data.ten_length
        self._string_index = walker_model.contiguous_index(self.string_ids)
        self._string_lengths = np.zeros(
            (ticks_per_step * self.physics_substeps + 1, self.string_ids.size)
        )

    # ----------------------------------------------------------------- episode
    def set_speed_profile(self, gait_cfg: GaitConfig) -> None:
        """Command the walks from the next :meth:`reset` with ``gait_cfg``'s target-speed
        profile (``NominalController.set_speed_profile``); ``gait_cfg`` follows it."""
        self.controller.set_speed_profile(gait_cfg)
        self.gait_cfg = self.controller.gait_cfg

    def reset(self, rng: np.random.Generator, noise_scale: float) -> None:
        """Starting pose (``initial_state``) with ``noise_scale``, the controller reset, and
        ``mj_subtreeVel`` (so the COM samples are current); all noise drawn from ``rng``."""
        cap = SpeedGovernor.of(self.controller.cfg, self.leg_length_m, self.gravity_mps2).cap_mps
        initial_state(self.model, self.data, self.walker_cfg, self.gait_cfg, rng, noise_scale, cap)
        self.controller.reset(self.data, rng)
        mujoco.mj_subtreeVel(self.model, self.data)

    def com_sample(self) -> tuple[float, float, float]:
        """The COM's height [m] and x, z velocity [m/s] now (valid after ``mj_subtreeVel``)."""
        com = self.data.subtree_com[self.trunk_body]
        velocity = self.data.subtree_linvel[self.trunk_body]
        return float(com[2]), float(velocity[0]), float(velocity[2])

    def com_x_m(self) -> float:
        """The COM's forward position now [m]."""
        return float(self.data.subtree_com[self.trunk_body, 0])

    def root_x_m(self) -> float:
        """The floating base's x coordinate now [m]."""
        return float(self.data.qpos[self._root_qpos[0]])

    def root_x_velocity_mps(self) -> float:
        """The floating base's x velocity now [m/s]."""
        return float(self.data.qvel[self._root_x_dof])

    def string_energy_j(self) -> float:
        """Elastic energy stored in the strings now [J]."""
        return walker_model.string_energy_j(self.model, self.data, self.string_ids)

    def healthy(
        self,
        result: StepResult,
        height_fraction: float = HEALTHY_HEIGHT_FRACTION,
        pitch_range_rad: tuple[float, float] = HEALTHY_PITCH_RANGE_RAD,
    ) -> bool:
        """Whether the walker stands after ``result``: hip joints at least
        ``height_fraction`` leg lengths high and trunk pitch within ``pitch_range_rad``."""
        if result.diverged:
            return False
        hip_m = result.root_z_m + self.root_z_offset_m
        low, high = pitch_range_rad
        return hip_m >= height_fraction * self.leg_length_m and (
            low <= result.root_pitch_rad <= high
        )

    # ----------------------------------------------------------------- step
    def step(self, action: np.ndarray) -> StepResult:
        """One step (see the module docstring) with ``action`` (length nu, any float dtype).

        With ``gait_actions`` the action has ``action_size`` elements: the residuals, then
        the gait actions (see the module docstring).

        Raises:
            ValueError: if ``action`` has a non-finite element (nothing is changed).
        """
        if self.gait_actions:
            action = self._apply_gait_actions(action)
        ctrl = self.native_controller
        if ctrl is not None:
            ctrl.action[:] = action
            return StepResult._make(
                ctrl.step_env(self.data, self.ticks_per_step, self.physics_substeps)
            )
        return self._step_python(np.asarray(action, dtype=np.float64))

    def _apply_gait_actions(self, action: np.ndarray) -> np.ndarray:
        """Give the controller the gait command of ``action``'s tail; return its residual
        part.  Checks the whole action first, so a bad one changes nothing."""
        action = _finite_action(action)
        nu = self.model.nu
        gait = np.minimum(np.maximum(action[nu:], -1.0), 1.0) * self._gait_limits
        self.controller.set_gait_command(*gait.tolist())
        return action[:nu]

    def _step_python(self, action: np.ndarray) -> StepResult:
        """``step`` with the Python reference controller: what the compiled core's
        ``tw_env_step`` does, written with the bindings."""
        _finite_action(action)
        residual = np.minimum(np.maximum(action, -1.0), 1.0) * self.residual_per_action
        m, d, ctrl = self.model, self.data, self.controller
        x_before_m = self.root_x_m()
        warnings_before = self._instability_warnings()
        power, buffer, low, high = self._power_w, self._ctrl, self.ctrl_low, self.ctrl_high
        ctrl_out, force, velocity = self._data_ctrl, self._actuator_force, self._actuator_velocity
        ten_length, strings, lengths = self._ten_length, self._string_index, self._string_lengths
        lengths[0] = ten_length[strings]
        cycle_done = False
        row = 0
        for _ in range(self.ticks_per_step):
            # clip(command + residual) with plain ufuncs: np.clip's dispatch costs more here.
            np.add(ctrl.update(d), residual, out=buffer)
            np.maximum(buffer, low, out=buffer)
            np.minimum(buffer, high, out=ctrl_out)
            for _ in range(self.physics_substeps):
                mujoco.mj_step(m, d)
                np.multiply(force, velocity, out=power[row])
                row += 1
                lengths[row] = ten_length[strings]
            cycle_done |= ctrl.cycle_completed
        diverged = self._instability_warnings() > warnings_before or not (
            np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
        )
        # A diverged step's work counts its finite powers only (as the compiled core does).
        finite_power = (
            power if np.isfinite(power).all() else np.where(np.isfinite(power), power, 0.0)
        )
        root = [float(d.qpos[i]) for i in self._root_qpos]
        after = [0.0] * 6
        if not diverged:
            mujoco.mj_subtreeVel(m, d)
            after = [
                *self.com_sample(),
                self.string_energy_j(),
                self.com_x_m(),
                self.root_x_velocity_mps(),
            ]
        return StepResult(
            energetics.positive_work_j(finite_power, self.timestep_s),
            energetics.absolute_work_j(finite_power, self.timestep_s),
            float(finite_power.sum()) * self.timestep_s,
            float(cycle_done),
            float(diverged),
            x_before_m,
            *root,
            *after,
            *self._energy_flow(finite_power, lengths),
        )

    def _energy_flow(self, power: np.ndarray, lengths: np.ndarray) -> list[float]:
        """The step's energy flow (the module docstring), from its finite actuator powers
        [W] (one row per physics step) and its strings' lengths [m] (a row before the first
        physics step, then one after each): ``StepResult``'s fields from
        ``hip_positive_work_j`` on, added as the compiled core adds them."""
        positive, negative = np.maximum(power, 0.0), np.maximum(-power, 0.0)
        flow = [_sum_in_order(positive[:, a]) * self.timestep_s for a in self._joint_actuators]
        flow += [_sum_in_order(negative[:, a]) * self.timestep_s for a in self._joint_actuators]
        m, ids = self.model, self.string_ids
        stretch = lengths - m.tendon_lengthspring[ids, 1]
        with np.errstate(invalid="ignore", over="ignore"):  # a diverged step's lengths
            energy = np.where(
                stretch > 0.0, 0.5 * (m.tendon_stiffness[ids] * stretch * stretch), 0.0
            )
            change = np.diff(energy, axis=0)
        if not np.isfinite(change).all():
            change[~np.isfinite(change)] = 0.0
        stored, returned = np.maximum(change, 0.0), np.maximum(-change, 0.0)
        for strings in self._kind_strings:
            flow += [_sum_in_order(stored[:, strings]), _sum_in_order(returned[:, strings])]
        return flow

    def _instability_warnings(self) -> int:
        """MuJoCo's count of bad qpos/qvel/qacc events (it resets the state when it sees one)."""
        return int(self.data.warning.number[_INSTABILITY_WARNINGS].sum())


def _sum_in_order(values: np.ndarray) -> float:
    """The sum of ``values`` one by one in row-major order, starting from 0.0, as the
    compiled core adds (``np.sum`` adds pairwise, in an order of its own)."""
    if values.size == 0:
        return 0.0
    return float(np.add.accumulate(values.ravel())[-1]) + 0.0  # + 0.0: a sum of -0.0 is 0.0


def _finite_action(action: np.ndarray) -> np.ndarray:
    """``action`` as float64; ``ValueError`` naming the non-finite elements' indices."""
    action = np.asarray(action, dtype=np.float64)
    if not np.isfinite(action).all():
        raise ValueError(
            f"action has non-finite elements at {np.flatnonzero(~np.isfinite(action))}"
        )
    return action
