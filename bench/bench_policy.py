"""Benchmark: the exported policy's inference latency and the whole control tick.

    python bench/bench_policy.py [--policy DIR] [--run-dir RUN_DIR] [--calls 3000]

Per single observation (batch of one; observations recorded from a closed-loop walk of the
runtime), median over ``--calls`` calls, each timed on its own (the C loop in blocks of 100
calls, since a call is shorter than the clock's resolution allows to time alone):

- SB3 ``predict`` (deterministic) on the VecNormalize-normalised observation, as the
  env's evaluation calls it (needs the source run directory);
- the torch actor alone (``mlp_extractor.policy_net`` then ``action_net`` under
  ``no_grad``, on a prepared float32 tensor);
- onnxruntime on ``policy.onnx`` (one thread), raw observation in, residual out;
- the C function ``tw_policy_infer`` called through ctypes, and in a C loop (a harness
  compiled with ``cc -O2``);
- the whole control tick of ``ControllerRuntime`` (sensordata in, command out: the compiled
  nominal controller, plus every ``ticks_per_policy_step``-th tick the observation and the
  residual), medians of the ticks without and with the policy, for both backends.

Goals: onnxruntime <= 10 us, C <= 2 us, the tick well inside the controller
period (2 ms at 30 kg).  Torch runs with one thread.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tendon_walker_env import cli
from tendon_walker_env.export import (
    ControllerRuntime,
    CResidual,
    ExportError,
    OnnxResidual,
    load_export,
    run_closed_loop,
)
from tendon_walker_env.runs import checkpoints, layout

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_POLICY = ROOT / "policies" / "accel0.7_30kg"
CALLS = cli.bounded_int(100, 100_000)

_HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "policy.h"

/* argv: observations file (doubles, n x TW_POLICY_OBS_SIZE), n, blocks; prints the medians
 * over blocks of the mean wall and thread CPU time of one call in a block of 100 [ns]. */
static int compare(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}
int main(int argc, char **argv) {
    if (argc != 4) return 2;
    int n = atoi(argv[2]), blocks = atoi(argv[3]);
    double *obs = malloc(sizeof(double) * n * TW_POLICY_OBS_SIZE), residual[TW_POLICY_ACTION_SIZE];
    double *wall = malloc(sizeof(double) * blocks), *cpu = malloc(sizeof(double) * blocks);
    double sink = 0.0;
    FILE *f = fopen(argv[1], "rb");
    size_t count = (size_t)n * TW_POLICY_OBS_SIZE;
    if (!f || fread(obs, sizeof(double), count, f) != count) return 3;
    fclose(f);
    for (int b = 0; b < blocks; b++) {
        struct timespec t0, t1, c0, c1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
        for (int k = 0; k < 100; k++) {
            tw_policy_infer(obs + ((b * 100 + k) % n) * TW_POLICY_OBS_SIZE, residual);
            sink += residual[0];
        }
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        wall[b] = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / 100.0;
        cpu[b] = ((c1.tv_sec - c0.tv_sec) * 1e9 + (c1.tv_nsec - c0.tv_nsec)) / 100.0;
    }
    qsort(wall, blocks, sizeof(double), compare);
    qsort(cpu, blocks, sizeof(double), compare);
    printf("%.3f %.3f %g\n", wall[blocks / 2], cpu[blocks / 2], sink);
    return 0;
}
"""


def median_us(function, inputs: list, calls: int) -> tuple[float, float]:
    """Median wall and thread CPU time of ``function(x)`` over ``calls`` calls cycling through
    ``inputs`` [us]."""
    wall, cpu = np.empty(calls), np.empty(calls)
    for k in range(calls):
        x = inputs[k % len(inputs)]
        start, start_cpu = time.perf_counter_ns(), time.thread_time_ns()
        function(x)
        cpu[k] = time.thread_time_ns() - start_cpu
        wall[k] = time.perf_counter_ns() - start
    return float(np.median(wall)) / 1e3, float(np.median(cpu)) / 1e3


