"""SB3 callbacks of a training run: per-episode TensorBoard metrics, periodic checkpoints and
evaluations (policy and nominal on the same seeds, ``best/``), and a stop on request.

TensorBoard tags, beside SB3's own (``rollout/``, ``train/``, ``time/``):

- ``episode/<metric>``: mean over the training episodes that ended in the rollout of each
  :data:`config.goals.METRIC_GOALS` metric and each ``reward_*`` term's episode sum;
- ``eval/<metric>``: the periodic deterministic evaluation's means, the policy's in the
  run's own event files (``RUN_DIR/tb``) and the nominal controller's, on the same seeds,
  under the same tag in a second TensorBoard run, ``RUN_DIR/tb/nominal``: TensorBoard
  colours by run, so every chart ``eval/<metric>`` shows the policy and the nominal in two
  colours (run ``.`` and run ``nominal`` with ``--logdir RUN_DIR/tb``);
- ``eval_policy_minus_nominal/<metric>``: the policy's mean minus the nominal's; the
  custom-scalars layout (the "Custom Scalars" tab) titles each metric's chart with which
  sign is better, one chart per metric (anchored tag patterns, so ``recovery_ratio`` does
  not also match ``recovery_ratio_cavagna``).

``episode/return`` is the mean return of the training episodes that ended in the last
rollout (stochastic actions, the episodes of this rollout only); SB3's
``rollout/ep_rew_mean`` is the mean over its window of the last 100 training episodes, so
the two differ while the return changes (by up to a thousand early in a run); ``eval/return``
is the deterministic policy's.

Periodic work happens at the start of a rollout, when the policy has been updated on every
step counted so far, so a checkpoint's step count is exactly what it was trained on.
"""

from __future__ import annotations

import functools
import math
import re
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import TensorBoardOutputFormat

from tendon_walker_env.config.goals import METRIC_GOALS
from tendon_walker_env.evaluation.evaluator import Evaluation, Evaluator, policy_act
from tendon_walker_env.runs import checkpoints, layout, results
from tendon_walker_env.tasks.metrics import EPISODE_METRICS_KEY
from tendon_walker_env.training import background as bg

EVAL, EVAL_GAIN, EPISODE = ("eval", "eval_policy_minus_nominal", "episode")
"""TensorBoard tag prefixes."""
NOMINAL_RUN = "nominal"
"""The TensorBoard run (a directory under the run's event files) of the nominal controller's
evaluations."""
GOAL_TEXT = {"max": "higher is better", "min": "lower is better", None: "reported"}


class EpisodeMetricsCallback(BaseCallback):
    """Records ``episode/<metric>`` from ``info["episode_metrics"]`` of every finished
    training episode (means over the rollout; NaN values are skipped)."""

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            metrics = info.get(EPISODE_METRICS_KEY) if done else None
            for key, value in (metrics or {}).items():
                if math.isfinite(value):
                    self.logger.record_mean(f"{EPISODE}/{key}", value)
        return True


