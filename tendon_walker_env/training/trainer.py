"""Train one PPO run of a residual policy on TendonWalker into a run directory.

:func:`train` is the one entry point: ``train/ppo.py`` calls it with the command line's
config, a Ray Tune trial with its trial's config (it runs in a worker thread: signal
handling is then left to Tune, and ``on_evaluation`` reports to it).  The env stack, inside
out: ``gymnasium.make(env_id, **env_kwargs)`` (with its ``TimeLimit``), the per-episode
metrics (``metrics.EpisodeMetricsWrapper``), SB3's ``Monitor``; several envs in one process
(``DummyVecEnv``) or one per process (``SubprocVecEnv``); or the suite's
``vec_env.WalkerVecEnv``, which returns the same as the in-process stack without its wrappers,
by default split over one process per core (``vec_env.ParallelWalkerVecEnv``);
``VecNormalize`` on observations and rewards (the suite's ``vec_normalize.WalkerVecNormalize``,
SB3's numbers with a compiled training step), whose statistics are saved beside every
checkpoint.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import torch
from stable_baselines3.common.callbacks import CallbackList, ProgressBarCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from tendon_walker_env.config.train import ENV_FLAG_KEYWORDS, TrainConfig
from tendon_walker_env.evaluation.evaluator import (
    Evaluation,
    Evaluator,
    check_recorded_layout,
    make_env,
)
from tendon_walker_env.runs import (
    checkpoints,
    config_file,
    files,
    layout,
    locking,
    metadata,
    results,
)
from tendon_walker_env.runs import run_dir as rd
from tendon_walker_env.runs.model import (  # noqa: F401 - policy_kwargs re-exported
    distribution_checks,
    make_ppo,
    policy_kwargs,
)
from tendon_walker_env.runs.vec_normalize import WalkerVecNormalize
from tendon_walker_env.training.callbacks import (
    EpisodeMetricsCallback,
    PeriodicTasks,
    StopRequest,
)
from tendon_walker_env.training.vec_env import (
    ParallelWalkerVecEnv,
    WalkerVecEnv,
    sigint_ignored,
)

SUMMARY_METRICS = ("return", "fell", "cost_of_transport", "recovery_ratio", "tracking_rms_rad")
"""Metrics of the best evaluation in the final summary line."""


# --------------------------------------------------------------------------- building blocks
def _monitored_env(env_id: str, env_kwargs: dict[str, Any]) -> gymnasium.Env:
    return Monitor(make_env(env_id, env_kwargs, pass_info=False))


def make_training_env(config: TrainConfig, *, seed: int) -> VecEnv:
    """``config.n_envs`` monitored envs with per-episode metrics, as ``config.vec_env`` asks;
    env ``i`` first resets with seed ``seed + i``.  Not yet normalised (:func:`normalize`)."""
    venv: VecEnv
    if config.vec_env == "parallel":
        venv = ParallelWalkerVecEnv(config.env_id, dict(config.env_kwargs), config.n_envs)
    elif config.vec_env == "inline":
        venv = WalkerVecEnv(config.env_id, dict(config.env_kwargs), config.n_envs)
    else:
        factories: list[Callable[[], gymnasium.Env]] = [
            functools.partial(_monitored_env, config.env_id, dict(config.env_kwargs))
            for _ in range(config.n_envs)
        ]
        if config.vec_env == "subproc":
            with sigint_ignored():
                venv = SubprocVecEnv(factories, start_method="fork")
        else:
            venv = DummyVecEnv(factories)
    venv.seed(seed)
    return venv


def make_evaluator(config: TrainConfig) -> Evaluator:
    """The periodic evaluation's episodes: seeds ``eval_seed ... + eval_episodes - 1``, in
    lockstep in this process (its 5 episodes gain nothing from the worker processes: a vector
    step of 3 envs and a pipe round trip costs what 5 envs cost here)."""
    seeds = range(config.eval_seed, config.eval_seed + config.eval_episodes)
    return Evaluator(config.env_id, config.env_kwargs, seeds)


def normalize(venv: VecEnv, config: TrainConfig, *, compiled: bool = True) -> VecNormalize:
    """Fresh ``VecNormalize`` statistics around ``venv`` as ``config`` asks (always a
    VecNormalize, possibly normalising nothing, so every checkpoint has statistics): the
    suite's ``vec_normalize.WalkerVecNormalize``, whose training step is compiled, or with
    ``compiled=False`` SB3's own (the same numbers, slower)."""
    return (WalkerVecNormalize if compiled else VecNormalize)(
        venv,
        training=True,
        norm_obs=config.normalize_observations,
        norm_reward=config.normalize_rewards,
        clip_obs=config.clip_observations,
        clip_reward=config.clip_rewards,
        gamma=config.ppo.gamma,
    )


