"""Acceptance table of the nominal controller over the paper's range, row by row.

Walks the nominal controller alone (zero residual, default non-ideal sensors, initial-state
noise scale 1, seeds 0..N-1) at 0.5, 30 and 80 kg and marks each requirement met or not:

- top steady speed: a target above the requirement; the last-10-s mean speed of every seed;
- steady tracking within +-5 % at Froude 0.05, 0.10, 0.20, 0.30 (last-10-s mean speed);
- ramps at +-0.3, +-0.7, +-1.0, +-1.2 m/s^2 between wide bounds (the ``"alternating"``
  profile, ``hold_cycles=2``: a hold of 1-2 cycles between ramps, first ramp up from the
  low bound or down from the high one; each walk holds ramps of both directions): the
  acceleration achieved over each complete ramp from the cycle-averaged speed
  (``rollout.ramps``), averaged over the ramps of the row's direction, its per-cycle
  range, falls (of both walks at +-|a|); +-0.3 and +-0.7 must be tracked within
  +-0.15 m/s^2 (+-0.3 is held to the same tolerance), +-1.0 and +-1.2 must reach
  |a| >= 1.0 without a fall;
- flight (control ticks, i.e. physics steps, with no foot touch sensor reading a force)
  below 2 % on steady walks and 5 % on ramps;
- cost of transport (positive actuator work / m g d) <= 0.5 at Froude 0.2 at 30 and 80 kg,
  and the strings lowering it by >= 15 % against the same walks with ``strings=False``
  (the table's column ``tendons``; both means over the seeds where neither walk fell);
- Cavagna's recovery ratio >= 0.55 at 80 kg at its best steady speed (the generalised
  ratio of eqs. 1-4 beside it);
- the env's default episode (``TendonWalker-v0``, 30 kg, ``accel_mps2=0.7``, zero action):
  the fraction of its time and of its cycles on ramps (>= 1/3) and its ramp tracking.

:func:`jobs` and :func:`run_walk` make the walks (one process each), :func:`env_default_episode`
the env's default episode, :func:`summary_rows` the table, :func:`markdown` and :func:`figure`
its outputs (``eval/speed_tracking.py`` is the command line).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from tendon_walker_env.analysis import scaling
from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.runs.layout import space_shape
from tendon_walker_env.sim.rollout import ramp_windows, ramps, run_nominal_walk, speed_tracking

if TYPE_CHECKING:
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

MASSES_KG = (0.5, 30.0, 80.0)
STEADY_FROUDE = (0.05, 0.10, 0.20, 0.30)
"""Froude numbers of the steady-tracking walks [-]."""
TOP_SPEED = {0.5: (0.9, 0.93), 30.0: (1.4, 1.5), 80.0: (1.6, 1.7)}
"""mass [kg] -> (required top steady speed, target set above it) [m/s]."""
RAMP_BOUNDS = {0.5: (0.3, 0.8), 30.0: (0.5, 1.3), 80.0: (0.6, 1.5)}
"""mass [kg] -> (speed_min, speed_max) of the ramp walks [m/s]: wide enough to ramp
for about a cycle, within the speeds each walker reaches."""
RAMP_ACCELS = (0.3, -0.3, 0.7, -0.7, 1.0, -1.0, 1.2, -1.2)
"""Target accelerations of the ramp walks [m/s^2]."""
TRACKED_TOLERANCE_MPS2 = 0.15
COT_FROUDE = 0.20
COT_MAX = 0.5
COT_STRING_GAIN = 0.15
RECOVERY_MIN = 0.55
STEADY_TOLERANCE = 0.05
FLIGHT_STEADY_MAX, FLIGHT_RAMP_MAX = 0.02, 0.05
ENV_RAMP_FRACTION_MIN = 1.0 / 3.0

FIELDS = (
    "kind",
    "mass_kg",
    "tendons",
    "target_mps",
    "accel_mps2",
    "seed",
    "fell",
    "mean_last_mps",
    "up_ramps",
    "up_accel_mps2",
    "up_cycle_min_mps2",
    "up_cycle_max_mps2",
    "down_ramps",
    "down_accel_mps2",
    "down_cycle_min_mps2",
    "down_cycle_max_mps2",
    "flight_fraction",
    "cost_of_transport",
    "recovery_ratio",
    "recovery_ratio_cavagna",
)


def froude_speed_mps(mass_kg: float, froude: float) -> float:
    """Speed [m/s] at Froude number ``froude`` for the walker of ``mass_kg``."""
    leg = scaling.leg_length_m(mass_kg)
    return scaling.speed_at_froude(froude, leg, scaling.STANDARD_GRAVITY_MPS2)


def run_walk(job: tuple) -> dict:
    """One walk: ``(kind, mass, tendons, speed, accel, low, high, seed, seconds, ideal,
    params)``, ``params`` a ``{"controller": {...}, "gait": {...}}`` of keywords that
    replace the defaults (empty: the defaults)."""
    kind, mass, tendons, speed, accel, low, high, seed, seconds, ideal, params = job
    gait = GaitConfig(
        **params.get("gait", {}),
        speed_mps=speed,
        accel_mps2=accel,
        speed_min_mps=low,
        speed_max_mps=high,
        steady_cycles=2,
        speed_profile="alternating",
        hold_cycles=2,
    )
    walk = run_nominal_walk(
        WalkerConfig(mass_kg=mass, strings=tendons),
        gait,
        SensorConfig(ideal=ideal),
        ControllerConfig(**params.get("controller", {})),
        seconds=seconds,
        seed=seed,
    )
    track = speed_tracking(walk, window_s=min(10.0, seconds / 2))
    general, cavagna = walk.recovery_ratios(), walk.recovery_ratios(cavagna=True)
    row = {
        "kind": kind,
        "mass_kg": mass,
        "tendons": tendons,
        "target_mps": speed,
        "accel_mps2": accel,
        "seed": seed,
        "fell": walk.fell,
        "mean_last_mps": track.mean_speed_last_mps,
        "flight_fraction": walk.flight_fraction(),
        "cost_of_transport": walk.cost_of_transport(),
        "recovery_ratio": float(np.mean(general)) if general else math.nan,
        "recovery_ratio_cavagna": float(np.mean(cavagna)) if cavagna else math.nan,
    }
    done = [r for r in ramps(walk) if math.isfinite(r.achieved_accel_mps2)]
    for name, sign in (("up", 1.0), ("down", -1.0)):
        mine = [r for r in done if r.target_accel_mps2 * sign > 0.0]
        per_cycle = np.concatenate([r.cycle_accels_mps2 for r in mine] or [np.zeros(0)])
        achieved = [r.achieved_accel_mps2 for r in mine]
        row[f"{name}_ramps"] = len(mine)
        row[f"{name}_accel_mps2"] = float(np.mean(achieved)) if mine else math.nan
        row[f"{name}_cycle_min_mps2"] = float(per_cycle.min()) if per_cycle.size else math.nan
        row[f"{name}_cycle_max_mps2"] = float(per_cycle.max()) if per_cycle.size else math.nan
    return row


def jobs(seeds: int, seconds: float, ideal: bool, params: dict) -> list[tuple]:
    """Every walk of the table."""
    out: list[tuple[Any, ...]] = []
    for mass in MASSES_KG:
        target = TOP_SPEED[mass][1]
        for seed in range(seeds):
            out.append(("top", mass, True, target, 0.0, None, None, seed, seconds, ideal, params))
        for froude in STEADY_FROUDE:
            speed = round(froude_speed_mps(mass, froude), 3)
            for seed in range(seeds):
                out.append(
                    ("steady", mass, True, speed, 0.0, None, None, seed, seconds, ideal, params)
                )
                if froude == COT_FROUDE and mass != 0.5:
                    out.append(
                        (
                            "steady",
                            mass,
                            False,
                            speed,
                            0.0,
                            None,
                            None,
                            seed,
                            seconds,
                            ideal,
                            params,
                        )
                    )
        low, high = RAMP_BOUNDS[mass]
        for accel in RAMP_ACCELS:
            start = low if accel > 0 else high
            for seed in range(seeds):
                out.append(
                    ("ramp", mass, True, start, accel, low, high, seed, seconds, ideal, params)
                )
    return out


def env_default_episode(seed: int) -> dict:
    """The env's default episode at ``accel_mps2=0.7`` (30 kg) under a zero action: whether
    it fell, its share of ramp time and ramp cycles, and the acceleration it achieved on
    its up and down ramps (``rollout.ramp_windows`` on the trunk's track, the info's
    ``x_position``: over the estimator's whole-cycle windows it moves as the centre of mass
    does) beside what a walker that follows the target speed exactly scores by the same
    estimator on the same ramps (on the target speed's own track: the holds are shorter
    than a cycle, so the windows reach into the neighbouring ramps and even a perfect
    tracker scores below 0.7), and the RMS ramp by ramp of the difference."""
    import gymnasium

    env = gymnasium.make("tendon_walker_env:TendonWalker-v0", accel_mps2=0.7)
    _, start = env.reset(seed=seed)
    walker = cast("TendonWalkerEnv", env.unwrapped)
    ctrl, dt_s = walker.controller, walker.dt
    zero = np.zeros(space_shape(walker.action_space), dtype=np.float32)
    on_ramp, cycle_ramp, cycles, steps, fell = 0, [], 0, 0, False
    current = []
    x_m, accel, cycle_ticks = [start["x_position"]], [ctrl.target_accel_mps2], []
    target_m = [start["x_position"]]  # the target speed's own track
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        steps += 1
        ramping = ctrl.target_accel_mps2 != 0.0
        on_ramp += ramping
        current.append(ramping)
        x_m.append(info["x_position"])
        target_m.append(target_m[-1] + info["target_velocity"] * dt_s)
        accel.append(ctrl.target_accel_mps2)
        if info["cycle_count"] > cycles:
            cycles = info["cycle_count"]
            cycle_ramp.append(np.mean(current) > 0.5)
            cycle_ticks.append(steps)
            current = []
        if terminated or truncated:
            fell = terminated
            break
    env.close()
    time_s, accel_mps2 = dt_s * np.arange(len(x_m)), np.array(accel)
    cycle_s = float(np.median(np.diff(time_s[cycle_ticks]))) if len(cycle_ticks) >= 2 else math.nan
    walked = ramp_windows(time_s, np.array(x_m), accel_mps2, cycle_s)
    exact = ramp_windows(time_s, np.array(target_m), accel_mps2, cycle_s)
    pairs = [  # (commanded, achieved, an exact tracker's) per complete ramp
        (accel_mps2[first], achieved, perfect)
        for (first, _, achieved), (_, _, perfect) in zip(walked, exact, strict=True)
        if math.isfinite(achieved)
    ]
    row = {
        "seed": seed,
        "fell": fell,
        "ramp_time_fraction": on_ramp / steps,
        "ramp_cycle_fraction": float(np.mean(cycle_ramp)) if cycle_ramp else math.nan,
        "cycles": cycles,
    }
    for name, sign in (("up", 1.0), ("down", -1.0)):
        mine = [(a, p) for commanded, a, p in pairs if commanded * sign > 0.0]
        row[f"{name}_ramps"] = len(mine)
        row[f"{name}_accel_mps2"] = float(np.mean([a for a, _ in mine])) if mine else math.nan
        row[f"{name}_perfect_accel_mps2"] = (
            float(np.mean([p for _, p in mine])) if mine else math.nan
        )
        row[f"{name}_error_ms_m2ps4"] = (  # mean square of achieved - exact, ramp by ramp
            float(np.mean([(a - p) ** 2 for a, p in mine])) if mine else math.nan
        )
    return row


def _fmt(value: float, digits: int = 2) -> str:
    return "nan" if not math.isfinite(value) else f"{value:.{digits}f}"


def _mark(ok: bool) -> str:
    return "**met**" if ok else "not met"


def summary_rows(runs: list[dict], env_runs: list[dict]) -> list[tuple[str, str, str, str]]:
    """(requirement, measured, met, falls) rows of the acceptance table."""
    rows = []

    def select(**kw):
        return [r for r in runs if all(r[k] == v for k, v in kw.items())]

    for mass in MASSES_KG:
        need, target = TOP_SPEED[mass]
        top = select(kind="top", mass_kg=mass)
        falls = sum(r["fell"] for r in top)
        speeds = [r["mean_last_mps"] for r in top]
        ok = falls == 0 and min(speeds) >= need
        rows.append(
            (
                f"top steady speed {mass:g} kg >= {need:g} m/s (target {target:g})",
                f"last-10-s mean {min(speeds):.2f}-{max(speeds):.2f} m/s",
                _mark(ok),
                f"{falls}/{len(top)}",
            )
        )
    for mass in MASSES_KG:
        steady = select(kind="steady", mass_kg=mass, tendons=True)
        falls = sum(r["fell"] for r in steady)
        errors = [r["mean_last_mps"] / r["target_mps"] - 1.0 for r in steady if not r["fell"]]
        worst = max(errors, key=abs) if errors else math.nan
        per_speed = []
        for speed in sorted({r["target_mps"] for r in steady}):
            mean = np.mean([r["mean_last_mps"] for r in steady if r["target_mps"] == speed])
            per_speed.append(f"{speed:.2f}->{mean:.2f}")
        ok = falls == 0 and abs(worst) <= STEADY_TOLERANCE
        rows.append(
            (
                f"steady tracking +-5 % at Froude 0.05-0.30, {mass:g} kg",
                f"worst {100 * worst:+.1f} %; mean per target: {', '.join(per_speed)} m/s",
                _mark(ok),
                f"{falls}/{len(steady)}",
            )
        )
    for mass in MASSES_KG:
        for accel in RAMP_ACCELS:
            # Both walks at +-|a| (they alternate) hold ramps of this direction.
            walks = [
                r for r in select(kind="ramp", mass_kg=mass) if abs(r["accel_mps2"]) == abs(accel)
            ]
            d = "up" if accel > 0 else "down"
            falls = sum(r["fell"] for r in walks)
            count = sum(r[f"{d}_ramps"] for r in walks)
            # The mean over every complete ramp of this direction.
            total = sum(r[f"{d}_accel_mps2"] * r[f"{d}_ramps"] for r in walks if r[f"{d}_ramps"])
            mean = total / count if count else math.nan
            lows = [r[f"{d}_cycle_min_mps2"] for r in walks]
            highs = [r[f"{d}_cycle_max_mps2"] for r in walks]
            low = np.nanmin(lows) if np.isfinite(lows).any() else math.nan
            high = np.nanmax(highs) if np.isfinite(highs).any() else math.nan
            if abs(accel) < 1.0:
                requirement = f"tracked within +-{TRACKED_TOLERANCE_MPS2:g}"
                ok = falls == 0 and abs(mean - accel) <= TRACKED_TOLERANCE_MPS2
            else:
                requirement = "|a| >= 1.0 without a fall"
                ok = falls == 0 and abs(mean) >= 1.0 and mean * accel > 0
            rows.append(
                (
                    f"ramp {accel:+g} m/s^2 {requirement}, {mass:g} kg",
                    f"ramp-averaged {_fmt(mean)} m/s^2 ({count} ramps); "
                    f"per cycle {_fmt(low)} ... {_fmt(high)}",
                    _mark(ok),
                    f"{falls}/{len(walks)}",
                )
            )
    steady_all = [r for r in runs if r["kind"] in ("steady", "top") and r["tendons"]]
    ramp_all = select(kind="ramp")
    for name, walks, limit in (
        ("steady", steady_all, FLIGHT_STEADY_MAX),
        ("ramps", ramp_all, FLIGHT_RAMP_MAX),
    ):
        flights = [r["flight_fraction"] for r in walks]
        worst = max(flights)
        means = {
            m: 100 * np.mean([r["flight_fraction"] for r in walks if r["mass_kg"] == m])
            for m in MASSES_KG
        }
        by_mass = ", ".join(f"{m:g} kg {value:.1f}" for m, value in means.items())
        rows.append(
            (
                f"flight < {100 * limit:g} % ({name})",
                f"worst walk {100 * worst:.1f} %; mean {by_mass} %",
                _mark(worst < limit),
                f"{sum(r['fell'] for r in walks)}/{len(walks)}",
            )
        )
    for mass in (30.0, 80.0):
        speed = round(froude_speed_mps(mass, COT_FROUDE), 3)
        on = select(kind="steady", mass_kg=mass, tendons=True, target_mps=speed)
        off = select(kind="steady", mass_kg=mass, tendons=False, target_mps=speed)
        # Paired by seed, over the seeds where neither walk fell: a fall's few metres make
        # its cost of transport several times a walk's and would decide the comparison.
        fell = {r["seed"] for r in on + off if r["fell"]}
        cot_on = float(np.mean([r["cost_of_transport"] for r in on if r["seed"] not in fell]))
        cot_off = float(np.mean([r["cost_of_transport"] for r in off if r["seed"] not in fell]))
        gain = 1.0 - cot_on / cot_off
        paired = f" ({len(on) - len(fell)} seeds where neither fell)" if fell else ""
        rows.append(
            (
                f"CoT <= {COT_MAX:g} at Froude {COT_FROUDE:g} ({speed:.2f} m/s), {mass:g} kg",
                f"{cot_on:.2f} with strings, {cot_off:.2f} without{paired}",
                _mark(cot_on <= COT_MAX),
                f"{sum(r['fell'] for r in on + off)}/{len(on + off)}",
            )
        )
        rows.append(
            (
                f"strings lower CoT >= {100 * COT_STRING_GAIN:g} %, {mass:g} kg",
                f"{100 * gain:+.1f} %",
                _mark(gain >= COT_STRING_GAIN),
                "",
            )
        )
    heavy = [r for r in steady_all if r["mass_kg"] == 80.0 and not r["fell"]]
    best_speed, best = math.nan, -math.inf
    general = math.nan
    for speed in sorted({r["target_mps"] for r in heavy}):
        at = [r for r in heavy if r["target_mps"] == speed]
        value = float(np.nanmean([r["recovery_ratio_cavagna"] for r in at]))
        if value > best:
            best_speed, best = speed, value
            general = float(np.nanmean([r["recovery_ratio"] for r in at]))
    rows.append(
        (
            f"Cavagna recovery >= {RECOVERY_MIN:g} at 80 kg, best steady speed",
            f"{best:.3f} at {best_speed:.2f} m/s (generalised, eqs. 1-4: {general:.3f})",
            _mark(best >= RECOVERY_MIN),
            "",
        )
    )
    if env_runs:
        time_fraction = np.mean([r["ramp_time_fraction"] for r in env_runs])
        cycle_fraction = np.mean([r["ramp_cycle_fraction"] for r in env_runs])
        falls = sum(r["fell"] for r in env_runs)
        rows.append(
            (
                "env default episode (30 kg, accel_mps2=0.7) >= 1/3 of cycles on ramps",
                f"{100 * cycle_fraction:.0f} % of cycles, {100 * time_fraction:.0f} % of time",
                _mark(cycle_fraction >= ENV_RAMP_FRACTION_MIN and falls == 0),
                f"{falls}/{len(env_runs)}",
            )
        )
        for name, accel in (("up", 0.7), ("down", -0.7)):
            count = sum(r[f"{name}_ramps"] for r in env_runs)

            def ramp_mean(key: str, name: str = name, count: int = count) -> float:
                weighted = [r[key] * r[f"{name}_ramps"] for r in env_runs if r[f"{name}_ramps"]]
                return sum(weighted) / count if count else math.nan

            mean, perfect = ramp_mean(f"{name}_accel_mps2"), ramp_mean(f"{name}_perfect_accel_mps2")
            rms = math.sqrt(ramp_mean(f"{name}_error_ms_m2ps4")) if count else math.nan
            rows.append(
                (
                    f"env default episode tracks its {accel:+g} m/s^2 ramps: ramp-averaged "
                    f"within +-{TRACKED_TOLERANCE_MPS2:g} of an exact tracker's",
                    f"{_fmt(mean)} m/s^2 against {_fmt(perfect)} ({count} ramps; ramp by ramp "
                    f"RMS {_fmt(rms)})",
                    _mark(falls == 0 and abs(mean - perfect) <= TRACKED_TOLERANCE_MPS2),
                    f"{falls}/{len(env_runs)}",
                )
            )
    return rows


def markdown(rows, seeds: int, seconds: float) -> str:
    met = sum(r[2] == "**met**" for r in rows)
    head = (
        f"Nominal controller alone, default sensors, {seeds} seeds x {seconds:g} s per case "
        f"(`python eval/speed_tracking.py --seeds {seeds} --seconds {seconds:g} --out "
        f"docs/figures`): {met} of {len(rows)} rows met.\n\n"
    )
    lines = ["| requirement | measured | | falls |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    return head + "\n".join(lines) + "\n"


def figure(runs: list[dict], path: Path) -> None:
    """Steady speed achieved vs target, ramp acceleration achieved vs target, flight."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    colors = {0.5: "tab:green", 30.0: "tab:blue", 80.0: "tab:red"}
    for mass in MASSES_KG:
        mine = [r for r in runs if r["mass_kg"] == mass and r["tendons"]]
        steady = [r for r in mine if r["kind"] in ("steady", "top")]
        t = np.array([r["target_mps"] for r in steady])
        v = np.array([r["mean_last_mps"] for r in steady])
        fell = np.array([r["fell"] for r in steady])
        axes[0].plot(t[~fell], v[~fell], "o", color=colors[mass], label=f"{mass:g} kg", ms=4)
        axes[0].plot(t[fell], v[fell], "x", color=colors[mass], ms=7)
        ramp = [r for r in mine if r["kind"] == "ramp"]
        a = np.array([s * abs(r["accel_mps2"]) for r in ramp for s in (1.0, -1.0)])
        got = np.array([r[f"{d}_accel_mps2"] for r in ramp for d in ("up", "down")])
        rf = np.array([r["fell"] for r in ramp for _ in (1, 2)])
        shift = {0.5: -0.04, 30.0: 0.0, 80.0: 0.04}[mass]
        axes[1].plot(a[~rf] + shift, got[~rf], "o", color=colors[mass], label=f"{mass:g} kg")
        axes[1].plot(a[rf] + shift, np.nan_to_num(got[rf]), "x", color=colors[mass], ms=7)
        flights = [100 * r["flight_fraction"] for r in steady + ramp]
        kinds = [0 if r["kind"] != "ramp" else 1 for r in steady + ramp]
        jitter = np.linspace(-0.15, 0.15, len(flights)) + shift * 3
        axes[2].plot(np.array(kinds) + jitter, flights, "o", color=colors[mass], ms=3)
    top = max(r["target_mps"] for r in runs)
    axes[0].plot([0, top], [0, top], "k:", lw=1)
    axes[0].set(xlabel="target speed [m/s]", ylabel="last-10-s mean speed [m/s]")
    axes[0].set_title("steady walks (x: fell)")
    axes[0].legend()
    axes[1].plot([-1.3, 1.3], [-1.3, 1.3], "k:", lw=1)
    axes[1].fill_between([-1.3, 1.3], [-1.45, 1.15], [-1.15, 1.45], color="0.9")
    axes[1].set(xlabel="target acceleration [m/s^2]", ylabel="ramp-averaged achieved [m/s^2]")
    axes[1].set_title("ramps, cycle-averaged speed (x: fell)")
    axes[2].axhline(100 * FLIGHT_STEADY_MAX, color="k", ls=":", lw=1)
    axes[2].axhline(100 * FLIGHT_RAMP_MAX, color="k", ls="--", lw=1)
    axes[2].set_xticks([0, 1], ["steady", "ramps"])
    axes[2].set(ylabel="flight [% of physics steps]")
    axes[2].set_title("flight (limits 2 % / 5 %)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