class StopRequest:
    """A flag set from a signal handler or another thread; training stops at the next step."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.reason = ""

    def set(self, reason: str) -> None:
        self.reason = reason
        self._event.set()

    def __bool__(self) -> bool:
        return self._event.is_set()


class PeriodicTasks(BaseCallback):
    """Checkpoints every ``checkpoint_every_steps``, evaluates every ``eval_every_steps`` (and
    at step 0 of a new run), keeps ``best/``, and stops training when ``stop`` is set.

    Args:
        run_dir: The run directory.
        evaluator: Runs the policy and the nominal controller on the evaluation seeds.
        checkpoint_every_steps, eval_every_steps: Periods [env steps].
        best_metric: Evaluation metric that picks ``best/``.
        best_score: Score of the current ``best/`` (``Evaluation.score``), -inf if none.
        evaluations: Rows of ``evaluations.csv`` so far (appended to and rewritten).
        stop: When set, ``_on_step`` returns False and SB3 ends ``learn``.
        on_evaluation: Called with each evaluation and the checkpoint written at the same
            step, if any (e.g. to report to Ray Tune), when the evaluation is recorded.
        background: Run the periodic evaluations in a forked child at the lowest priority
            while training goes on (:meth:`evaluate`); each is recorded at the first rollout
            start after it finishes, or at :meth:`collect`.
        verbose: Print one line per evaluation.
    """

    def __init__(
        self,
        *,
        run_dir: Path,
        evaluator: Evaluator,
        checkpoint_every_steps: int,
        eval_every_steps: int,
        best_metric: str,
        best_score: float,
        evaluations: list[dict[str, Any]],
        stop: StopRequest,
        on_evaluation: Callable[[Evaluation, Path | None], None] | None = None,
        background: bool = False,
        verbose: int = 1,
    ) -> None:
        super().__init__(verbose)
        self.run_dir = Path(run_dir)
        self.evaluator = evaluator
        self.checkpoint_every_steps = checkpoint_every_steps
        self.eval_every_steps = eval_every_steps
        self.best_metric = best_metric
        self.best_score = best_score
        self.best: Evaluation | None = None
        self.last: Evaluation | None = None
        self.evaluations = evaluations
        self.stop = stop
        self.on_evaluation = on_evaluation
        self.background = background
        self._pending: tuple[bg.Forked, Path | None, float] | None = None
        self.rollout_start_steps = 0
        self._started = time.monotonic()
        self._nominal_writer: Any = None

    def _on_training_start(self) -> None:
        steps = self.model.num_timesteps
        self.rollout_start_steps = steps
        self._next_checkpoint = _next_multiple(steps, self.checkpoint_every_steps)
        self._next_eval = 0 if steps == 0 else _next_multiple(steps, self.eval_every_steps)
        self._write_layout()

    def _on_rollout_start(self) -> None:
        self.collect(wait=False)
        steps = self.model.num_timesteps
        self.rollout_start_steps = steps
        checkpoint = None
        if steps >= self._next_checkpoint:
            checkpoint = self.save(
                layout.CHECKPOINTS_DIR + "/" + checkpoints.checkpoint_name(steps), "periodic"
            )
            self._next_checkpoint = _next_multiple(steps, self.checkpoint_every_steps)
        if steps >= self._next_eval:
            self.evaluate(checkpoint, background=self.background)
            self._next_eval = _next_multiple(steps, self.eval_every_steps)

    def _on_step(self) -> bool:
        return not self.stop

    def save(self, name: str, reason: str, extra: dict[str, Any] | None = None) -> Path:
        """Checkpoint the model and its statistics as ``run_dir/name``."""
        return checkpoints.save_checkpoint(
            self.run_dir / name,
            self.model,
            self.model.get_vec_normalize_env(),
            reason=reason,
            extra=extra,
        )

    def evaluate(
        self, checkpoint: Path | None = None, *, background: bool = False
    ) -> Evaluation | None:
        """Evaluate the policy as it is now, update ``best/``, then record the result
        (TensorBoard, ``evaluations.csv``, the printed line, the hook).

        With ``background`` the episodes run in a forked child at the lowest priority
        (:mod:`.background`) while training goes on, and the result is recorded by a later
        :meth:`collect`; this returns None.  The child is a copy of this process at the call,
        so the result and the choice of ``best/`` are the same either way.  Evaluations are
        recorded in order: an earlier one still running is waited for first, so the child
        compares against every earlier score.
        """
        self.collect(wait=True)
        act = policy_act(self.model.policy, self.model.get_vec_normalize_env())
        steps = self.model.num_timesteps
        session_time_s = round(time.monotonic() - self._started, 3)
        job = functools.partial(self._evaluate_and_keep_best, act, steps)
        if background and bg.AVAILABLE:
            forked = bg.start(job, f"the evaluation at {steps:,} steps")
            self._pending = (forked, checkpoint, session_time_s)
            return None
        result, better = job()
        return self._record(result, better, checkpoint, session_time_s)

    def collect(self, *, wait: bool) -> None:
        """Record the background evaluation if it has finished (with ``wait``: once it has);
        its error, if it raised, is raised here."""
        if self._pending is None:
            return
        forked, checkpoint, session_time_s = self._pending
        if not wait and not forked.done():
            return
        self._pending = None
        result, better = forked.result()
        self._record(result, better, checkpoint, session_time_s)

    def _evaluate_and_keep_best(self, act: Any, steps: int) -> tuple[Evaluation, bool]:
        """The evaluation, and whether it beat ``best_score`` (then it is saved as ``best/``)."""
        result = self.evaluator.evaluate(act, steps)
        score = result.score(self.best_metric)
        better = math.isfinite(score) and score > self.best_score
        if better:
            self.save(
                layout.BEST_DIR,
                "best",
                {"evaluation": result.to_dict(), "best_metric": self.best_metric},
            )
        return result, better

    def _record(
        self, result: Evaluation, better: bool, checkpoint: Path | None, session_time_s: float
    ) -> Evaluation:
        self.evaluator.keep_nominal(result.nominal_episodes)
        self.last = result
        if better:
            self.best_score, self.best = result.score(self.best_metric), result
        # Straight into the event files at the evaluation's own step: SB3's logger may hold
        # values of a later step, which its dump would write at this one.
        for writer in self._writers():
            for key, value in result.policy.items():
                writer.add_scalar(f"{EVAL}/{key}", value, result.steps)
                nominal_value = result.nominal.get(key, math.nan)
                writer.add_scalar(f"{EVAL_GAIN}/{key}", value - nominal_value, result.steps)
            writer.flush()
        if self._nominal_writer is not None:
            for key in result.policy:
                value = result.nominal.get(key, math.nan)
                self._nominal_writer.add_scalar(f"{EVAL}/{key}", value, result.steps)
            self._nominal_writer.flush()
        row = {"steps": result.steps, "session_time_s": session_time_s}
        row.update({f"policy_{k}": v for k, v in result.policy.items()})
        row.update({f"nominal_{k}": v for k, v in result.nominal.items()})
        self.evaluations.append(row)
        results.write_evaluations(self.run_dir, self.evaluations)
        if self.verbose:
            print(result.line(), flush=True)
        if self.on_evaluation is not None:
            self.on_evaluation(result, checkpoint)
        return result

    def _writers(self) -> list[Any]:
        """The TensorBoard writers of the logger (the policy's run)."""
        return [
            output.writer
            for output in self.logger.output_formats
            if isinstance(output, TensorBoardOutputFormat)
        ]

    def _write_layout(self) -> None:
        """Open the nominal controller's TensorBoard run beside the policy's and write the
        custom-scalars layout: one chart per metric, policy and nominal in it, titled with
        which way is better, and one chart per metric of the difference."""
        from torch.utils.tensorboard import SummaryWriter

        both, gains = {}, {}
        for metric, goal in METRIC_GOALS.items():
            title = f"{metric} ({GOAL_TEXT[goal]})"
            both[title] = ["Multiline", [f"^{EVAL}/{re.escape(metric)}$"]]
            gains[f"{metric}: policy - nominal ({GOAL_TEXT[goal]})"] = [
                "Multiline",
                [f"^{EVAL_GAIN}/{re.escape(metric)}$"],
            ]
        for writer in self._writers():
            writer.add_custom_scalars({"policy vs nominal": both, "policy minus nominal": gains})
            if self._nominal_writer is None:
                log_dir = Path(writer.log_dir) / NOMINAL_RUN
                self._nominal_writer = SummaryWriter(log_dir=str(log_dir))

    def close(self) -> None:
        """Stop a background evaluation still running (unrecorded: call :meth:`collect` first
        to keep it) and close the nominal controller's TensorBoard run."""
        if self._pending is not None:
            self._pending[0].kill()
            self._pending = None
        if self._nominal_writer is not None:
            self._nominal_writer.close()
            self._nominal_writer = None


def _next_multiple(steps: int, period: int) -> int:
    """The smallest multiple of ``period`` greater than ``steps``."""
    return (steps // period + 1) * period
