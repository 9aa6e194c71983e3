"""``WalkerVecEnv``: several TendonWalker envs in this process as one SB3 ``VecEnv``, stepped
in one loop without Gymnasium's wrappers or SB3's ``Monitor``; ``ParallelWalkerVecEnv``: the
same over several processes.

It returns what SB3's ``DummyVecEnv`` of ``Monitor(EpisodeMetricsWrapper(gymnasium.make(env_id,
**env_kwargs), pass_info=False))`` returns, value for value (a test steps both side by side):
the observations, the rewards as float32, ``done = terminated or truncated`` with truncation
at the registered ``max_episode_steps`` (Gymnasium's ``TimeLimit``), and the infos

- ``{"TimeLimit.truncated": False}`` on every step that does not end an episode;
- on the last step of one, also ``"terminal_observation"`` (the env is reset at once and
  the returned observation is the new episode's first), ``"episode"`` (``Monitor``'s
  ``{"r": return, "l": length, "t": seconds since this VecEnv was made}``, rounded to 6
  decimals as ``Monitor`` does) and ``"episode_metrics"`` (``metrics.EpisodeMetrics``).

What it leaves out is what costs time at this env's step rate: the wrappers' call chain and
checks (the env raises on a step after its episode ended, on a bad action, on a bad keyword),
and ``DummyVecEnv``'s deep copies of every step's observations and infos (they are built new
each step here).  ``env_is_wrapped`` is False for every wrapper: there are none.

With ``n_threads`` > 1 the envs are split into that many contiguous slices, each stepped by its
own thread (the calling thread steps the first).  The compiled env step
(``sim/_native.c``, called through ``ctypes``, which releases the GIL) holds about two thirds
of an env step's time, so the threads step the physics and the controller on as many cores at
once while their Python takes turns.  Every env owns its model, data, controller and random
generator, and each thread writes only its own slice of the results, so the returns are the
same, bit for bit, whatever the thread count (a test compares 1 and 2).  The env's Python
still takes turns under the GIL, and a thread waiting for it sleeps, so threads gain little.

``ParallelWalkerVecEnv`` (the training default, ``vec_env="parallel"``) splits the envs over
processes instead: this one and one forked worker per further core, each stepping its slice
with a ``WalkerVecEnv`` at the same time; the same returns again, joined in env order.
``docs/performance.md`` compares the kinds.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import pickle
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any, cast

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv
from tendon_walker_env.runs.layout import space_shape
from tendon_walker_env.tasks.metrics import EPISODE_METRICS_KEY, EpisodeMetrics

TRUNCATED, TERMINAL_OBSERVATION, EPISODE = "TimeLimit.truncated", "terminal_observation", "episode"
"""The info keys SB3 reads (its ``DummyVecEnv``'s and ``Monitor``'s names)."""


def _slices(n_envs: int, parts: int, name: str) -> list[tuple[int, int]]:
    """``parts`` contiguous, near-equal ``(lo, hi)`` slices of ``n_envs`` envs; ``ValueError``
    for ``n_envs`` < 1 or ``parts`` (the argument ``name``) outside [1, n_envs]."""
    if n_envs < 1:
        raise ValueError(f"n_envs must be at least 1, got {n_envs}")
    if not 1 <= parts <= n_envs:
        raise ValueError(f"{name} must be in [1, n_envs={n_envs}], got {parts}")
    bounds = np.linspace(0, n_envs, parts + 1).round().astype(int).tolist()
    return list(itertools.pairwise(bounds))


class WalkerVecEnv(VecEnv):
    """``n_envs`` envs of ``env_id`` made with ``env_kwargs``, stepped in sequence.

    Args:
        env_id: A registered TendonWalker env id.
        env_kwargs: Its keywords (checked by the env's config when the envs are made).
        n_envs: How many envs, >= 1.
        max_episode_steps: Episode length at which an episode is truncated; default the
            registered one.
        n_threads: Threads that step the envs, in [1, n_envs]; default 1 (the calling thread
            alone).  :func:`default_processes` gives one per usable core.

    Raises:
        ValueError: if ``n_envs`` < 1, ``n_threads`` is not in [1, n_envs], or no episode
            length is registered or given.
    """

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict[str, Any],
        n_envs: int,
        *,
        max_episode_steps: int | None = None,
        n_threads: int = 1,
    ) -> None:
        slices = _slices(n_envs, n_threads, "n_threads")
        made = [gymnasium.make(env_id, **env_kwargs) for _ in range(n_envs)]
        spec = made[0].spec
        registered = None if spec is None else spec.max_episode_steps
        limit = registered if max_episode_steps is None else max_episode_steps
        if limit is None or limit < 1:
            raise ValueError(f"{env_id} needs an episode length >= 1: pass max_episode_steps")
        self._made = made
        self.envs = [cast(TendonWalkerEnv, env.unwrapped) for env in made]  # TendonWalker envs
        self.max_episode_steps = int(limit)
        super().__init__(n_envs, self.envs[0].observation_space, self.envs[0].action_space)
        inner = self.envs[0]
        self.metrics = [
            EpisodeMetrics(
                dt_s=inner.dt,
                nominal_command=inner.observation_structure["nominal_command"],
                residual_scale=inner.config.controller.residual_scale,
            )
            for _ in self.envs
        ]
        self._returns = [0.0] * n_envs
        self._lengths = [0] * n_envs
        self._made_at_s = time.time()
        self._obs = np.zeros(
            (n_envs, *space_shape(self.observation_space)), self.observation_space.dtype
        )
        self.actions: np.ndarray | None = None
        self._slices = slices
        self.n_threads = n_threads
        self._pool = (
            ThreadPoolExecutor(n_threads - 1, thread_name_prefix="WalkerVecEnv")
            if n_threads > 1
            else None
        )

    def _begin_episode(self, index: int, obs: np.ndarray, info: dict[str, Any]) -> None:
        self.metrics[index].reset(obs, info)
        self._returns[index], self._lengths[index] = 0.0, 0
        self.reset_infos[index] = info
        self._obs[index] = obs

    def reset(self) -> np.ndarray:
        for index, env in enumerate(self.envs):
            options = self._options[index]
            obs, info = env.reset(
                seed=self._seeds[index], **({"options": options} if options else {})
            )
            self._begin_episode(index, obs, info)
        self._reset_seeds()
        self._reset_options()
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        actions = self.actions
        if actions is None:
            raise RuntimeError("step_wait() before step_async()")
        rewards = np.zeros(self.num_envs, np.float32)
        dones = np.zeros(self.num_envs, bool)
        infos: list[dict[str, Any]] = [{}] * self.num_envs
        if self._pool is None:
            self._step_slice(0, self.num_envs, actions, rewards, dones, infos)
        else:
            (first, *rest) = self._slices
            futures = [
                self._pool.submit(self._step_slice, lo, hi, actions, rewards, dones, infos)
                for lo, hi in rest
            ]
            try:
                self._step_slice(*first, actions, rewards, dones, infos)
            finally:
                for future in futures:
                    future.result()  # waits; re-raises a worker's exception
        return self._obs.copy(), rewards, dones, infos

    def _step_slice(
        self,
        lo: int,
        hi: int,
        actions: np.ndarray,
        rewards: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Step envs ``lo ... hi - 1``, writing their entries of the results (and of the
        observation buffer) only."""
        for index in range(lo, hi):
            env = self.envs[index]
            action = actions[index]
            obs, reward, terminated, truncated, info = env.step(action)
            self.metrics[index].step(action, obs, reward, terminated, info)
            self._returns[index] += float(reward)
            self._lengths[index] += 1
            truncated = truncated or self._lengths[index] >= self.max_episode_steps
            rewards[index] = reward
            out: dict[str, Any] = {TRUNCATED: truncated and not terminated}
            if terminated or truncated:
                dones[index] = True
                out[EPISODE_METRICS_KEY] = self.metrics[index].summary()
                out[EPISODE] = {
                    "r": round(self._returns[index], 6),
                    "l": self._lengths[index],
                    "t": round(time.time() - self._made_at_s, 6),
                }
                out[TERMINAL_OBSERVATION] = obs
                obs, reset_info = env.reset()
                self._begin_episode(index, obs, reset_info)
            self._obs[index] = obs
            infos[index] = out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        for env in self._made:
            env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [env.render() for env in self.envs]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **kwargs) for env in self._targets(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._targets(indices)]

    def _targets(self, indices: VecEnvIndices) -> list[gymnasium.Env]:
        return [self.envs[i] for i in self._get_indices(indices)]