# --------------------------------------------------------------------------- summary
@dataclass(frozen=True)
class TrainSummary:
    """What one call of :func:`train` did.

    Attributes:
        run_dir: The run directory.
        status: ``"finished"`` (``final/`` written) or ``"interrupted"`` (a checkpoint written
            at Ctrl-C / SIGTERM; resume to continue).
        steps: The run's step count now; ``session_steps`` of them in this call.
        wall_time_s: Wall time of this call [s]; ``fps`` = session_steps / wall_time_s.
        best: The evaluation of ``best/`` (None if there is none).
        last: This call's last evaluation (None if it made none).
    """

    run_dir: Path
    status: str
    steps: int
    session_steps: int
    wall_time_s: float
    fps: float
    best: Evaluation | None
    last: Evaluation | None

    def line(self) -> str:
        """The one-line summary printed at the end of training."""
        minutes, seconds = divmod(round(self.wall_time_s), 60)
        text = (
            f"{self.status}: {self.steps:,} steps ({self.session_steps:,} in this session) in "
            f"{minutes}m{seconds:02d}s, {self.fps:.0f} steps/s"
        )
        if self.best is not None:
            n = len(self.best.seeds)
            p, q = self.best.policy, self.best.nominal
            parts = [f"{m} {p[m]:.3g} vs {q[m]:.3g}" for m in SUMMARY_METRICS if m != "fell"]
            parts.append(f"falls {round(p['fell'] * n)}/{n} vs {round(q['fell'] * n)}/{n}")
            text += f"; best evaluation ({self.best.steps:,} steps), policy vs nominal: "
            text += ", ".join(parts)
        return text + f"; run directory {self.run_dir}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "run_dir": str(self.run_dir),
            "status": self.status,
            "steps": self.steps,
            "session_steps": self.session_steps,
            "wall_time_s": self.wall_time_s,
            "fps": self.fps,
            "best": None if self.best is None else self.best.to_dict(),
            "last": None if self.last is None else self.last.to_dict(),
            "line": self.line(),
        }


