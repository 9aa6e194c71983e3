"""The paper's Fig. 4 from the MuJoCo walker: the COM energies and the strings' elastic energy
over one cycle commanded to accelerate and one commanded to decelerate, each from a steady
walk at the initial speed v_in.

The walk (:func:`fig4_env_kwargs`): ``speed_profile="single"``, :data:`STEADY_CYCLES`
cycles at ``speed_mps`` = v_in, then one ramp at ``accel_mps2`` = a that lasts one cycle
(it ends at the bound v_in + a T, T the mean duration of the steady cycles, measured first
on steady walks of the same keywords and seeds: :func:`steady_cycle`), then that speed held.
Each seed's walk is one episode (:func:`walk_episode`) that records at every env step the
env's own COM sample (``info["com_height"]``, ``info["com_x_velocity"]``,
``info["com_z_velocity"]``: the samples its recovery ratios are computed from),
``info["string_elastic_energy"]`` and ``info["foot_contact"]``, and the cycles that
``evaluator.CycleRecorder`` delimits by ``info["cycle_count"]`` and measures (the achieved
a_aver from cycle-averaged speeds, as the MuJoCo recovery curves use it).  Among the
commanded cycle and the :data:`LAG_CYCLES` after it (the walker lags its command) of every
seed, the cycle drawn is the one whose achieved a_aver is closest to a
(:func:`draw_cycles`); its recovery ratios are computed again from exactly its samples
(``analysis.energetics``), beside the env's for that cycle.

Errors that say what is wrong are :class:`Fig4Error` (a ``ValueError``): a v_in above the
walker's speed governor (:func:`check_walker`), a walk that falls or ends before the cycle,
a ramp whose end speed the env refuses.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from tendon_walker_env.analysis import energetics
from tendon_walker_env.evaluation import evaluator as evaluation
from tendon_walker_env.runs import layout as rd
from tendon_walker_env.sim.controller import SpeedGovernor

if TYPE_CHECKING:
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

STEADY_CYCLES = 6
"""Completed cycles at v_in before the ramp: the walk's first whole cycle still carries the
start, and the steady cycles' durations give the ramp's length."""
LAG_CYCLES = 1
"""Cycles after the commanded one that may be drawn: the walker's speed lags its command
(the cycle-averaged speeds spread a one-cycle ramp over the cycles beside it)."""
FIG4_KEYWORDS = (
    "speed_mps",
    "accel_mps2",
    "speed_min_mps",
    "speed_max_mps",
    "speed_profile",
    "steady_cycles",
)
"""The env keywords the Fig. 4 walk sets itself (over a run's or the caller's)."""
SAMPLE_KEYS = (
    "com_height",
    "com_x_velocity",
    "com_z_velocity",
    "string_elastic_energy",
    "target_velocity",
    "foot_contact",
)
"""The ``info`` keys recorded at every step, in :attr:`Episode.samples`' column order
(``foot_contact`` as 1.0 or 0.0)."""


class Fig4Error(ValueError):
    """The Fig. 4 walk cannot be drawn: the message says what happened and what is allowed."""


def fig4_env_kwargs(
    base: Mapping[str, Any], speed_mps: float, accel_mps2: float, ramp_end_mps: float | None
) -> dict[str, Any]:
    """``base`` (the env keywords of the walker) with the Fig. 4 walk's commands:
    :data:`STEADY_CYCLES` cycles at ``speed_mps``, then a ramp at ``accel_mps2`` to
    ``ramp_end_mps`` (the bound in its direction; the other bound is the walker's default),
    held; ``ramp_end_mps`` None: steady at ``speed_mps`` throughout."""
    kwargs = {
        **base,
        "speed_mps": float(speed_mps),
        "accel_mps2": 0.0 if ramp_end_mps is None else float(accel_mps2),
        "speed_min_mps": None,
        "speed_max_mps": None,
        "speed_profile": "single",
        "steady_cycles": STEADY_CYCLES,
    }
    if ramp_end_mps is not None:
        kwargs["speed_max_mps" if accel_mps2 > 0 else "speed_min_mps"] = float(ramp_end_mps)
    return kwargs


@dataclass(frozen=True)
class Walker:
    """What a walker's env keywords build, as the Fig. 4 walk needs to know it.

    Attributes:
        mass_kg: Its mass [kg].
        pre_push_off: Whether it walks the push-off walk.
        speed_cap_mps: Its speed governor's cap [m/s] (0: none).
        task_speeds_mps: The speed range of its own task (the keywords without the Fig. 4
            walk's) [m/s].
    """

    mass_kg: float
    pre_push_off: bool
    speed_cap_mps: float
    task_speeds_mps: tuple[float, float]


def check_walker(env_id: str, base: Mapping[str, Any], speed_mps: float) -> Walker:
    """The walker of ``base``, after building the Fig. 4 walk at ``speed_mps``.

    Raises:
        ValueError: the env's own, naming the keyword (e.g. ``speed_mps`` not a walk).
        Fig4Error: if ``speed_mps`` is above the walker's speed governor's cap (it would be
            walked at the cap).
    """
    own = evaluation.make_env(env_id, base)
    try:
        inner = cast("TendonWalkerEnv", own.unwrapped)
        task = inner.task_gait_config
        governor = SpeedGovernor.of(inner.controller_config, inner.leg_length_m, inner.gravity_mps2)
        walker = Walker(
            mass_kg=float(inner.mass_kg),
            pre_push_off=bool(inner.config.controller.pre_push_off),
            speed_cap_mps=float(governor.cap_mps),
            task_speeds_mps=(float(task.speed_min_mps), float(task.speed_max_mps)),
        )
    finally:
        own.close()
    evaluation.make_env(env_id, fig4_env_kwargs(base, speed_mps, 0.0, None)).close()
    if 0.0 < walker.speed_cap_mps < speed_mps:
        raise Fig4Error(
            f"{speed_mps:g} m/s is above the {walker.mass_kg:g} kg walker's speed governor "
            f"({walker.speed_cap_mps:.3g} m/s, ControllerConfig.speed_max_froude): it would "
            f"walk at the cap; allowed: at most {walker.speed_cap_mps:.3g} m/s"
        )
    return walker


@dataclass(frozen=True)
class Episode:
    """One recorded episode of a Fig. 4 walk.

    Attributes:
        seed: Its reset seed.
        samples: ``(steps + 1, 6)``: :data:`SAMPLE_KEYS` at the reset (row 0) and after
            every step (NaN where the env gave None: a diverged step).
        cycles: Its whole cycles, :data:`evaluator.CYCLE_METRICS`.
        fell: Whether it terminated (a fall or a divergence) before it was stopped.
        dt_s: Env step [s]; mass_kg, gravity_mps2: the walker's, as the reward uses them.
    """

    seed: int
    samples: np.ndarray
    cycles: list[dict[str, float]]
    fell: bool
    dt_s: float
    mass_kg: float
    gravity_mps2: float

    def cycle_samples(self, cycle: Mapping[str, float]) -> np.ndarray:
        """The rows of :attr:`samples` of ``cycle`` (one of :attr:`cycles`): from its start
        boundary to its end boundary, both included (the env's recovery-ratio window)."""
        start = int(cycle["start_step"])
        steps = round(cycle["duration_s"] / self.dt_s)
        return self.samples[start : start + steps + 1]

    def ramp_start_step(self, speed_mps: float) -> int | None:
        """The first step after which the target speed is no longer ``speed_mps``; None if
        it never moves."""
        moved = np.flatnonzero(np.abs(self.samples[:, 4] - speed_mps) > 1e-9)
        return int(moved[0]) if moved.size else None


def _value(info: Mapping[str, Any], key: str) -> float:
    value = info[key]
    return math.nan if value is None else float(value)


def walk_episode(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    seed: int,
    act: evaluation.Act | None,
    stop_cycle_count: int,
) -> Episode:
    """One episode of ``env_id`` with ``env_kwargs`` from ``seed``, under ``act`` (None: the
    nominal controller alone, zero residual), stopped once ``info["cycle_count"]`` reaches
    ``stop_cycle_count`` (or where it ends first)."""
    env = evaluation.make_env(env_id, env_kwargs, record_cycles=True)
    try:
        inner = cast("TendonWalkerEnv", env.unwrapped)
        zero = np.zeros((1, *rd.space_shape(env.action_space)))
        obs, info = env.reset(seed=int(seed))
        rows = [[_value(info, key) for key in SAMPLE_KEYS]]
        fell = False
        while int(info["cycle_count"]) < stop_cycle_count:
            action = zero if act is None else act(np.asarray(obs)[None])
            obs, _, terminated, truncated, info = env.step(action[0])
            rows.append([_value(info, key) for key in SAMPLE_KEYS])
            if terminated or truncated:
                fell = bool(terminated)
                break
        recorder = cast(evaluation.CycleRecorder, env.env)
        return Episode(
            seed=int(seed),
            samples=np.array(rows),
            cycles=recorder.cycles(),
            fell=fell,
            dt_s=float(inner.dt),
            mass_kg=float(inner.mass_kg),
            gravity_mps2=float(inner.gravity_mps2),
        )
    finally:
        env.close()


@dataclass(frozen=True)
class SteadyWalk:
    """The steady walks at v_in: their cycles before the ramp would start.

    Attributes:
        cycle_s: Mean duration of the steady cycles [s] (the ramp's length).
        speed_mps: Their mean speed (distance over duration) [m/s]: what the walker walks
            at when commanded v_in.
        cycles: How many steady cycles over all seeds.
    """

    cycle_s: float
    speed_mps: float
    cycles: int


def _steady(cycles: Sequence[Mapping[str, float]]) -> list[Mapping[str, float]]:
    """The cycles before the ramp's (whole cycle ``STEADY_CYCLES - 1``) but the first."""
    return [c for c in cycles if 1 <= c["cycle"] < STEADY_CYCLES - 1]


def steady_cycle(
    env_id: str,
    base: Mapping[str, Any],
    speed_mps: float,
    seeds: Sequence[int],
    act: evaluation.Act | None,
) -> SteadyWalk:
    """The steady walks at ``speed_mps`` on ``seeds`` (:func:`fig4_env_kwargs` without a
    ramp) up to where the ramp would start.  :class:`Fig4Error` if one falls first."""
    kwargs = fig4_env_kwargs(base, speed_mps, 0.0, None)
    steady = []
    for seed in seeds:
        episode = walk_episode(env_id, kwargs, seed, act, STEADY_CYCLES)
        mine = _steady(episode.cycles)
        if episode.fell or len(mine) < STEADY_CYCLES - 2:
            fallen_s = (episode.samples.shape[0] - 1) * episode.dt_s
            raise Fig4Error(
                f"the walk fell before the cycle: seed {seed} "
                f"{'fell' if episode.fell else 'ended'} {fallen_s:.2f} s into the steady walk "
                f"at v_in={speed_mps:g} m/s (before its {STEADY_CYCLES} steady cycles); "
                "allowed: a speed the walker walks at steadily"
            )
        steady.extend(mine)
    duration = np.array([c["duration_s"] for c in steady])
    distance = np.array([c["distance_m"] for c in steady])
    return SteadyWalk(
        cycle_s=float(duration.mean()),
        speed_mps=float(distance.sum() / duration.sum()),
        cycles=len(steady),
    )


@dataclass(frozen=True)
class DrawnCycle:
    """The cycle drawn for one commanded acceleration, and its energies.

    Attributes:
        accel_mps2: The commanded a [m/s^2]; ramp_end_mps: the ramp's bound v_in + a T.
        seed, offset: Its walk's seed, and its place after the commanded cycle (0: the
            commanded cycle itself).
        cycle: Its :data:`evaluator.CYCLE_METRICS` (``achieved_accel_mps2``: a_aver;
            ``start_speed_mps``, ``end_speed_mps``: the cycle-averaged speeds it goes
            between; ``target_accel_mps2``: the same estimator on the target speed;
            ``recovery_ratio``, ``recovery_ratio_cavagna``: the env's).
        steady_speed_mps: The mean speed of this walk's steady cycles before the ramp.
        t_s: Time since the cycle's start [s], one sample per env step (n + 1 samples).
        com_height_m, com_vx_mps, com_vz_mps: The env's COM samples [m, m/s].
        e_kv_j, e_kf_j, e_p_j: Their energies (``energetics.com_energies``) [J].
        e_string_j: The strings' elastic energy [J].
        foot_contact: Whether a foot touched the ground at each sample (False: flight).
        recovery, cavagna: Both recovery ratios of exactly these samples.
        candidate_accels_mps2: The a_aver of every cycle it was picked from (all seeds).
    """

    accel_mps2: float
    ramp_end_mps: float
    seed: int
    offset: int
    cycle: dict[str, float]
    steady_speed_mps: float
    t_s: np.ndarray
    com_height_m: np.ndarray
    com_vx_mps: np.ndarray
    com_vz_mps: np.ndarray
    e_kv_j: np.ndarray
    e_kf_j: np.ndarray
    e_p_j: np.ndarray
    e_string_j: np.ndarray
    foot_contact: np.ndarray
    recovery: energetics.RecoveryBreakdown
    cavagna: energetics.CavagnaBreakdown
    candidate_accels_mps2: tuple[float, ...] = ()

    @property
    def achieved_accel_mps2(self) -> float:
        """The cycle's a_aver [m/s^2]."""
        return self.cycle["achieved_accel_mps2"]

    @property
    def flight_fraction(self) -> float:
        """The fraction of the cycle's steps that end with no foot on the ground."""
        return float(np.mean(~self.foot_contact[1:]))

    @property
    def agrees_with_env(self) -> bool:
        """Whether both ratios equal the env's for this cycle (to 1e-9)."""
        return all(
            math.isclose(mine, self.cycle[key], rel_tol=1e-9, abs_tol=1e-12)
            for mine, key in (
                (self.recovery.recovery_ratio, "recovery_ratio"),
                (self.cavagna.recovery_ratio, "recovery_ratio_cavagna"),
            )
        )


def _drawn(
    episode: Episode,
    cycle: dict[str, float],
    accel_mps2: float,
    ramp_end_mps: float,
    offset: int,
) -> DrawnCycle:
    rows = episode.cycle_samples(cycle)
    height, vx, vz, string_j = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
    energies = energetics.com_energies(height, vx, vz, episode.mass_kg, episode.gravity_mps2)
    steady = _steady(episode.cycles)
    return DrawnCycle(
        accel_mps2=float(accel_mps2),
        ramp_end_mps=float(ramp_end_mps),
        seed=episode.seed,
        offset=offset,
        cycle=dict(cycle),
        steady_speed_mps=sum(c["distance_m"] for c in steady)
        / sum(c["duration_s"] for c in steady),
        t_s=episode.dt_s * np.arange(rows.shape[0]),
        com_height_m=height,
        com_vx_mps=vx,
        com_vz_mps=vz,
        e_kv_j=energies.e_kv_j,
        e_kf_j=energies.e_kf_j,
        e_p_j=energies.e_p_j,
        e_string_j=string_j,
        foot_contact=rows[:, 5] > 0.5,
        recovery=energetics.recovery_ratio(energies.e_kv_j, energies.e_kf_j, energies.e_p_j),
        cavagna=energetics.recovery_ratio_cavagna(energies.e_kv_j, energies.e_kf_j, energies.e_p_j),
    )


def _candidates(episode: Episode, speed_mps: float) -> list[tuple[int, dict[str, float]]]:
    """(offset, cycle) of the commanded cycle and the :data:`LAG_CYCLES` after it that have
    an a_aver and an env recovery ratio (none once the walk fell)."""
    start = episode.ramp_start_step(speed_mps)
    if start is None:
        return []
    before = [k for k, c in enumerate(episode.cycles) if c["start_step"] <= start]
    if not before:
        return []
    found = []
    for offset in range(LAG_CYCLES + 1):
        k = before[-1] + offset
        if k >= len(episode.cycles):
            break
        cycle = episode.cycles[k]
        if math.isfinite(cycle["achieved_accel_mps2"]) and math.isfinite(cycle["recovery_ratio"]):
            found.append((offset, cycle))
    return found


def draw_cycles(
    env_id: str,
    base: Mapping[str, Any],
    speed_mps: float,
    accels_mps2: Sequence[float],
    seeds: Sequence[int],
    act: evaluation.Act | None = None,
) -> tuple[SteadyWalk, list[DrawnCycle]]:
    """The steady walks at ``speed_mps`` (:func:`steady_cycle`) and, per commanded
    acceleration, the drawn cycle: of the commanded cycle and the :data:`LAG_CYCLES` after
    it on every seed's walk, the one whose a_aver is closest to the command.

    Raises:
        Fig4Error: if a steady walk falls, if the env refuses a ramp's end speed (not a walk,
            or not above 0), or if no walk of an acceleration has a cycle to draw (each fell
            or ended before its end speed could be measured).
    """
    steady = steady_cycle(env_id, base, speed_mps, seeds, act)
    stop = STEADY_CYCLES + LAG_CYCLES + 2  # the last candidate's end speed needs the next cycle
    drawn = []
    for accel in accels_mps2:
        end_mps = speed_mps + accel * steady.cycle_s
        kwargs = fig4_env_kwargs(base, speed_mps, accel, end_mps)
        best: tuple[float, DrawnCycle] | None = None
        fallen, candidates = [], []
        for seed in seeds:
            try:
                episode = walk_episode(env_id, kwargs, seed, act, stop)
            except ValueError as error:
                raise Fig4Error(
                    f"a_aver={accel:+g} m/s^2: one cycle ({steady.cycle_s:.3f} s) from "
                    f"v_in={speed_mps:g} m/s ends at {end_mps:.3g} m/s, which the walker "
                    f"cannot be commanded: {error}"
                ) from None
            found = _candidates(episode, speed_mps)
            if not found:
                fallen.append(
                    f"seed {seed} {'fell' if episode.fell else 'ended'} at "
                    f"{(episode.samples.shape[0] - 1) * episode.dt_s:.2f} s"
                )
            for offset, cycle in found:
                candidates.append(cycle["achieved_accel_mps2"])
                miss = abs(cycle["achieved_accel_mps2"] - accel)
                if best is None or miss < best[0]:
                    best = (miss, _drawn(episode, cycle, accel, end_mps, offset))
        if best is None:
            raise Fig4Error(
                f"the walk fell before the cycle: at a_aver={accel:+g} m/s^2 from "
                f"v_in={speed_mps:g} m/s no walk has a whole cycle with a measured a_aver "
                f"({'; '.join(fallen[:4])}); allowed: a command the walker survives"
            )
        drawn.append(dataclasses.replace(best[1], candidate_accels_mps2=tuple(candidates)))
    return steady, drawn
