"""Sweeps on Ray Tune (train/sweep.py, tendon_walker_env.training.sweep): the specification's
refusals without Ray, then real sweeps with a tiny budget: a local grid, a search whose YAML
train/ppo.py reads, a two-node cluster on loopback, a killed trial worker, and an interrupted
and resumed sweep.  Every Ray process a test starts carries a marker in its environment and
is ended by pid afterwards (never ``ray stop``, which would end every Ray on the machine)."""

import csv
import dataclasses
import importlib.util
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import pytest
import yaml

from tendon_walker_env.config.train import ENV_FLAG_KEYWORDS
from tendon_walker_env.runs import checkpoints, config_file, layout, metadata
from tendon_walker_env.training import sweep_dir, sweep_ray, sweep_spec

ROOT = Path(__file__).resolve().parents[1]
SWEEP_CLI = ROOT / "train" / "sweep.py"
sys.path.insert(0, str(ROOT / "train"))
import ppo as ppo_cli  # noqa: E402
import sweep as sweep_cli  # noqa: E402

ACCEL = ENV_FLAG_KEYWORDS["accel"]
LOOPBACK = "127.0.0.2"  # 127.0.0.1 is replaced by the machine's network address in Ray 2.60
MARKER = "TENDON_WALKER_SWEEP_TEST"

TINY = {
    "TendonWalker-v0": {
        "n_envs": 2,
        "vec_env": "inline",
        "eval_every_steps": 256,
        "eval_episodes": 1,
        "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 2},
    }
}
"""Rollouts of 128 steps, an evaluation (and checkpoint) every 256 steps on one episode; a
trial is one process on one core, so that two trials run at once on two cores."""

needs_ray = pytest.mark.skipif(
    importlib.util.find_spec("ray") is None,
    reason='Ray Tune is not installed (pip install -e ".[sweep]"; the dev extra has it)',
)


@pytest.fixture
def tiny_hyperparams(tmp_path) -> Path:
    path = tmp_path / "tiny.yml"
    path.write_text(yaml.safe_dump(TINY))
    return path


# --------------------------------------------------------------------------- Ray processes
def _marked_pids(marker: str, temp: str) -> list[int]:
    """Live processes of a test's Ray (zombies are dead): those whose environment holds
    ``MARKER=marker``, those with a file or working directory in its Ray directory ``temp``
    (Ray's agents retitle themselves over their environment), and their descendants."""
    needle, parents, mine = f"{MARKER}={marker}".encode(), {}, set()
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        pid, proc = int(entry), Path(f"/proc/{entry}")
        try:
            fields = (proc / "stat").read_text().rsplit(")", 1)[1].split()
            if fields[0] == "Z":
                continue
            parents[pid] = int(fields[1])
            if needle in (proc / "environ").read_bytes().split(b"\0"):
                mine.add(pid)
                continue
            links = [os.readlink(proc / "cwd")]
            links += [os.readlink(fd) for fd in (proc / "fd").iterdir()]
        except OSError:
            continue
        if any(link.startswith(temp + "/") for link in links):
            mine.add(pid)
    grown = True
    while grown:
        children = {pid for pid, parent in parents.items() if parent in mine} - mine
        mine |= children
        grown = bool(children)
    return sorted(mine)


def _trial_workers(trial: str, env: dict) -> list[int]:
    """Marked processes working in a directory named ``trial`` (Tune's trial actor changes
    to its trial's working directory, ``.../working_dirs/<trial>`` in Ray's session), less
    the processes that they forked (env workers, background evaluations)."""
    pids = {}
    for pid in _marked_pids(env[MARKER], env["RAY_TMPDIR"]):
        try:
            if Path(os.readlink(f"/proc/{pid}/cwd")).name == trial:
                pids[pid] = int(Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[1])
        except (OSError, ValueError, IndexError):
            continue
    return [pid for pid, parent in pids.items() if parent not in pids]


def _end(pids: list[int], sig: int) -> None:
    for pid in pids:
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass


