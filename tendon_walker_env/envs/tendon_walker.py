"""``TendonWalker-v0``: a residual policy on top of the paper's nominal controller."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import gymnasium
import numpy as np
from gymnasium import spaces, utils

from tendon_walker_env import MAX_EPISODE_STEPS
from tendon_walker_env._validate import check_choice
from tendon_walker_env.analysis import scaling
from tendon_walker_env.config import RENDER_MODES, EnvConfig, settings_record
from tendon_walker_env.config.env import apply_overrides, env_arguments_table
from tendon_walker_env.envs.rendering import make_renderer
from tendon_walker_env.envs.signature import keyword_signature
from tendon_walker_env.sim import model as walker_model
from tendon_walker_env.sim.protocols import Controller
from tendon_walker_env.sim.sensors import CONTACT_SWITCHES
from tendon_walker_env.sim.simulation import (
    GAIT_ACTION_NAMES,
    Simulation,
    StepResult,
)
from tendon_walker_env.tasks.command import Command
from tendon_walker_env.tasks.observation import Observer, observation_bounds, observation_structure
from tendon_walker_env.tasks.perturbations import MODEL_FIELDS, Active, Target, perturbation
from tendon_walker_env.tasks.reward import WalkReward
from tendon_walker_env.tasks.reward_terms import term_table
from tendon_walker_env.tasks.termination import Termination

if TYPE_CHECKING:
    from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

_NEEDS_RESET = (
    "TendonWalker-v0: call reset() before step(): the env is new, was copied or unpickled "
    "(copies start a fresh episode), or its simulation diverged"
)
DEFAULT_PHYSICS_STEPS_PER_ENV_STEP = 10
"""Default policy period in physics steps: 20 ms at 30 kg, scaled with sqrt(L/g) by the timestep."""
LEG_JOINT_NAMES = tuple(f"{j}_{s}" for s in walker_model.SIDES for j in walker_model.LEG_JOINTS)
"""The six leg joints, left then right."""
ENERGY_FLOW_INFO = {
    **{
        f"{joint}_{sign}_work": f"{joint}_{sign}_work_j"
        for sign in ("positive", "negative")
        for joint in walker_model.LEG_JOINTS
    },
    **{
        f"{string.name}_{flow}_work": f"{string.name}_{flow}_j"
        for string in walker_model.STRINGS
        for flow in ("stored", "returned")
    },
}
"""The energy flow's ``info`` keys (episode sums [J]) and the ``StepResult`` field each sums."""

_ENERGY_FLOW_INDEX = tuple(
    (key, StepResult._fields.index(field)) for key, field in ENERGY_FLOW_INFO.items()
)


def _rms(values: np.ndarray) -> float:
    return math.sqrt(float(np.dot(values, values)) / values.size)