# --------------------------------------------------------------------------- train
def train(
    config: TrainConfig,
    run_dir: Path | str,
    *,
    resume: bool = False,
    overwrite: bool = False,
    command: Sequence[str] | None = None,
    progress_bar: bool = False,
    verbose: int = 1,
    on_evaluation: Callable[[Evaluation, Path | None], None] | None = None,
) -> TrainSummary:
    """Train ``config`` into ``run_dir`` (layout: :mod:`runs.layout`) and return what was done.

    Args:
        config: The run.  On resume it must equal the stored ``config.yaml`` except for
            ``total_timesteps``, which may change (and is then stored).
        run_dir: Where the run lives.
        resume: Continue the run in ``run_dir`` from its latest complete checkpoint (same step
            counter, VecNormalize statistics and TensorBoard curves); a ``run_dir`` that does
            not exist or is empty is started, and a run whose ``final/`` already has
            ``total_timesteps`` steps is returned as it is (what a restarted Tune trial needs).
        overwrite: Replace an existing run directory (never another kind of directory).
            Without it and without ``resume``, an existing ``run_dir`` is an error.
        command: The command line to record (None: a call from Python).
        progress_bar: Show SB3's progress bar (steps, rate, time left).
        verbose: 1 prints a start line and one line per evaluation; 0 prints nothing.
        on_evaluation: Called after every periodic evaluation with it and the checkpoint
            written at the same step, if any.

    The first SIGINT or SIGTERM (in the main thread) stops training at the next env step and
    writes a checkpoint with its statistics; a second one raises ``KeyboardInterrupt`` at
    once, leaving the run as its last complete checkpoint.  Raises ``ValueError`` (or
    ``layout.RunDirError``) before writing anything for a bad config or run directory, for
    a run whose recorded env layout or nominal settings differ from this version's, and for a
    run another training holds (its ``.lock``, held for the whole call).  A write that fails
    (``OSError``, e.g. a full disk) raises ``layout.RunDirWriteError``, one line naming the
    file; the run keeps its last complete checkpoint.
    """
    run_dir = Path(run_dir)
    _check_device(config.device)
    torch.set_num_threads(config.torch_threads)
    if resume and (done := _completed(config, run_dir)) is not None:
        return done
    config, start, held = _prepare(config, run_dir, resume=resume, overwrite=overwrite)
    try:
        with distribution_checks(config.check_distributions):
            return _train_locked(
                config, run_dir, start, command, progress_bar, verbose, on_evaluation
            )
    except OSError as err:
        if isinstance(err, layout.RunDirWriteError):
            raise
        raise layout.RunDirWriteError(_write_error_line(run_dir, err)) from None
    finally:
        held.release()


def _write_error_line(run_dir: Path, err: OSError) -> str:
    """One line for a failed write: the file, the reason, what the run keeps."""
    where = f"{err.filename}: " if err.filename else ""
    reason = err.strerror or str(err)
    if err.errno == errno.ENOSPC:
        reason = "no space left on device"
    try:
        entries = checkpoints.list_checkpoints(run_dir)
    except OSError:
        entries = []
    keeps = (
        f"the run keeps its last complete checkpoint {entries[-1].path} "
        f"({entries[-1].steps:,} steps); free space and resume with --resume {run_dir}"
        if entries
        else f"the run {run_dir} has no complete checkpoint yet"
    )
    return f"writing the run failed: {where}{reason}; {keeps}"