# --------------------------------------------------------------------------- worker processes
SPIN_S = 0.005
"""How long a process polls its pipe before it blocks on it [s].  On a virtual machine a
blocked process's core sleeps, and waking it costs 100-400 us a vector step (on the
reference machine a worker's slice takes 1.4 ms a step blocking and 1.0 ms polling, and the
training process waits 0.4 ms instead of 0.1-0.2 ms for it); a worker polls through the
training process's work between two steps (the policy's forward pass, about 0.5 ms) and blocks
only during the update."""


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Processes forked inside ignore SIGINT: a Ctrl-C in the terminal reaches the whole
    process group, and the training process, not its env workers, must handle it.  (Only in
    the main thread: elsewhere, e.g. in a Ray Tune worker thread, signals are the host's.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _receive(connection: Connection) -> Any:
    """The next message on ``connection``: polled for :data:`SPIN_S`, then waited for."""
    deadline = time.perf_counter() + SPIN_S
    while not connection.poll(0):
        if time.perf_counter() > deadline:
            break
        os.sched_yield()  # a process that has work on this core (a busy machine) goes first
    return connection.recv()


def _worker(
    connection: Connection, env_id: str, env_kwargs: dict[str, Any], n_envs: int, limit: int
) -> None:
    """A worker process of :class:`ParallelWalkerVecEnv`: a :class:`WalkerVecEnv` of its slice,
    driven by the commands that arrive on ``connection``, each answered ``(True, result)``, or
    ``(False, exception)`` if it raised."""
    venv = WalkerVecEnv(env_id, env_kwargs, n_envs, max_episode_steps=limit)
    try:
        while True:
            command, payload = _receive(connection)
            if command == "close":
                break
            try:
                if command == "step":
                    venv.step_async(payload)
                    result: Any = venv.step_wait()
                elif command == "reset":
                    venv._seeds, venv._options = payload
                    result = (venv.reset(), venv.reset_infos)
                else:  # "call"
                    name, args, kwargs = payload
                    result = getattr(venv, name)(*args, **kwargs)
            except Exception as error:
                connection.send((False, _picklable(error)))
            else:
                connection.send((True, result))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass  # the training process has gone or stops: nothing is left to answer
    finally:
        venv.close()
        connection.close()


def _picklable(error: Exception) -> Exception:
    """``error`` if it survives a pipe, else a ``RuntimeError`` naming it."""
    try:
        pickle.dumps(error)
    except Exception:
        return RuntimeError(f"{type(error).__name__}: {error}")
    return error


def _answer(connection: Connection) -> Any:
    """A worker's answer to the last command: its result, or its exception raised here."""
    ok, result = _receive(connection)
    if not ok:
        raise result
    return result


class ParallelWalkerVecEnv(VecEnv):
    """``n_envs`` envs of ``env_id`` split over ``n_processes`` processes: this one steps the
    first slice, each of ``n_processes - 1`` forked worker processes another, all at once.

    It returns what :class:`WalkerVecEnv` of the same envs returns, value for value (each
    env's episodes depend on its own seed alone; the slices' results are joined in env
    order), so training through it gives the same policy.  A worker's slice is one
    :class:`WalkerVecEnv`; the actions go out and its results come back through one pipe
    per worker, once per vector step, so the pipe's cost is shared by the slice's envs.
    ``reset_infos`` holds the infos of the last :meth:`reset` (an episode's automatic reset
    inside a step does not reach it; SB3 reads it only after ``reset``).

    Args:
        env_id, env_kwargs, n_envs, max_episode_steps: As :class:`WalkerVecEnv`.
        n_processes: Processes stepping envs, in [1, n_envs], this one included; default
            :func:`default_processes` (one per usable core).  1 steps every env here.

    Raises:
        ValueError: for a bad ``n_envs``, ``n_processes`` or episode length.
    """

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict[str, Any],
        n_envs: int,
        *,
        max_episode_steps: int | None = None,
        n_processes: int | None = None,
    ) -> None:
        n_processes = default_processes(n_envs) if n_processes is None else n_processes
        self._slices = _slices(n_envs, n_processes, "n_processes")
        lo, hi = self._slices[0]
        self.local = WalkerVecEnv(env_id, env_kwargs, hi - lo, max_episode_steps=max_episode_steps)
        limit = self.local.max_episode_steps
        context = multiprocessing.get_context("fork")
        self._connections: list[Connection] = []
        self._processes: list[BaseProcess] = []
        with sigint_ignored():
            for lo, hi in self._slices[1:]:
                ours, theirs = context.Pipe()
                process = context.Process(
                    target=_worker,
                    args=(theirs, env_id, env_kwargs, hi - lo, limit),
                    daemon=True,
                    name=f"ParallelWalkerVecEnv[{lo}:{hi}]",
                )
                process.start()
                theirs.close()
                self._connections.append(ours)
                self._processes.append(process)
        self.max_episode_steps = limit
        self.n_processes = n_processes
        self._closed = False
        super().__init__(n_envs, self.local.observation_space, self.local.action_space)

    def reset(self) -> np.ndarray:
        (lo, hi), rest = self._slices[0], self._slices[1:]
        for connection, (a, b) in zip(self._connections, rest, strict=True):
            connection.send(("reset", (self._seeds[a:b], self._options[a:b])))
        self.local._seeds, self.local._options = self._seeds[lo:hi], self._options[lo:hi]
        answers = self._answers(self.local.reset)
        parts = [answers[0]]
        self.reset_infos[lo:hi] = self.local.reset_infos
        for (obs, reset_infos), (a, b) in zip(answers[1:], rest, strict=True):
            parts.append(obs)
            self.reset_infos[a:b] = reset_infos
        self._reset_seeds()
        self._reset_options()
        return np.concatenate(parts)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        for connection, (a, b) in zip(self._connections, self._slices[1:], strict=True):
            connection.send(("step", actions[a:b]))
        lo, hi = self._slices[0]
        self.local.step_async(actions[lo:hi])

    def step_wait(self) -> VecEnvStepReturn:
        parts = self._answers(self.local.step_wait)
        obs, rewards, dones, infos = zip(*parts, strict=True)
        return (
            np.concatenate(obs),
            np.concatenate(rewards),
            np.concatenate(dones),
            [info for part in infos for info in part],
        )

    def _answers(self, local: Any) -> list[Any]:
        """``[local(), every worker's answer]`` to the command just sent to all workers; every
        answer is read (the pipes stay in step) before the first error is raised."""
        results: list[Any] = []
        errors: list[BaseException] = []
        try:
            results.append(local())
        except Exception as error:
            errors.append(error)
        for connection in self._connections:
            try:
                results.append(_answer(connection))
            except Exception as error:
                errors.append(error)
        if errors:
            raise errors[0]
        return results

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for connection in self._connections:
            with contextlib.suppress(OSError):
                connection.send(("close", None))
        for process in self._processes:
            process.join(timeout=10)
            if process.is_alive():
                process.terminate()
        for connection in self._connections:
            connection.close()
        self.local.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return self._gather("get_images", None)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._gather("get_attr", indices, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._gather("set_attr", indices, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        return self._gather("env_method", indices, method_name, *method_args, **kwargs)

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def _gather(self, name: str, indices: VecEnvIndices, *args: Any, **kwargs: Any) -> list[Any]:
        """The ``WalkerVecEnv`` method ``name``, called with ``(*args, indices=..., **kwargs)``
        on every slice that holds one of ``indices`` (all envs for None), results in the order
        of ``indices``."""
        wanted = list(self._get_indices(indices))
        out: dict[int, Any] = {}
        for slice_index, (lo, hi) in enumerate(self._slices):
            mine = [i for i in wanted if lo <= i < hi]
            if not mine:
                continue
            local = [i - lo for i in mine]
            call_kwargs = dict(kwargs) if name == "get_images" else {**kwargs, "indices": local}
            if slice_index == 0:
                results = getattr(self.local, name)(*args, **call_kwargs)
            else:
                connection = self._connections[slice_index - 1]
                connection.send(("call", (name, args, call_kwargs)))
                results = _answer(connection)
            if name == "get_images":
                mine = list(range(lo, hi))
            for i, result in zip(mine, results or [None] * len(mine), strict=True):
                out[i] = result
        return [out[i] for i in (wanted if indices is not None else range(self.num_envs))]


def default_processes(n_envs: int) -> int:
    """Processes for ``n_envs`` envs: one per core this process may run on, at most ``n_envs``."""
    return max(1, min(n_envs, len(os.sched_getaffinity(0))))