@pytest.fixture
def ray_env(tmp_path):
    """The environment of every Ray command of a test: telemetry off, Ray's files in a
    directory of its own, token authentication for cluster commands, and a marker by which
    every process it starts is found and ended afterwards."""
    marker = uuid.uuid4().hex
    temp = Path(tempfile.mkdtemp(prefix="twray", dir="/tmp"))  # short: socket paths
    env = {
        **os.environ,
        **sweep_ray.TELEMETRY_ENV,
        MARKER: marker,
        "RAY_TMPDIR": str(temp),
        "RAY_AUTH_MODE": "token",
        "PYTHONUNBUFFERED": "1",
    }
    yield env
    _end(_marked_pids(marker, str(temp)), signal.SIGTERM)
    deadline = time.monotonic() + 10
    while _marked_pids(marker, str(temp)) and time.monotonic() < deadline:
        time.sleep(0.2)
    _end(_marked_pids(marker, str(temp)), signal.SIGKILL)
    time.sleep(0.5)
    left = _marked_pids(marker, str(temp))
    shutil.rmtree(temp, ignore_errors=True)
    assert not left, f"Ray processes left running: {left}"


def _run_cli(args: list[str], env: dict, timeout: float = 150) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SWEEP_CLI), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _start_cli(args: list[str], env: dict, log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(SWEEP_CLI), *args],
        env=env,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        text=True,
    )


def _rows(out: Path) -> dict[str, dict[str, str]]:
    with open(out / sweep_dir.CSV_FILE, newline="") as handle:
        return {row["trial"]: row for row in csv.DictReader(handle)}


def _reports(out: Path, trial: str) -> list[dict]:
    """Everything ``trial`` reported to Tune so far (its ``result.json`` lines)."""
    path = out / sweep_dir.TUNE_DIR / trial / "result.json"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _sessions(run: Path) -> list[dict]:
    return metadata.load_metadata(run)["sessions"]


def _assert_loadable(run: Path, steps: int) -> None:
    loaded = checkpoints.load_checkpoint(checkpoints.checkpoint_path(run, "latest"))
    assert loaded.manifest["steps"] >= steps
    obs = loaded.statistics.normalize_obs(
        loaded.model.observation_space.sample()[None].astype("float32")
    )
    action, _ = loaded.model.predict(obs, deterministic=True)
    assert action.shape == (1, *loaded.model.action_space.shape)


def _wait_for(condition, timeout: float, what: str, process: subprocess.Popen | None = None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        if process is not None and process.poll() is not None:
            pytest.fail(f"the sweep exited ({process.returncode}) while waiting for {what}")
        time.sleep(0.2)
    pytest.fail(f"timed out after {timeout} s waiting for {what}")


# --------------------------------------------------------------------------- without Ray
def test_without_ray_the_cli_exits_2_saying_how_to_install(tmp_path, monkeypatch, capsys):
    real = sweep_cli.importlib.util.find_spec
    monkeypatch.setattr(
        sweep_cli.importlib.util,
        "find_spec",
        lambda name, *a: None if name == "ray" else real(name, *a),
    )
    assert sweep_cli.main(["--accel", "0.7", "--out", str(tmp_path / "s")]) == 2
    assert 'pip install -e ".[sweep]"' in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def test_importing_the_module_turns_ray_telemetry_off():
    assert os.environ["RAY_USAGE_STATS_ENABLED"] == "0"
    assert os.environ["RAY_USAGE_STATS_REPORT_URL"].startswith("http://127.0.0.1:")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"mode": "search", "accels_mps2": (0.3, 0.7)}, "--accel has 2 values"),
        ({"mode": "search", "seeds": 3}, "--seeds is 3"),
        ({"accels_mps2": (0.7, 0.7)}, "repeats a value"),
        ({"metric": "length_steps"}, "metric='length_steps'"),
        ({"env_kwargs": {ACCEL: 0.3}}, "give them with --accel"),
        ({"max_failures": -1}, "max_failures=-1"),
        ({"mode": "random"}, "mode='random'"),
    ],
)
def test_a_bad_sweep_is_an_error_naming_it(changes, message, tiny_hyperparams):
    with pytest.raises(ValueError) as error:
        sweep_spec.SweepSpec(**{"hyperparams": str(tiny_hyperparams), **changes})
    assert message in str(error.value)


