"""A seed's evaluation is the same numbers whether it runs alone or beside other seeds, in
one worker or two: the held-out table's episodes (``evaluate_run``), the suite's episodes
and cycles (``eval/evaluate.py``, ``eval/recovery_curves.py``) and the robustness walks.
The policy is the committed benchmark run's ``best/`` checkpoint."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from tendon_walker_env import ENV_ID
from tendon_walker_env.evaluation import evaluator as evaluation
from tendon_walker_env.evaluation import robustness as rb
from tendon_walker_env.evaluation import suite

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "docs" / "runs" / "bench_accel0.7_seed0"
SEEDS = evaluation.held_out_seeds(3)
STEPS = 300  # 6 s: a last-bit change of an action has long made another walk by then
BATCHES = (SEEDS, *((seed,) for seed in SEEDS), (SEEDS[2], SEEDS[0]))
"""The three seeds together, each alone, and two of them in the other order."""


def _exact(metrics: Mapping[str, Any]) -> dict[str, str]:
    """Every number of ``metrics`` as its exact hex form (NaN equal to NaN), the rest as is."""
    return {
        key: float(value).hex() if isinstance(value, float | int) else str(value)
        for key, value in metrics.items()
    }


def _by_seed(rows: Iterable[Mapping[str, Any]], drop: tuple[str, ...] = ()) -> dict:
    """Each seed's rows, exactly (:func:`_exact`), ``drop`` columns left out; asserts that
    every batch the seed ran in gave the same rows."""
    seen: dict[Any, list[dict[str, str]]] = {}
    for row in rows:
        seed = int(row["seed"])
        seen.setdefault(seed, []).append(_exact({k: v for k, v in row.items() if k not in drop}))
    return seen


def _check_same(per_batch: list[dict[int, list[dict[str, str]]]]) -> dict:
    """The rows of each seed, asserted equal over every batch that ran it."""
    first: dict[int, list[dict[str, str]]] = {}
    for rows in per_batch:
        for seed, seed_rows in rows.items():
            first.setdefault(seed, seed_rows)
            assert seed_rows == first[seed], f"seed {seed} differs between batches"
    assert sorted(first) == list(SEEDS)
    return first


@pytest.fixture(scope="module")
def checkpoint():
    return evaluation.load_run(RUN, "best")


@pytest.mark.parametrize("threads", [1, 2])
def test_policy_act_gives_each_row_the_action_of_that_observation_alone(checkpoint, threads):
    _, loaded = checkpoint
    act = evaluation.checkpoint_act(loaded)
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        observations = np.random.default_rng(0).normal(0.0, 2.0, (7, 47))
        alone = np.concatenate(
            [
                loaded.model.policy.predict(
                    loaded.statistics.normalize_obs(observations[i : i + 1]), deterministic=True
                )[0]
                for i in range(len(observations))
            ]
        )
        together = act(observations)
        assert together.dtype == alone.dtype and together.shape == (7, 10)
        np.testing.assert_array_equal(together, alone)
        np.testing.assert_array_equal(act(observations[[4, 1]]), alone[[4, 1]])
    finally:
        torch.set_num_threads(before)


def test_a_held_out_episode_is_the_same_alone_or_beside_other_seeds():
    """``evaluate_run`` (``train/heldout.py``'s episodes): three seeds together, each alone
    and two in the other order give each seed the same metrics, policy and nominal."""
    per_batch = []
    for seeds in BATCHES:
        result = evaluation.evaluate_run(RUN, "best", seeds)
        rows = [
            {"controller": name, "seed": seed, **episode}
            for name, episodes in (
                ("policy", result.policy_episodes),
                ("nominal", result.nominal_episodes),
            )
            for seed, episode in zip(result.seeds, episodes, strict=True)
        ]
        per_batch.append(_by_seed(rows))
    rows = _check_same(per_batch)
    # Not a trivial equality: the seeds walk differently.
    cot = {s: r[0]["cost_of_transport"] for s, r in rows.items()}
    assert len(set(cot.values())) == len(SEEDS)


def test_suite_episodes_and_cycles_are_the_same_in_any_batch_and_with_one_or_two_workers():
    """``suite.walk`` (``eval/evaluate.py``, ``eval/recovery_curves.py``): every episode and
    cycle row of a seed the same whichever job it ran in, with one worker or two."""
    config, _ = evaluation.load_run(RUN, "best")
    case = suite.Case(30.0, None, 0.7)
    jobs = [
        suite.Job(
            case,
            case.env_kwargs(config.env_kwargs),
            seeds,
            ("policy", "nominal"),
            run_dir=str(RUN),
            max_episode_steps=STEPS,
        )
        for seeds in BATCHES
    ]
    per_batch = []
    for workers in (1, 2):
        rows = suite.walk(jobs, workers=workers, progress=False)
        assert any(r["level"] == "cycle" for r in rows)
        for job in jobs:  # in job order: each controller's episodes, each with its cycles
            count = _count(rows, job)
            per_batch.append(_by_seed(rows[:count]))
            del rows[:count]
        assert not rows
    _check_same(per_batch)


def _count(rows: list[dict[str, Any]], job: suite.Job) -> int:
    """How many of ``rows``' first rows are ``job``'s: its episodes and their cycles, for each
    of its controllers in turn."""
    episodes = 0
    for count, row in enumerate(rows):
        if row["level"] == "episode":
            episodes += 1
            if episodes > len(job.seeds) * len(job.controllers):
                return count
    return len(rows)


def test_robustness_episodes_are_the_same_in_any_batch_and_with_one_or_two_workers():
    """``robustness.walk`` (``eval/robustness.py``): one seed's rows the same whichever job it
    ran in, with one worker or two."""
    config, _ = evaluation.load_run(RUN, "best")
    jobs = [rb.make_jobs([], config.env_kwargs, seeds, ENV_ID, STEPS)[0] for seeds in BATCHES]
    per_batch = []
    for workers in (1, 2):
        rows = rb.walk(jobs, str(RUN), "best", workers=workers, progress=False)
        start = 0
        for job in jobs:
            count = len(job.seeds) * len(rb.CONTROLLERS)
            per_batch.append(_by_seed(rows[start : start + count]))
            start += count
        assert start == len(rows)
    rows = _check_same(per_batch)
    assert all(not math.isnan(float.fromhex(r["distance_m"])) for seed in rows for r in rows[seed])