class TendonWalkerEnv(gymnasium.Env, utils.EzPickle):
    """## Description

    A planar (boom-mounted) biped whose legs carry elastic strings (Achilles, knee and hip
    springs) walks under the paper's nominal controller (Fig. 3: nominal joint-angle
    generator, inverse-dynamics feedforward, tracking-error regulator, measurement system).
    The agent only *corrects* it: each action is a residual added to the nominal actuator
    command.  The target forward speed follows the profile of ``speed_mps``, ``accel_mps2``,
    ``speed_min_mps``, ``speed_max_mps``, ``steady_cycles``, ``speed_profile`` and
    ``hold_cycles`` (speeds left None follow the mass by dynamic similarity):
    ``steady_cycles`` walking cycles at ``speed_mps``, then a ramp at ``accel_mps2``
    to the bound it points at; then, with ``speed_profile="alternating"`` (the default),
    ramps back and forth between ``speed_min_mps`` and ``speed_max_mps`` at
    ``abs(accel_mps2)`` for the rest of the episode, each next ramp starting at the
    ``hold_cycles``-th cycle completion after a bound was reached (the paper's
    "interchanged accelerations and decelerations"; at ``accel_mps2=0.7``, 30 kg and the
    default bounds 0.5-1.0 m/s, 55 % of the episode's cycles and 53 % of its time are on
    ramps, 5 seeds under a zero action, ``eval/speed_tracking.py``, where the nominal
    controller alone falls in none); with
    ``"random"`` the same, each ramp's magnitude uniform in [0.25, 1] x
    ``abs(accel_mps2)``, drawn at reset from the episode's seed; with ``"levels"`` ramps at
    such magnitudes between speeds drawn among ``speed_levels`` levels evenly over the
    bounds, ``hold_cycles`` cycles at each (the Fig. 5 task, the shipped hyperparameter
    file ``fig5``: levels 0.1 m/s apart that include the panels' 0.6-0.9 m/s, so that holds start cycles
    at a panel's speed); with ``"single"`` the first bound is held to the end.
    ``accel_mps2=0`` (the default) walks at ``speed_mps`` throughout.
    The reward trades tracking of the nominal gait and of the target speed against the cost
    of transport (eq. 5) and rewards the energy recovery ratio (eqs. 1-4) of every cycle.

    ## Action Space

    ``Box(-1, 1, (n,), float32)`` with one element per actuator (``n = 10`` for
    ``actuation="proximal"``, ``6`` for ``"direct"``; names in ``env.unwrapped.actuator_names``).
    Element ``i`` adds ``action[i] * residual_scale * limit_i`` to the nominal command, where
    ``limit_i = max(|low_i|, |high_i|)`` of the actuator's ``ctrlrange`` (N m for motors, N of
    tension for cables; ``residual_scale * limit_i`` is ``env.unwrapped.residual_per_action``);
    the sum is clipped to ``ctrlrange``, so a cable never pushes.  The residual is held for
    the whole control period; the nominal controller itself ticks every
    ``ControllerConfig.control_substeps`` physics steps within it.  Actions outside [-1, 1]
    are clipped to it; an action of the wrong shape or with a non-finite element raises
    ``ValueError``.  A zero action gives exactly the nominal controller's walk.

    | index | actuator (proximal)        | unit | MJCF name                 |
    |-------|----------------------------|------|---------------------------|
    | 0-1   | hip motors, left / right   | N m  | hip_{left,right}_motor    |
    | 2-5   | knee cables (flexor, extensor) per side | N | knee_{side}_{flexor,extensor} |
    | 6-9   | ankle cables (dorsi-, plantarflexor) per side | N | ankle_{side}_{dorsiflexor,plantarflexor} |

    With ``gait_actions=True`` three gait actions follow the residuals (``Box(-1, 1, (n + 3,))``;
    names ``simulation.GAIT_ACTION_NAMES``, limits ``GAIT_ACTION_LIMITS``), the
    trajectory-generator modulation of Iscen et al. (2018): the policy changes when a step
    ends and where the foot lands, which a joint residual cannot.  Each is clipped to [-1, 1],
    scaled by its limit and held for the control period; all zero gives exactly the walk
    without them.

    | index | gait action    | +-1 asks for                                            | unit |
    |-------|----------------|---------------------------------------------------------|------|
    | n     | step_duration  | every step that starts (at a touchdown) 30 % longer / shorter than the cadence law's | - |
    | n + 1 | foot_placement | swing thigh's touchdown angle 0.15 rad further forward / back (a longer / shorter step) | rad |
    | n + 2 | trunk_lean     | trunk's target pitch 0.1 rad further forward / back       | rad |

    ## Observation Space

    ``Box(low, high, (37 + n,), float64)``, the bounds physical (angles within +-pi, rates
    within +-100 rad/s, speed within +-5 sqrt(g L), hip height in [0, 2 L], the command
    normalised to [-1, 1]; the observation is clipped to them): what the robot's own
    sensors and the controller know, through the measurement system (encoder quantisation, noise, latency, estimated
    velocities), never the true state.  ``env.unwrapped.observation_structure`` gives each
    block's slice.  At reset, the reference, error and command blocks are those of the
    controller before its first tick (zeros).

    | index        | observation                                      | unit    | MJCF name / source |
    |--------------|--------------------------------------------------|---------|--------------------|
    | 0-5          | leg joint angles (measured)                      | rad     | hip_left, knee_left, ankle_left, hip_right, knee_right, ankle_right (``*_pos`` sensors) |
    | 6-11         | leg joint velocities (estimated)                 | rad/s   | same joints |
    | 12           | trunk pitch (measured)                           | rad     | root_pitch |
    | 13           | trunk pitch rate (gyro)                          | rad/s   | trunk_gyro |
    | 14           | forward speed (estimated)                        | m/s     | root_x |
    | 15           | hip height (boom encoder)                        | m       | root_z |
    | 16-17        | gait phase sin, cos (2 pi phase of the cycle)    | -       | controller |
    | 18           | stance side (-1 left, +1 right)                  | -       | controller |
    | 19           | target forward speed                             | m/s     | controller |
    | 20           | target forward acceleration                      | m/s^2   | controller |
    | 21-26        | joint reference angles ``q_ref``                 | rad     | controller |
    | 27-32        | tracking errors ``q_ref - q``                    | rad     | controller |
    | 33-36        | foot switches heel/toe left, heel/toe right      | 0 or 1  | {heel,toe}_{side}_touch |
    | 37-(36+n)    | nominal command / actuator limit                 | -       | controller, per actuator |

    (The total is ``37 + n``; ``observation_structure`` is the authority and a test checks
    this table against it.)

    ## Rewards

    ``reward = reward_tracking + reward_speed + reward_cost_of_transport + reward_recovery +
    reward_alive``, each in ``info`` under that name.  Every term is a reward in
    [0, its weight], so every step the walker stays up is worth more than ending the episode
    (a fall never pays).  The efficiency terms are earned only by walking the task: both
    are multiplied by a gate that closes when the walker does not keep up with the
    commanded speed profile, so no term can be raised by walking slower than the target,
    standing or shuffling.  With e the speed error averaged over about one step (below) and
    sigma = ``speed_reward_scale`` sqrt(g L) (0.27 m/s at 30 kg):

    - ``reward_tracking = tracking_reward_weight * exp(-(rms(q_ref - q) / tracking_reward_scale)^2)``
      at the end of the step (the controller's measured joint tracking error);
    - ``reward_speed = speed_reward_weight / (1 + (e / sigma)^2)``: half the weight at
      e = sigma, and a long tail (0.23 of it at 0.5 m/s, 0.07 at 1 m/s), so a walker far
      from the target is still pulled back to it;
    - ``reward_cost_of_transport = cost_of_transport_reward_weight * g * exp(-c /
      cost_of_transport_reward_scale)`` with the gate g = exp(-(e / sigma)^2) and c = W / (m g
      max(d, f d*)) the step's cost of transport (eq. 5) over the distance walked: W the
      actuators' positive work in the step (or, with ``cost_of_transport_window_s`` = tau
      > 0, its moving average with time constant tau), d and d* the moving averages (time
      constant ``speed_window_s``) of the distance walked and of the target speed's travel
      per step, f = ``COST_OF_TRANSPORT_FLOOR`` (0.25: a stander's cost is finite and its
      gate is shut).  The work is the step's own so that each step's effort is paid for in
      that step; the distance is averaged because a pendulum walk's speed swings within
      every step;
    - ``reward_recovery = recovery_reward_weight * g_cycle * clip(min(RR, RR_C), 0, 1)`` on
      every step, RR and RR_C the generalised (eqs. 1-4) and Cavagna recovery ratios of
      ``energetics`` over the last completed walking cycle (two steps, touchdown to
      touchdown; the COM sampled once per env step) and g_cycle the gate of that cycle's
      mean speed error (distance over duration minus the mean target speed); the smaller
      of the two forms, so that neither can be inflated while the other collapses (a walk
      at 0.58 and 0.18 scores 0.18, below the nominal's 0.48 and 0.32 at 0.32); 0 until the
      first complete cycle (the partial cycle that the episode starts in is not credited);
    - ``reward_alive = alive_reward_weight``.

    The terms are those registered in ``tasks.reward_terms`` (the five above are built in;
    a registered term is summed after them, ``info["reward_<name>"]``, weight and scale
    ``<name>_reward_weight`` and ``<name>_reward_scale``).

    e is the moving average, time constant ``speed_window_s`` (2 sqrt(L/g), 0.55 s at
    30 kg, by default), of the step's speed (root displacement over ``dt``) minus the
    target speed: it follows the ramps but not the speed's swing within each step, which
    every pendulum walk has; the averages start from the first step's values.  All terms
    are 0 on a step that ends fallen (with ``terminate_when_unhealthy=False`` a fallen
    walker earns nothing).

    Exchange rates at the default weights (all 1), per step: on the task (g = 1) a unit of
    recovery ratio is worth as much as lowering the cost of transport from c by ``s
    exp(c / s)`` (s = ``cost_of_transport_reward_scale``, default 1): 1.5 units at c = 0.4, 2.5 at
    c = 0.9 (the nominal controller's).  An averaged speed error of sigma costs half the
    speed term and 63 % of both efficiency terms; 2 sigma (0.54 m/s at 30 kg) costs 80 %
    and 98 %.  The nominal controller at ``accel_mps2=0.7`` earns per step about 0.74 for
    tracking, 0.72 for speed, 0.29 x the CoT weight and 0.24 x the recovery weight
    (``nominal_speed_factor`` below tests this order: the nominal commanded at 0.5x or
    0.75x the task's speeds earns less, commanded 1.2x, nearer the target, more).

    Raw metrics in ``info`` (``None`` where there is no value yet, so that infos compare
    equal across identical runs): ``recovery_ratio`` and ``recovery_ratio_cavagna`` (last
    completed cycle, ``None`` before the first), ``cost_of_transport`` (episode so far,
    positive work, ``None`` until the walker has moved forward), ``tracking_rms`` [rad],
    ``x_position`` [m] (the root joint's x), ``x_velocity`` [m/s] (as Gymnasium's MuJoCo v5
    envs define it: the root's displacement over the step divided by ``dt``; at reset, the
    root joint's velocity), ``root_x_velocity`` [m/s] (the root joint's velocity at the end
    of the step, which the speed-error metric reads), ``target_velocity`` [m/s],
    ``target_accel`` [m/s^2], ``string_elastic_energy`` [J], ``com_height`` [m],
    ``com_x_velocity`` and ``com_z_velocity`` [m/s] (the true COM after the step: the
    samples the recovery ratios are computed from, one per env step, the cycle's boundary
    sample shared by the two cycles it separates), ``actuator_positive_work`` and
    ``actuator_absolute_work`` [J] (episode), ``hip_positive_work``, ``knee_positive_work``
    and ``ankle_positive_work`` [J] (episode: ``actuator_positive_work`` of the actuators
    that move that joint, both sides together; the three add up to it),
    ``hip_negative_work``, ``knee_negative_work`` and ``ankle_negative_work`` [J] (episode:
    the work those actuators absorbed, the sum of max(-force x velocity, 0) x timestep over
    every physics step, >= 0; positive minus negative work over the three joints is the
    actuators' net work), ``achilles_stored_work``, ``achilles_returned_work``,
    ``knee_spring_stored_work``, ``knee_spring_returned_work``, ``hip_spring_stored_work``
    and ``hip_spring_returned_work`` [J] (episode: the increments and the decreases of those strings' elastic energy, both
    sides together, each string sampled after every physics step; stored minus returned is
    the change of their energy over the episode's steps), ``cycle_count``, ``step_count`` (walking
    steps), ``speed_error_windowed`` [m/s] (e above), ``efficiency_gate`` [-] (g above),
    ``foot_contact`` (True when a heel or toe touch sensor of either foot reads a force
    after the step; False in flight), ``diverged``.  ``target_velocity`` and
    ``target_accel`` are the task's (the controller's command over
    ``nominal_speed_factor``).

    Energetic quantities use the simulation's true COM and actuator powers (the reward is a
    training signal computed by the simulator); observations use only the sensors.

    ## Starting State

    Mid-stance on the right foot at the initial target speed (``simulation.initial_state``),
    with uniform noise of ``reset_noise_scale`` x (0.02 rad on angles, 0.05 sqrt(g L) on
    velocities).  With ``domain_randomization = f > 0``, each reset also scales the floor
    friction, the strings' stiffness and the trunk's mass by factors uniform in [1-f, 1+f]
    (the controller's internal model keeps the nominal values, as on hardware).  With
    ``push_impulse_msqrtgl = p > 0`` the trunk is pushed during the episode, about every 4 s,
    forward or backward for 20 ms with an impulse uniform in [0, p] m sqrt(g L).  Each entry
    of ``perturbations`` applies one more family of ``tasks.perturbations`` after every reset
    (a payload, a slope, scheduled pushes, ...).

    ## Episode End

    Terminated when the hip height drops below ``healthy_height_fraction`` leg lengths or
    the trunk pitch leaves ``healthy_pitch_range_rad`` (a fall; only if
    ``terminate_when_unhealthy``), or when the simulation diverges (a non-finite state or a
    MuJoCo instability warning): then ``info["diverged"] = True``, the observation is the
    last finite one, and ``step`` raises ``RuntimeError`` until ``reset``.  Truncated by
    ``max_episode_steps`` (1000 steps, 20 s at 30 kg).

    ## Copies, pickles and threads

    ``copy.deepcopy(env)`` and a pickle round trip give a new env with the same arguments
    that starts a fresh episode: it must be ``reset`` before ``step`` (``RuntimeError``
    otherwise, as for a new env); the episode state is not copied.  One env must not be
    stepped from two threads at once (MuJoCo crashes on a shared ``MjData``).

    ## Differences from Gymnasium's MuJoCo envs

    Gymnasium's own env tests (``tests/envs/test_envs.py``: API, passive checker,
    determinism, pickling; ``tests/envs/test_action_dim_check.py``) pass pointed at this env;
    ``info["x_position"]`` and ``info["x_velocity"]`` are the v5 envs' (the root's x and its
    displacement over ``dt``) and every v5 render mode works at any positive size.  What
    differs, and why:

    - not a ``MujocoEnv`` subclass (no ``frame_skip`` keyword, no ``set_state``): the step
      runs the nominal controller at every controller tick and the policy every
      ``policy_period_s``, which replaces ``frame_skip`` and scales with the walker's mass;
      ``env.unwrapped.model`` and ``data`` are the MuJoCo model and data as in ``MujocoEnv``;
    - the observation is what the robot's sensors and controller know (encoders with noise
      and latency, no true state), so there is no
      ``exclude_current_positions_from_observation``; ``observation_structure`` maps each
      block to its slice of the observation (the v5 envs' maps names to sizes);
    - the reset info carries every key of the step info (the v5 envs' carries a few), so
      infos of a whole episode have one set of keys.

    ## Arguments

    ``gymnasium.make("TendonWalker-v0", **kwargs)`` or ``TendonWalkerEnv(config, **kwargs)``:
    ``config`` an ``config.EnvConfig`` (None: the defaults) and the keywords applied over it
    (``config.env.apply_overrides``).  Every keyword is checked at construction (``ValueError``
    naming it, its value and what is allowed; unknown keywords are an error).  The keywords
    are the fields of ``EnvConfig``'s sections, flat (the section in the table below), each
    section whole (``reward={"speed_window_s": 1.0}``), and ``render_mode``; the env keeps
    the frozen config as ``env.unwrapped.config``:

    {arguments}

    ## Version History

    - v0: the first version: the keywords, spaces, reward and termination described above.
      A change to any of them that changes what an episode computes gets a new version;
      ``docs/changelog.md`` lists what each release changes.
    """

    __doc__ = __doc__.replace(
        "{arguments}", env_arguments_table(term_table()).replace("\n", "\n    ")
    )

    # Not a ClassVar: gymnasium.Env declares metadata an instance variable, and __init__ sets
    # each env's own (its render_fps); this is the default it starts from.
    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 50}  # noqa: RUF012

    def __init__(
        self, config: EnvConfig | None = None, *, render_mode: str | None = None, **overrides: Any
    ) -> None:
        if config is not None and not isinstance(config, EnvConfig):
            raise ValueError(
                f"config={config!r} is not allowed; expected an EnvConfig or None (keywords "
                "go as keyword arguments)"
            )
        utils.EzPickle.__init__(self, config, render_mode=render_mode, **overrides)
        if render_mode is not None:
            check_choice("render_mode", render_mode, RENDER_MODES)
        self.config = apply_overrides(config, overrides)
        """The frozen, checked config (``config.EnvConfig``): ``config`` with the keywords."""
        self.render_mode = render_mode
        self.walker_config = self.config.walker_config()
        leg_m, gravity = self.walker_config.leg_length_m, scaling.STANDARD_GRAVITY_MPS2
        self.command = Command(self.config, leg_m, gravity)
        """The task's command (the target-speed profile) and the controller's."""
        self.task_gait_config = self.command.task_gait
        """The task's target-speed profile, every speed resolved (what the reward tracks)."""
        self.sensor_config = self.config.sensor_config()
        self.controller_config = self.config.controller_config()
        controller = self.config.controller
        self._simulation = Simulation(
            self.walker_config,
            self.command.commanded_gait,
            self.sensor_config,
            self.controller_config,
            ticks_per_step=self._ticks_per_step(),
            residual_scale=controller.residual_scale,
            gait_actions=controller.gait_actions,
        )
        sim = self._simulation
        self.model, self.data = sim.model, sim.data
        self.controller: Controller = sim.controller
        self.gait_config = sim.gait_cfg  # every speed resolved
        """The profile the nominal controller is commanded, every speed resolved (with
        ``command_profiles``, the episode's)."""
        self._settings_gait = sim.gait_cfg  # the configured one, which the settings record
        self.ticks_per_step, self.physics_substeps = sim.ticks_per_step, sim.physics_substeps
        self.dt = sim.dt_s
        """Simulated time per ``env.step`` [s]: the policy period actually used."""
        self.policy_period_s = self.dt
        """The policy period [s] (``dt``); the controller ticks ``ticks_per_step`` times in it."""
        self._native = sim.native
        self._termination = Termination(self.config.termination, sim)
        self.actuator_names = walker_model.actuator_names(self.walker_config.actuation)
        self._actuator_limit = sim.actuator_limit
        self._residual_per_action = sim.residual_per_action
        self._trunk = sim.trunk_body
        self._touch = walker_model.contiguous_index(
            [self.model.sensor(f"{n}_touch").adr[0] for n in CONTACT_SWITCHES]
        )
        self.mass_kg = sim.mass_kg
        self.gravity_mps2 = sim.gravity_mps2
        self._weight_n = self.mass_kg * self.gravity_mps2
        self.leg_length_m = sim.leg_length_m
        self._reward = WalkReward(
            self.config.reward,
            dt_s=self.dt,
            mass_kg=self.mass_kg,
            gravity_mps2=self.gravity_mps2,
            leg_length_m=self.leg_length_m,
        )
        self.reward_terms = self._reward.info_keys
        """The ``info`` keys of the reward's terms, in the order they are summed."""
        self.speed_window_s = self._reward.speed_window_s
        """Time constant of the moving averages of the speed error and of the distances that
        the reward sees [s] (``speed_window_s`` resolved)."""
        self.episode_steps = MAX_EPISODE_STEPS
        """The episode length [env steps] that scheduled perturbations plan over:
        ``MAX_EPISODE_STEPS`` unless the code that wraps the env in a shorter or longer
        ``TimeLimit`` sets it (``gymnasium.make`` does not tell the env)."""
        self._bind_perturbations()
        n = self.model.nu
        self.action_space = spaces.Box(-1.0, 1.0, (sim.action_size,), np.float32)
        self.observation_structure = observation_structure(n)
        self._obs_low, self._obs_high = observation_bounds(
            self.observation_structure,
            leg_length_m=self.leg_length_m,
            speed_unit_mps=self._reward.speed_unit_mps,
            speed_max_mps=self.gait_config.speed_max_mps,
        )
        self.observation_space = spaces.Box(self._obs_low, self._obs_high, dtype=np.float64)
        self._observer = Observer(sim, self.observation_structure, self._obs_low, self._obs_high)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}
        self._renderer: MujocoRenderer | None = None
        self._episode_reset()
        self._needs_reset = True

    # ------------------------------------------------------------------ construction
    def _ticks_per_step(self) -> int:
        """Controller ticks per env step: ``policy_period_s`` rounded to whole controller
        ticks (at least one); ``None`` gives ``DEFAULT_PHYSICS_STEPS_PER_ENV_STEP`` physics
        steps."""
        timestep = self.walker_config.resolved_timestep_s()
        tick_s = self.controller_config.control_substeps * timestep
        period = self.config.controller.policy_period_s
        if period is None:
            period = DEFAULT_PHYSICS_STEPS_PER_ENV_STEP * timestep
        return max(1, round(period / tick_s))

    def _bind_perturbations(self) -> None:
        """The perturbation families the config names (``tasks.perturbations``), bound to
        this env, and the nominal model values they are restored from at each reset."""
        m, sim = self.model, self._simulation
        nominal = {name: getattr(m, name).copy() for name in MODEL_FIELDS}
        nominal["gravity"] = m.opt.gravity.copy()
        self._nominal_model = nominal
        self._perturbation_target = Target(
            model=m,
            data=self.data,
            nominal=nominal,
            trunk_body=sim.trunk_body,
            string_ids=sim.string_ids,
            leg_dofs=np.array([int(m.joint(n).dofadr[0]) for n in LEG_JOINT_NAMES]),
            mass_kg=self.mass_kg,
            gravity_mps2=self.gravity_mps2,
            leg_length_m=self.leg_length_m,
            dt_s=self.dt,
            episode_steps=self.episode_steps,
        )
        r = self.config.randomization
        named = [
            ("domain_randomization", r.domain_randomization),
            ("random_pushes", r.push_impulse_msqrtgl),
        ]
        named = [(name, x) for name, x in named if x > 0.0] + list(r.perturbations)
        self.perturbations: tuple[Active, ...] = tuple(
            self._bind(name, magnitude) for name, magnitude in named
        )
        """The active perturbation families, in the order they act."""
        self._stepped = tuple(
            a
            for a in self.perturbations
            if type(a).force_n is not Active.force_n or type(a).advance is not Active.advance
        )
        self._push_force = self.data.xfrc_applied[self._trunk]  # a view: force xyz, torque xyz

    def _bind(self, name: str, magnitude: float) -> Active:
        family = perturbation(name)
        x = family.check(magnitude)
        if family.bind is None:
            raise ValueError(
                f"perturbations: {name!r} is an env setting; give its keywords "
                f"({', '.join(family.keywords(x)) if family.keywords else ''}) instead"
            )
        return family.bind(self._perturbation_target, x)

    @property
    def weight_factor(self) -> float:
        """The perturbed walker's weight over the nominal one (a payload adds weight): the
        product of the active families' ``weight_factor``."""
        return math.prod(a.weight_factor for a in self.perturbations)

    @property
    def residual_per_action(self) -> np.ndarray:
        """Residual per unit of action, ``residual_scale * limit_i`` per actuator [N m or N]
        (the Action Space's scaling; a view, do not write)."""
        return self._residual_per_action

    def nominal_settings(self) -> dict[str, dict[str, Any]]:
        """The walker's, resolved gait's, sensors' and nominal controller's settings
        (``config.settings_record``): the nominal walk a residual trained on this env is a
        correction of.  Run directories and exports record them; evaluation, export and the
        hardware runtime refuse a checkpoint whose recorded settings differ."""
        return settings_record(
            self.walker_config, self._settings_gait, self.sensor_config, self.controller_config
        )

    def observation(self) -> np.ndarray:
        """The observation of the controller's state now (a new array), as ``reset`` and
        ``step`` return it; for a controller ticked outside ``step`` (the hardware runtime of
        ``tendon_walker_env.export``)."""
        return self._observer.observe()

    # ------------------------------------------------------------------ episode
    def _episode_reset(self) -> None:
        self._positive_work_j = 0.0
        self._absolute_work_j = 0.0
        self._energy_flow_j = dict.fromkeys(ENERGY_FLOW_INFO, 0.0)
        self._x_start_m = float(self.data.subtree_com[self._trunk, 0])
        self._reward.reset(self._simulation.root_x_m(), self._simulation.com_sample())
        self._last_obs = np.zeros(self._obs_low.shape)  # the observation space's shape

    def _restore_model(self) -> None:
        m, nominal = self.model, self._nominal_model
        for name in MODEL_FIELDS:
            getattr(m, name)[:] = nominal[name]
        m.opt.gravity[:] = nominal["gravity"]
        self._push_force[:] = 0.0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        commanded = self.command.draw(self.np_random)
        if commanded is not None:  # the command envelope: this episode's profile
            self._simulation.set_speed_profile(commanded)
            self.task_gait_config = self.command.task_gait
            self.gait_config = self._simulation.gait_cfg
        self._restore_model()
        self._perturbation_target.episode_steps = self.episode_steps
        for active in self.perturbations:
            active.randomize(self.np_random)
        sim = self._simulation
        sim.reset(self.np_random, self.config.randomization.reset_noise_scale)
        self._episode_reset()
        self._needs_reset = False
        obs = self._observer.observe()
        self._last_obs = obs
        if self.render_mode == "human":
            self.render()
        info = self._info(
            self._reward.zero_terms(),
            False,
            tracking_rms=_rms(self.controller.tracking_error_rad),
            x_position_m=sim.root_x_m(),
            x_velocity_mps=sim.root_x_velocity_mps(),
            root_x_velocity_mps=sim.root_x_velocity_mps(),
            com_x_m=sim.com_x_m(),
            string_energy_j=sim.string_energy_j(),
            com_sample=sim.com_sample(),
        )
        for active in self.perturbations:
            active.start(self.np_random, seed)
        return obs, info

    # ------------------------------------------------------------------ step
    def _check_action(self, action: Any) -> np.ndarray:
        """``action`` as an array, after checking its shape."""
        a = np.asarray(action)
        if a.shape != self.action_space.shape:
            gait = (
                f" then {len(GAIT_ACTION_NAMES)} gait actions ({', '.join(GAIT_ACTION_NAMES)})"
                if self.config.controller.gait_actions
                else ""
            )
            raise ValueError(
                f"Action dimension mismatch. Expected {self.action_space.shape}, found "
                f"{a.shape}: TendonWalker-v0 with actuation={self.walker_config.actuation!r} "
                f"has {self.model.nu} actuators ({', '.join(self.actuator_names)}){gait}"
            )
        return a

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError(_NEEDS_RESET)
        if not self._stepped:
            result: StepResult = self._simulation.step(self._check_action(action))
        else:
            force_n = 0.0
            for active in self._stepped:
                force_n += active.force_n()
            self._push_force[0] = force_n
            try:
                result = self._simulation.step(self._check_action(action))
            finally:
                self._push_force[0] = 0.0
            for active in self._stepped:
                active.advance()
        diverged = bool(result.diverged)
        cycle_done = bool(result.cycle_completed)
        self._positive_work_j += result.positive_work_j
        self._absolute_work_j += result.absolute_work_j
        flow = self._energy_flow_j
        for key, index in _ENERGY_FLOW_INDEX:
            flow[key] += result[index]
        ctrl = self.controller
        tracking_rms = _rms(ctrl.tracking_error_rad)
        terms: dict[str, float]
        com_sample = (result.com_z_m, result.com_vx_mps, result.com_vz_mps)
        if diverged:
            obs = self._last_obs.copy()
            terms = self._reward.zero_terms()
            terminated = True
            self._needs_reset = True
        else:
            target_mps = self.target_speed_mps()
            reward_state = self._reward
            reward_state.record(
                com_sample,
                target_mps,
                cycle_done,
                result.x_after_m,
            )
            obs = self._observer.observe()
            self._last_obs = obs
            healthy = self._termination.healthy(result)
            moved_m = result.x_after_m - result.x_before_m
            reward_state.update_averages(moved_m, target_mps, result.positive_work_j)
            terms = reward_state.step_terms(
                healthy, tracking_rms, result.root_pitch_rad, moved_m / self.dt, target_mps
            )
            terminated = self._termination.terminated(result, healthy)
        reward = float(sum(terms.values()))
        info = self._info(
            terms,
            diverged,
            tracking_rms=tracking_rms,
            x_position_m=result.x_after_m,
            x_velocity_mps=None if diverged else (result.x_after_m - result.x_before_m) / self.dt,
            root_x_velocity_mps=None if diverged else result.x_velocity_mps,
            com_x_m=result.com_x_m,
            string_energy_j=None if diverged else result.string_energy_j,
            com_sample=None if diverged else com_sample,
        )
        if self.render_mode == "human":
            self.render()
        return obs, reward, bool(terminated), False, info

    def target_speed_mps(self) -> float:
        """The task's target speed now [m/s]: the controller's command over
        ``nominal_speed_factor`` (the command itself at the default factor of 1)."""
        return self.command.target_speed_mps(self.controller)

    def _info(
        self,
        terms: dict[str, float],
        diverged: bool,
        *,
        tracking_rms: float,
        x_position_m: float,
        x_velocity_mps: float | None,
        root_x_velocity_mps: float | None,
        com_x_m: float,
        string_energy_j: float | None,
        com_sample: tuple[float, float, float] | None,
    ) -> dict[str, Any]:
        """The info dict (see the class docstring) from this step's measurements."""
        ctrl = self.controller
        distance = com_x_m - self._x_start_m
        # Eq. (5), as energetics.cost_of_transport computes it (without its argument checks:
        # this runs every step on values the simulation made).
        cot = (
            self._positive_work_j / (self._weight_n * distance)
            if distance > 0.0 and not diverged
            else None
        )
        return {
            **terms,
            "recovery_ratio": self._reward.recovery_ratio,
            "recovery_ratio_cavagna": self._reward.recovery_ratio_cavagna,
            "cost_of_transport": cot,
            "tracking_rms": tracking_rms,
            "x_position": x_position_m,
            "x_velocity": x_velocity_mps,
            "root_x_velocity": root_x_velocity_mps,
            "target_velocity": self.target_speed_mps(),
            "target_accel": self.command.target_accel_mps2(ctrl),
            "speed_error_windowed": self._reward.speed_error_mps,
            "efficiency_gate": self._reward.gate,
            "string_elastic_energy": string_energy_j,
            "com_height": None if com_sample is None else com_sample[0],
            "com_x_velocity": None if com_sample is None else com_sample[1],
            "com_z_velocity": None if com_sample is None else com_sample[2],
            "actuator_positive_work": self._positive_work_j,
            "actuator_absolute_work": self._absolute_work_j,
            **self._energy_flow_j,
            "cycle_count": ctrl.cycle_count,
            "step_count": ctrl.step_count,
            "foot_contact": max(self.data.sensordata[self._touch].tolist()) > 0.0,
            "diverged": diverged,
        }

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        if self._renderer is None:
            self._renderer = make_renderer(self, self.render_mode)
        return self._renderer.render(self.render_mode)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


TendonWalkerEnv.__signature__ = keyword_signature()  # type: ignore[attr-defined]