def test_grid_trials_are_train_ppo_configs_one_per_combination(tiny_hyperparams):
    spec = sweep_spec.SweepSpec(
        accels_mps2=(-0.6, 0.6),
        masses_kg=(0.5, 30),
        seeds=2,
        hyperparams=str(tiny_hyperparams),
        overrides={"total_timesteps": 512},
    )
    configs = sweep_spec.trial_configs(spec)
    assert len(configs) == 8
    assert "accel-0.6_mass0.5kg_seed1" in configs
    flags = ["--accel", "-0.6", "--mass", "0.5", "--seed", "1", "--total-timesteps", "512"]
    flags += ["--hyperparams", str(tiny_hyperparams), "--checkpoint-every-steps", "256"]
    args = ppo_cli.build_parser().parse_args(flags)
    assert configs["accel-0.6_mass0.5kg_seed1"] == ppo_cli.resolve(args)[0]
    # A bad value fails before Ray starts, naming it.
    with pytest.raises(ValueError, match="accel_mps2"):
        sweep_spec.trial_configs(
            sweep_spec.SweepSpec(accels_mps2=(99.0,), hyperparams=spec.hyperparams)
        )


def test_every_corner_of_the_search_space_is_a_valid_config(tiny_hyperparams):
    spec = sweep_spec.SweepSpec(mode="search", hyperparams=str(tiny_hyperparams))
    base = sweep_spec.trial_configs(spec)["base"].replace(n_envs=1)
    for pick in (min, max):
        params = {"name": None, "ppo": {}, "policy_kwargs": {}}
        for dotted, (_, values) in sweep_spec.SEARCH_SPACE.items():
            section, key = dotted.split(".")
            params[section][key] = pick(values)
        config = sweep_spec.trial_config(params, {"base": base.to_dict()})
        assert config.ppo.batch_size <= config.ppo.n_steps * config.n_envs


def test_a_sweep_directory_of_another_sweep_or_of_anything_else_is_refused(tmp_path):
    spec = sweep_spec.SweepSpec(accels_mps2=(0.3,), hyperparams="x.yml")
    assert sweep_dir.prepare_sweep_dir(tmp_path / "s", spec) is False
    assert sweep_dir.prepare_sweep_dir(tmp_path / "s", spec) is True  # the same sweep: resume
    other = dataclasses.replace(spec, accels_mps2=(0.3, 0.7))
    with pytest.raises(ValueError, match=r"holds another sweep .*accels_mps2"):
        sweep_dir.prepare_sweep_dir(tmp_path / "s", other)
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not a sweep directory"):
        sweep_dir.prepare_sweep_dir(tmp_path / "busy", spec)


def test_bad_flags_exit_2_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "s"
    for argv in (
        ["--search", "--accel", "0.3", "0.7"],
        ["--accel", "0.7", "--env-kwargs", "nope=1"],
        ["--accel", "0.7", "--max-concurrent", "0"],
    ):
        with pytest.raises(SystemExit) as stop:
            sweep_cli.main([*argv, "--out", str(out)])
        assert stop.value.code == 2
    assert not out.exists()
    assert "nope" in capsys.readouterr().err


