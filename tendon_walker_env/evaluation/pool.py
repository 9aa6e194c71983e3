"""Evaluation jobs on worker processes: :func:`run_jobs`."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

T = TypeVar("T")


def one_torch_thread() -> None:
    """Process initialiser: torch on one thread (two threads on two cores ran 4-12x slower)."""
    import torch

    torch.set_num_threads(1)


def run_jobs(fn: Callable[..., T], jobs: Sequence[tuple[Any, ...]], workers: int = 2) -> list[T]:
    """``fn(*job)`` for every job, in job order: in this process for one worker or one job,
    else on ``workers`` processes; every process runs torch on one thread."""
    if workers == 1 or len(jobs) <= 1:
        one_torch_thread()
        return [fn(*job) for job in jobs]
    with ProcessPoolExecutor(max_workers=workers, initializer=one_torch_thread) as pool:
        futures = [pool.submit(fn, *job) for job in jobs]
        return [future.result() for future in futures]