def _train_locked(
    config: TrainConfig,
    run_dir: Path,
    start: Path | None,
    command: Sequence[str] | None,
    progress_bar: bool,
    verbose: int,
    on_evaluation: Callable[[Evaluation, Path | None], None] | None,
) -> TrainSummary:
    start_steps = 0 if start is None else checkpoints.read_manifest(start)["steps"]
    metadata.record_session(run_dir, command, start_steps)
    venv = make_training_env(config, seed=config.seed + start_steps)
    if start is None:
        statistics = normalize(venv, config)
        model = make_ppo(config, statistics)
    else:
        loaded = checkpoints.load_checkpoint(start, env=venv, device=config.device, config=config)
        model, statistics = loaded.model, loaded.statistics
        statistics.training = True
        model.set_random_seed(config.seed + start_steps)
    _wait_past_event_files(run_dir / layout.TB_DIR)
    logger = configure(str(run_dir / layout.TB_DIR), ["tensorboard"])
    model.set_logger(logger)
    evaluator = make_evaluator(config)
    best = _stored_best(run_dir)
    stop = StopRequest()
    tasks = PeriodicTasks(
        run_dir=run_dir,
        evaluator=evaluator,
        checkpoint_every_steps=config.checkpoint_every_steps,
        eval_every_steps=config.eval_every_steps,
        best_metric=config.best_metric,
        best_score=-math.inf if best is None else best.score(config.best_metric),
        evaluations=_evaluations_until(run_dir, start_steps),
        stop=stop,
        on_evaluation=on_evaluation,
        background=config.eval_background,
        verbose=verbose,
    )
    callbacks = [EpisodeMetricsCallback(), tasks]
    if progress_bar:
        callbacks.append(ProgressBarCallback())
    if verbose:
        print(_start_line(config, run_dir, start_steps), flush=True)
    started = time.monotonic()
    try:
        with _stop_on_signals(stop, verbose):
            model.learn(
                config.total_timesteps - start_steps,
                callback=CallbackList(callbacks),
                reset_num_timesteps=False,
            )
            tasks.collect(wait=True)
            if stop:
                # The rollout in progress is dropped: count only the steps trained on.
                model.num_timesteps = tasks.rollout_start_steps
                name = (
                    f"{layout.CHECKPOINTS_DIR}/{checkpoints.checkpoint_name(model.num_timesteps)}"
                )
                tasks.save(name, "interrupt", {"signal": stop.reason})
                status = "interrupted"
            else:
                if tasks.last is None or tasks.last.steps != model.num_timesteps:
                    tasks.evaluate()
                tasks.save(layout.FINAL_DIR, "final")
                status = "finished"
    finally:
        venv.close()
        evaluator.close()
        tasks.close()
        logger.close()
    wall = time.monotonic() - started
    session_steps = model.num_timesteps - start_steps
    summary = TrainSummary(
        run_dir=run_dir,
        status=status,
        steps=model.num_timesteps,
        session_steps=session_steps,
        wall_time_s=wall,
        fps=session_steps / wall if wall > 0 else 0.0,
        best=tasks.best or best,
        last=tasks.last,
    )
    results.write_summary(run_dir, summary.to_dict())
    return summary


def _wait_past_event_files(tb_dir: Path) -> None:
    """Wait until this session's TensorBoard event files will sort after the earlier ones.

    TensorBoard reads a directory's event files in name order, and a name starts with the
    whole second it was made in, then a per-process counter that sorts as text (``...9``
    after ``...10``): a session resumed within the second its predecessor started in could be
    read before it.  At most a second's wait, only then."""
    stamps = [
        int(part)
        for path in tb_dir.rglob("events.out.tfevents.*")
        if (part := path.name.split(".")[3]).isdigit()
    ]
    if stamps:
        while int(time.time()) <= max(stamps):
            time.sleep(0.05)


def _prepare(
    config: TrainConfig, run_dir: Path, *, resume: bool, overwrite: bool
) -> tuple[TrainConfig, Path | None, locking.RunLock]:
    """Check everything, then create or reopen ``run_dir``: (the config, the checkpoint to
    start from or None, the run's lock, held).  Nothing is written before every check has
    passed (and the lock is taken)."""
    env_layout = _probe_env(config)
    if resume and layout.is_run_dir(run_dir):
        stored = config_file.load_config(run_dir)
        mine = config.replace(total_timesteps=stored.total_timesteps).to_dict()
        theirs = stored.to_dict()
        differ = sorted(k for k in mine if mine[k] != theirs[k])
        if differ:
            raise ValueError(
                f"the config to resume differs from {run_dir / layout.CONFIG_FILE} in: "
                f"{', '.join(differ)} (only total_timesteps may change on resume)"
            )
        check_recorded_layout(run_dir, stored, env_layout)
        held = locking.lock(run_dir)
        try:
            files.remove_leftovers(run_dir)
            entries = checkpoints.list_checkpoints(run_dir)
            start = entries[-1].path if entries else None
            if start is None:  # a damaged manifest is an error, not a fresh start
                steps = sorted((run_dir / layout.CHECKPOINTS_DIR).glob("step_*"))
                for path in [*steps, run_dir / layout.FINAL_DIR]:
                    if (path / layout.MANIFEST_FILE).exists():
                        checkpoints.read_manifest(path)
            if start is not None:
                # a corrupt checkpoint is an error before any write
                checkpoints.load_checkpoint(start, config=stored)
            if config.total_timesteps != stored.total_timesteps:
                files.atomic_write_text(
                    run_dir / layout.CONFIG_FILE, config_file.dump_config(config)
                )
        except BaseException:
            held.release()
            raise
        return config, start, held
    incomplete = layout.is_incomplete_run_dir(run_dir)
    if (
        resume
        and not incomplete
        and run_dir.exists()
        and (not run_dir.is_dir() or any(run_dir.iterdir()))
    ):
        layout.check_run_dir(run_dir)  # names what is missing
    held = rd.create(run_dir, config, env_layout, overwrite=overwrite or resume)
    return config, None, held