# --------------------------------------------------------------------------- real sweeps
@needs_ray
@pytest.mark.slow
def test_a_search_writes_a_yaml_that_train_ppo_reads(tmp_path, ray_env, tiny_hyperparams):
    out = tmp_path / "search"
    args = ["--search", "--trials", "2", "--accel", "0.7", "--total-timesteps", "512"]
    args += ["--hyperparams", str(tiny_hyperparams), "--out", str(out)]
    done = _run_cli([*args, "--node-ip-address", LOOPBACK, "--verbose", "0"], ray_env)
    assert done.returncode == 0, done.stdout + done.stderr
    rows = _rows(out)
    assert len(rows) == 2
    assert all(row["status"] in ("finished", "stopped early") for row in rows.values())
    rates = {float(row["ppo.learning_rate"]) for row in rows.values()}
    assert len(rates) == 2  # sampled, not the file's
    best_file = out / sweep_dir.BEST_HYPERPARAMS_FILE
    best = max(rows.values(), key=lambda r: float(r["best_return"]))
    args = ppo_cli.build_parser().parse_args(["--hyperparams", str(best_file)])
    config, _, _ = ppo_cli.resolve(args)
    assert config.ppo.learning_rate == pytest.approx(float(best["ppo.learning_rate"]))
    assert config.ppo.n_steps == int(best["ppo.n_steps"])
    assert config.policy_kwargs.log_std_init == pytest.approx(
        float(best["policy_kwargs.log_std_init"])
    )
    assert config.env_kwargs[ACCEL] == 0.7
    assert config.eval_episodes == 1  # the rest is the sweep's hyperparameter file
    assert best["trial"] in best_file.read_text()


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind((LOOPBACK, 0))
        return probe.getsockname()[1]