def c_loop_us(
    export, observations: np.ndarray, calls: int, flags: tuple[str, ...]
) -> tuple[float, float]:
    """Median per-call wall and thread CPU time of ``tw_policy_infer`` in a C loop compiled
    with ``flags`` [us]."""
    with tempfile.TemporaryDirectory(prefix="tw_bench_") as temp:
        harness, program, data = (
            Path(temp) / "bench.c",
            Path(temp) / "bench",
            Path(temp) / "obs.bin",
        )
        harness.write_text(_HARNESS)
        np.ascontiguousarray(observations, dtype=np.float64).tofile(data)
        subprocess.run(
            ["cc", "-std=c99", *flags, "-D_POSIX_C_SOURCE=199309L", f"-I{export.path}",
             str(harness), str(export.path / "policy.c"), "-o", str(program), "-lm"],
            check=True,
        )  # fmt: skip
        blocks = max(calls // 100, 11)
        done = subprocess.run(
            [str(program), str(data), str(len(observations)), str(blocks)],
            check=True,
            capture_output=True,
            text=True,
        )
    wall_ns, cpu_ns, _ = done.stdout.split()
    return float(wall_ns) / 1e3, float(cpu_ns) / 1e3


class _TimedTick:
    """Wraps ``ControllerRuntime.tick`` and records each call's wall and thread CPU time and
    whether it ran the policy."""

    def __init__(self, runtime: ControllerRuntime) -> None:
        self.runtime, self.tick = runtime, runtime.tick
        self.times: list[tuple[int, int]] = []
        self.policy: list[bool] = []

    def __call__(self, sensordata: np.ndarray) -> np.ndarray:
        start, start_cpu = time.perf_counter_ns(), time.thread_time_ns()
        command = self.tick(sensordata)
        cpu = time.thread_time_ns() - start_cpu
        self.times.append((time.perf_counter_ns() - start, cpu))
        self.policy.append(self.runtime.tick_count % self.runtime.ticks_per_policy_step == 0)
        return command


def time_ticks(export, backend: str, ticks: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median (wall, CPU) of the ticks without and with the policy [us], and the walk's
    observations."""
    runtime = ControllerRuntime(export, backend=backend)
    timed = runtime.tick = _TimedTick(runtime)
    walk = run_closed_loop(runtime, 0, ticks)
    runtime.close()
    times, policy = np.array(timed.times) / 1e3, np.array(timed.policy)
    return np.median(times[~policy], axis=0), np.median(times[policy], axis=0), walk.observations


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="bench_policy.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--policy", type=cli.export_dir_in, default=DEFAULT_POLICY, help="an export directory"
    )
    parser.add_argument(
        "--run-dir",
        type=cli.run_dir_in,
        default=None,
        help="the source run, for the SB3 and torch rows (default: the manifest's)",
    )
    parser.add_argument(
        "--calls",
        type=CALLS,
        default=3000,
        help=f"calls per inference figure, {CALLS.allowed} (default %(default)s)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.require_native(parser, "the control tick is timed with it")
    try:
        export = load_export(args.policy)
    except ExportError as err:
        parser.error(str(err))
    timing = export.manifest["timing"]
    ticks = max(args.calls, 10 * timing["ticks_per_policy_step"])
    plain_onnx, policy_onnx, observations = time_ticks(export, "onnx", ticks)
    plain_c, policy_c, _ = time_ticks(export, "c", ticks)
    obs = [np.array(o) for o in observations]
    rows = []
    run_dir = args.run_dir or ROOT / export.manifest["source"]["run_dir"]
    try:
        import torch

        torch.set_num_threads(1)
        checkpoint = checkpoints.checkpoint_path(run_dir, export.manifest["source"]["checkpoint"])
        loaded = checkpoints.load_checkpoint(checkpoint)
        policy, statistics = loaded.model.policy, loaded.statistics

        def sb3(o):
            return policy.predict(statistics.normalize_obs(o[None]), deterministic=True)

        def actor(x):
            with torch.no_grad():
                return policy.action_net(policy.mlp_extractor.policy_net(x))

        tensors = [
            torch.as_tensor(statistics.normalize_obs(o[None]), dtype=torch.float32) for o in obs
        ]
        rows.append(("SB3 predict (normalise + predict)", *median_us(sb3, obs, args.calls), ""))
        rows.append(
            ("torch actor (float32, normalised input)", *median_us(actor, tensors, args.calls), "")
        )
    except (ImportError, layout.RunDirError) as err:
        rows.append((f"SB3 and torch: skipped ({err})", math.nan, math.nan, ""))
    rows.append(
        ("onnxruntime, policy.onnx", *median_us(OnnxResidual(export), obs, args.calls), "<= 10")
    )
    rows.append(("C via ctypes (-O2)", *median_us(CResidual(export), obs, args.calls), ""))
    for flags in (("-O2",), ("-O3", "-march=native")):
        name = f"C in a C loop ({' '.join(flags)})"
        rows.append((name, *c_loop_us(export, observations, args.calls, flags), "<= 2"))
    period_us = timing["tick_period_s"] * 1e6
    per = timing["ticks_per_policy_step"]
    for name, plain, with_policy in (("onnx", plain_onnx, policy_onnx), ("c", plain_c, policy_c)):
        goal = f"<< {period_us:g}"
        rows.append((f"tick, nominal controller only ({name} runtime)", *plain, goal))
        rows.append((f"tick with observation and residual ({name})", *with_policy, goal))
        mean = ((per - 1) * plain + with_policy) / per
        rows.append((f"tick, mean over a policy period of {per} ticks ({name})", *mean, goal))
    print(
        f"{export.path.name}: {export.observation_size} observations -> "
        f"{export.action_size} residuals; load average {os.getloadavg()[0]:.1f} on "
        f"{os.cpu_count()} cores"
    )
    print("| what | median wall [us] | median CPU [us] | goal [us] |\n|---|---|---|---|")
    for name, wall, cpu, goal in rows:
        print(f"| {name} | {wall:.2f} | {cpu:.2f} | {goal} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
