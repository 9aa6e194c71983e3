"""A function called in a forked, low-priority child process while this one goes on.

The periodic evaluations of a training run go here (``callbacks.PeriodicTasks``): PPO's
update runs on one core and leaves the other idle for a third of the run, and the child, at
the lowest priority (Linux's ``SCHED_IDLE``: a core only when nothing else wants it), runs in
that idle time instead of pausing the training for each evaluation.  The child is a copy of
this process at the moment of the fork, so it evaluates the policy, the normalisation
statistics and the evaluator's envs exactly as they were then, whatever training does
meanwhile: its result is the one that the same call would have returned here, value for
value.

:func:`start` forks; :class:`Forked` is the parent's handle: :meth:`Forked.done` without
waiting, :meth:`Forked.result` waiting (the child's return value, or its exception raised
here, with the child's traceback), :meth:`Forked.kill`.  The child ignores SIGINT (a Ctrl-C
in the terminal reaches the whole process group; the parent decides), dies with the thread
that forked it (on Linux), never returns into the parent's code, and leaves by ``os._exit``
without running the parent's exit handlers.  Only where ``os.fork`` exists
(:data:`AVAILABLE`); elsewhere callers run the function themselves.
"""

from __future__ import annotations

import ctypes
import os
import pickle
import select
import signal
import sys
import traceback
from collections.abc import Callable
from typing import Any

AVAILABLE = hasattr(os, "fork")
"""Whether :func:`start` can fork here (POSIX)."""
NICE = 19
"""Niceness added in the child where the ``SCHED_IDLE`` policy is missing."""
_CHUNK_BYTES = 1 << 16
_PR_SET_PDEATHSIG = 1


class BackgroundError(RuntimeError):
    """The child died without a result, or raised an exception that does not pickle (the
    message then carries its traceback)."""


class Forked:
    """The parent's handle on one child started by :func:`start`."""

    def __init__(self, pid: int, fd: int, what: str) -> None:
        self.pid = pid
        self.what = what
        self._fd: int | None = fd
        self._chunks: list[bytes] = []
        self._payload: bytes | None = None

    def done(self) -> bool:
        """Whether the child has sent its whole result (reads what has arrived; never waits)."""
        return self._read(wait=False)

    def result(self) -> Any:
        """The function's return value, waiting for the child.  If the function raised, its
        exception is raised here (the same type and message, the child's traceback in a
        note; :class:`BackgroundError` with the traceback if it does not pickle), and
        :class:`BackgroundError` if the child died without a result."""
        self._read(wait=True)
        payload, self._payload = self._payload, b""
        status: str
        value: Any
        try:
            status, value = pickle.loads(payload) if payload else ("died", None)
        except Exception:  # a truncated message: the child died while writing it
            status, value = "died", None
        if status == "ok":
            return value
        if status == "raised":
            raised, text = value
            raised.add_note(f"{self.what}, in the background process:\n{text}")
            raise raised
        if status == "died":
            raise BackgroundError(f"{self.what}: the background process died without a result")
        raise BackgroundError(f"{self.what} failed in the background process:\n{value}")

    def kill(self) -> None:
        """Stop the child now (if it still runs) and reap it; idempotent."""
        if self._fd is None:
            return
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self._close()

    def _read(self, *, wait: bool) -> bool:
        while self._fd is not None:
            if not select.select([self._fd], [], [], None if wait else 0)[0]:
                return False
            chunk = os.read(self._fd, _CHUNK_BYTES)
            if chunk:
                self._chunks.append(chunk)
            else:
                self._payload = b"".join(self._chunks)
                self._chunks = []
                self._close()
        return True

    def _close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
            os.waitpid(self.pid, 0)


def _lowest_priority() -> None:
    """Run only on a core that nothing else wants: Linux's ``SCHED_IDLE`` policy, or
    ``nice`` :data:`NICE` where it is missing.  (Niceness alone is not enough beside
    ``ParallelWalkerVecEnv``: its processes yield their core while they poll, and the kernel
    hands it to a niced process for a whole time slice: on the reference machine a niced busy
    process halves the parallel envs' steps per second, a ``SCHED_IDLE`` one costs 0-15 %,
    within the machine's noise.)"""
    if hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_IDLE"):
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
            return
        except OSError:
            pass
    os.nice(NICE)


def _die_with(parent: int) -> None:
    """Have the kernel kill this child when the thread that forked it ends (Linux), so that a
    training killed mid-evaluation leaves no child behind to write into its run directory;
    leave now if the parent is already gone."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:
        os._exit(0)


def start(function: Callable[[], Any], what: str) -> Forked:
    """Call ``function()`` in a forked child at the lowest priority; ``what`` names it in
    errors.  Its return value must pickle."""
    if not AVAILABLE:
        raise RuntimeError("background work needs os.fork, which this platform lacks")
    read_fd, write_fd = os.pipe()
    parent = os.getpid()
    pid = os.fork()
    if pid:
        os.close(write_fd)
        return Forked(pid, read_fd, what)
    try:  # the child: never returns from here
        _die_with(parent)
        os.close(read_fd)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        _lowest_priority()
        try:
            payload = pickle.dumps(("ok", function()))
        except BaseException as error:
            text = traceback.format_exc()
            try:
                payload = pickle.dumps(("raised", (error, text)))
                pickle.loads(payload)  # an exception that pickles but does not unpickle
            except Exception:
                payload = pickle.dumps(("error", text))
        view = memoryview(payload)
        while view:
            view = view[os.write(write_fd, view) :]
    finally:
        os._exit(0)