@needs_ray
@pytest.mark.slow
def test_a_sweep_runs_on_a_two_node_cluster_with_address(tmp_path, ray_env):
    ray_cli = str(Path(sys.executable).parent / "ray")
    port = _free_port()
    address = f"{LOOPBACK}:{port}"
    common = ["--node-ip-address", LOOPBACK, "--disable-usage-stats"]
    head = [ray_cli, "start", "--head", f"--port={port}", "--num-cpus=0", *common]
    head += ["--include-dashboard=false", f"--dashboard-port={_free_port()}"]
    head += [f"--ray-client-server-port={_free_port()}", f"--temp-dir={ray_env['RAY_TMPDIR']}"]
    for command in (head, [ray_cli, "start", f"--address={address}", "--num-cpus=2", *common]):
        started = subprocess.run(command, env=ray_env, capture_output=True, text=True, timeout=90)
        assert started.returncode == 0, started.stdout + started.stderr
    # The head has no CPU: a trial can only run on the worker node, never in this process.
    # Each trial steps its envs in two processes (the training default), so it takes both of
    # the worker node's CPUs, and forks its env worker inside Ray's.
    parallel = tmp_path / "parallel.yml"
    entry = {**TINY["TendonWalker-v0"], "vec_env": "parallel"}
    parallel.write_text(yaml.safe_dump({"TendonWalker-v0": entry}))
    out = tmp_path / "cluster"
    args = ["--accel", "0.3", "0.7", "--total-timesteps", "256"]
    args += ["--hyperparams", str(parallel), "--out", str(out), "--verbose", "0"]
    done = _run_cli([*args, "--address", address], ray_env)
    assert done.returncode == 0, done.stdout + done.stderr
    nodes = subprocess.run(
        [sys.executable, "-c", NODES_SCRIPT, address],
        env=ray_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert nodes.returncode == 0, nodes.stderr
    cpus = {node: cpu for node, cpu in json.loads(nodes.stdout.strip().splitlines()[-1])}
    worker = [node for node, cpu in cpus.items() if cpu == 2]
    assert len(cpus) == 2 and len(worker) == 1
    for name, row in _rows(out).items():
        assert row["status"] == "finished"
        reports = _reports(out, name)
        assert {r["node_id"] for r in reports} == set(worker)
        assert {r["node_ip"] for r in reports} == {LOOPBACK}
        _assert_loadable(out / row["run_dir"], 256)


NODES_SCRIPT = """
import json, sys, ray
ray.init(address=sys.argv[1], log_to_driver=False)
print(json.dumps([(n["NodeID"], n["Resources"].get("CPU", 0)) for n in ray.nodes() if n["Alive"]]))
"""


@needs_ray
@pytest.mark.slow
def test_killed_trial_workers_are_retried_then_reported(tmp_path, ray_env, tiny_hyperparams):
    """Trial A's worker is killed once (retried: it finishes from its checkpoint); trial B's
    twice with --max-failures 1 (reported with its error); both run dirs stay loadable."""
    out = tmp_path / "faults"
    args = ["--accel", "0.3", "0.7", "--total-timesteps", "3072", "--max-failures", "1"]
    args += ["--hyperparams", str(tiny_hyperparams), "--out", str(out), "--verbose", "0"]
    driver = _start_cli([*args, "--node-ip-address", LOOPBACK], ray_env, tmp_path / "log")
    a, b = "accel0.3_mass30kg_seed0", "accel0.7_mass30kg_seed0"
    try:
        # Each kill comes after a checkpoint and well before the trial's end (3072 steps), so
        # that it lands mid-run; B's first early enough for a second.  The trial's worker is
        # found by its working directory; the progress is the run directory's, written at
        # once (Tune's result.json is buffered).
        plan = {a: [2304], b: [768, 2304]}
        killed: dict[str, list[int]] = {a: [], b: []}
        deadline = time.monotonic() + 120
        while any(plan.values()):
            assert driver.poll() is None, f"the sweep exited ({driver.returncode}) before {plan}"
            assert time.monotonic() < deadline, f"timed out waiting to kill {plan}"
            for name, thresholds in plan.items():
                entries = checkpoints.list_checkpoints(out / sweep_dir.RUNS_DIR / name)
                workers = _trial_workers(name, ray_env)
                workers = [pid for pid in workers if pid not in killed[name]]
                if thresholds and workers and entries:
                    if entries[-1].steps <= thresholds[0]:
                        os.kill(workers[0], signal.SIGKILL)
                        killed[name].append(workers[0])
                        thresholds.pop(0)
            time.sleep(0.05)
        driver.wait(timeout=150)
    finally:
        if driver.poll() is None:
            driver.kill()
    log = (tmp_path / "log").read_text()
    assert driver.returncode == 1, log
    rows = _rows(out)
    assert rows[a]["status"] == "finished" and rows[a]["error"] == "", rows[a]
    sessions = _sessions(out / rows[a]["run_dir"])
    assert len(sessions) == 2 and sessions[1]["start_step"] > 0  # continued, not restarted
    assert rows[b]["status"] == "error" and "died" in rows[b]["error"].lower(), rows[b]
    assert f"{b}: " in log
    _assert_loadable(out / rows[a]["run_dir"], 3072)
    _assert_loadable(out / rows[b]["run_dir"], 256)


@needs_ray
@pytest.mark.slow
def test_a_local_two_trial_sweep_interrupted_and_resumed_leaves_two_run_directories(
    tmp_path, ray_env, tiny_hyperparams
):
    """One trial at a time; Ctrl-C once one has finished and the other has a checkpoint;
    the same command again finishes the second from its checkpoint and leaves the first."""
    out = tmp_path / "resume"
    args = ["--accel", "0.3", "0.7", "--total-timesteps", "1024", "--max-concurrent", "1"]
    args += ["--hyperparams", str(tiny_hyperparams), "--out", str(out), "--verbose", "0"]
    args += ["--node-ip-address", LOOPBACK]
    a, b = (out / sweep_dir.RUNS_DIR / f"accel{x}_mass30kg_seed0" for x in ("0.3", "0.7"))
    driver = _start_cli(args, ray_env, tmp_path / "log1")
    try:

        def one_finished_one_checkpointed():
            runs = [r for r in (a, b) if (r / layout.FINAL_DIR / layout.MANIFEST_FILE).exists()]
            others = [r for r in (a, b) if r not in runs]
            if (
                len(runs) == 1
                and layout.is_run_dir(others[0])
                and checkpoints.list_checkpoints(others[0])
            ):
                return runs[0], others[0]
            return None

        finished, running = _wait_for(one_finished_one_checkpointed, 120, "progress", driver)
        driver.send_signal(signal.SIGINT)
        driver.wait(timeout=60)
    finally:
        if driver.poll() is None:
            driver.kill()
    assert driver.returncode != 0, (tmp_path / "log1").read_text()
    assert not (running / layout.FINAL_DIR).exists()
    done = _run_cli(args, ray_env)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "sweep resumed" in done.stdout
    assert len(_sessions(finished)) == 1  # not rerun
    sessions = _sessions(running)
    assert len(sessions) == 2 and sessions[1]["start_step"] > 0  # from its checkpoint
    rows = _rows(out)
    assert sorted(rows) == [a.name, b.name]
    for name, row in rows.items():
        assert row["status"] == "finished" and int(row["steps"]) == 1024, row
        assert math.isfinite(float(row["final_return"])) and row["error"] == ""
        run = out / row["run_dir"]
        # The config train/ppo.py resolves from the same flags: the same training.
        flags = ["--accel", row["accel_mps2"], "--total-timesteps", "1024"]
        flags += ["--hyperparams", str(tiny_hyperparams), "--checkpoint-every-steps", "256"]
        assert (
            config_file.load_config(run)
            == ppo_cli.resolve(ppo_cli.build_parser().parse_args(flags))[0]
        )
        for which in ("final", "best", "latest"):
            checkpoints.load_checkpoint(checkpoints.checkpoint_path(run, which))
        _assert_loadable(run, 1024)
        reports = _reports(out, name)
        steps = [r["steps"] for r in reports]
        # Tune keeps a restored trial's reports from its restore on.
        expected = [0, 256, 512, 768, 1024] if run == finished else sorted(steps)
        assert steps == expected and steps[-1] == 1024, steps
        assert {r["node_ip"] for r in reports} == {LOOPBACK}
        assert reports[-1]["policy_return"] == pytest.approx(float(row["final_return"]))
    assert "2 finished" in (out / sweep_dir.MD_FILE).read_text()


@needs_ray
@pytest.mark.slow
def test_a_sweep_over_variants_trains_each_and_string_designs_judges_them(tmp_path, ray_env):
    """Two string designs (no strings, the default) in one grid; the judge reads the sweep,
    evaluates each trial's final checkpoint and its walker's nominal, and writes its tables."""
    entry = dict(TINY["TendonWalker-v0"])
    entry["variants"] = {"none": {"env_kwargs": {"strings": False}}, "today": {}}
    hyperparams = tmp_path / "variants.yml"
    hyperparams.write_text(yaml.safe_dump({"TendonWalker-v0": entry}))
    out = tmp_path / "designs"
    args = ["--accel", "0.7", "--total-timesteps", "512", "--hyperparams", str(hyperparams)]
    args += ["--out", str(out), "--verbose", "0", "--node-ip-address", LOOPBACK]
    done = _run_cli(args, ray_env)
    assert done.returncode == 0, done.stdout + done.stderr
    rows = _rows(out)
    assert sorted(rows) == ["none_accel0.7_mass30kg_seed0", "today_accel0.7_mass30kg_seed0"]
    assert {row["variant"] for row in rows.values()} == {"none", "today"}
    assert (
        config_file.load_config(out / rows["none_accel0.7_mass30kg_seed0"]["run_dir"]).env_kwargs[
            "strings"
        ]
        is False
    )
    judged = tmp_path / "judged"
    script = Path(__file__).resolve().parents[1] / "eval" / "string_designs.py"
    flags = ["--speeds", "--workers", "1"]
    result = subprocess.run(
        [sys.executable, str(script), str(out), "--out", str(judged), *["--seeds", "2"], *flags],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    text = (judged / "string_designs.md").read_text()
    assert "| none | 0 · 0 · 0 |" in text and "| today | 60 · 25/+0.004 · 10 |" in text
    assert "| today | 30 | 0 |" in text  # judged against no strings, seed 0 with seed 0
    with open(judged / "string_designs_episodes.csv") as handle:
        episodes = list(csv.DictReader(handle))
    assert len(episodes) == 2 * 2 * 2  # trials x controllers x held-out seeds
    for name in ("string_stiffness.png", "string_work.png"):
        assert (judged / name).stat().st_size > 10_000