def _completed(config: TrainConfig, run_dir: Path) -> TrainSummary | None:
    """The summary of a run in ``run_dir`` that already has ``config.total_timesteps`` steps
    in ``final/`` (nothing to do, nothing written: a restarted Tune trial may ask), else None."""
    if not layout.is_run_dir(run_dir):
        return None
    try:
        steps = int(checkpoints.read_manifest(run_dir / layout.FINAL_DIR)["steps"])
    except layout.RunDirError:
        return None
    if steps < config.total_timesteps:
        return None
    return TrainSummary(
        run_dir=run_dir,
        status="finished",
        steps=steps,
        session_steps=0,
        wall_time_s=0.0,
        fps=0.0,
        best=_stored_best(run_dir),
        last=None,
    )


def _probe_env(config: TrainConfig) -> dict[str, Any]:
    """Build the task once (the env's own checks, e.g. a speed beyond a walk) and return its
    layout for the metadata."""
    env = make_env(config.env_id, config.env_kwargs)
    try:
        return metadata.env_layout(env)
    finally:
        env.close()


def _stored_best(run_dir: Path) -> Evaluation | None:
    try:
        manifest = checkpoints.read_manifest(run_dir / layout.BEST_DIR)
    except layout.RunDirError:
        return None
    return Evaluation.from_dict(manifest["evaluation"]) if "evaluation" in manifest else None


def _evaluations_until(run_dir: Path, steps: int) -> list[dict[str, Any]]:
    """Rows of ``evaluations.csv`` up to ``steps`` (later ones belong to a session whose
    checkpoint was lost, and are dropped with it)."""
    rows = []
    for row in results.read_evaluations(run_dir):
        if int(row["steps"]) <= steps:
            rows.append({k: int(v) if k == "steps" else _number(v) for k, v in row.items()})
    return rows


def _number(text: str | None) -> float:
    """A CSV cell as a float; empty (a metric the row's training did not record) is NaN."""
    return float(text) if text else math.nan


def _check_device(device: str) -> None:
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device={device!r}: torch sees no CUDA device here; use 'cpu'")


def _start_line(config: TrainConfig, run_dir: Path, start_steps: int) -> str:
    env = config.env_kwargs
    task = ", ".join(f"{flag} {env[keyword]}" for flag, keyword in ENV_FLAG_KEYWORDS.items())
    verb = f"resuming at {start_steps:,} steps" if start_steps else "training"
    return (
        f"{verb}: {config.env_id} ({task}) to {config.total_timesteps:,} steps, "
        f"{config.n_envs} envs ({config.vec_env}), seed {config.seed}, into {run_dir}"
    )


@contextlib.contextmanager
def _stop_on_signals(stop: StopRequest, verbose: int) -> Iterator[None]:
    """First SIGINT/SIGTERM: request a stop; second: ``KeyboardInterrupt``.  Only in the main
    thread (elsewhere, e.g. in a Tune worker thread, signals are the host's business)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if stop:
            raise KeyboardInterrupt
        stop.set(signal.Signals(signum).name)
        if verbose:
            print(
                f"\n{signal.Signals(signum).name}: stopping at the next step and saving a "
                "checkpoint (press Ctrl-C again to quit at once; the run stays loadable)",
                file=sys.stderr,
                flush=True,
            )

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
