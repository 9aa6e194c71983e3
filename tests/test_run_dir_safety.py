"""A run directory from elsewhere runs no code, its damaged files are one clear error, and
faults (an interrupted creation or replacement, a second writer, a full disk, settings of
another version) end cleanly."""

from __future__ import annotations

import errno
import importlib.util
import io
import json
import os
import pickle
import re
import shutil
import sys
import zipfile
from pathlib import Path

import pytest

from tendon_walker_env.config.train import ENV_FLAG_KEYWORDS, TrainConfig
from tendon_walker_env.evaluation.evaluator import load_run
from tendon_walker_env.export import export_run
from tendon_walker_env.runs import checkpoints, config_file, files, layout, locking, results
from tendon_walker_env.runs import run_dir as rd
from tendon_walker_env.training import sweep_dir, sweep_tune_state
from tendon_walker_env.training.trainer import train

ROOT = Path(__file__).resolve().parents[1]
ACCEL = ENV_FLAG_KEYWORDS["accel"]
SHORT = {ACCEL: 0.7, "healthy_pitch_range_rad": (-0.1, 0.1)}
"""Episodes that end within a few steps, so every evaluation is quick."""


def _script(folder: str, name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_cli", ROOT / folder / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(ROOT / folder))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(ROOT / folder))
    return module


def tiny(**changes) -> TrainConfig:
    config = TrainConfig.from_dict(
        {
            "env_kwargs": SHORT,
            "total_timesteps": 256,
            "n_envs": 2,
            "checkpoint_every_steps": 128,
            "eval_every_steps": 128,
            "eval_episodes": 1,
            "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
        }
    )
    return config.replace(**changes)


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("safety") / "run"
    train(tiny(), run, verbose=0)
    return run


@pytest.fixture
def run(base_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(base_run, copy)
    return copy


# --------------------------------------------------------------------------- payloads
class Payload:
    """Unpickling it creates the marker file (no shell involved)."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _payload(marker: Path) -> bytes:
    return pickle.dumps(Payload(marker))


def _rehash(checkpoint: Path) -> None:
    """Make the manifest match the (planted) files, as a hostile sender would."""
    path = checkpoint / layout.MANIFEST_FILE
    manifest = json.loads(path.read_text())
    manifest["sha256"] = {
        name: files.file_sha256(checkpoint / name)
        for name in manifest["sha256"]
        if (checkpoint / name).exists()
    }
    for name in (layout.MODEL_FILE, layout.STATISTICS_FILE, layout.LEGACY_STATISTICS_FILE):
        if (checkpoint / name).exists():
            manifest["sha256"][name] = files.file_sha256(checkpoint / name)
    path.write_text(json.dumps(manifest))


def _replace_zip_entry(model_file: Path, entry: str, data: bytes) -> None:
    with zipfile.ZipFile(model_file) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    entries[entry] = data
    with zipfile.ZipFile(model_file, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)


def _torch_payload(marker: Path) -> bytes:
    """A torch.save file whose pickle carries the payload."""
    import torch

    buffer = io.BytesIO()
    torch.save({"weight": Payload(marker)}, buffer)
    return buffer.getvalue()


def _plant(run: Path, target: str, marker: Path) -> None:
    checkpoints = [
        run / layout.BEST_DIR,
        run / layout.FINAL_DIR,
        *(run / layout.CHECKPOINTS_DIR).iterdir(),
    ]
    for checkpoint in checkpoints:
        model = checkpoint / layout.MODEL_FILE
        if target == "statistics":
            (checkpoint / layout.STATISTICS_FILE).write_bytes(_payload(marker))
        elif target in ("data", "pytorch_variables.pth"):
            _replace_zip_entry(model, target, _payload(marker))
        elif target in ("policy.pth", "policy.optimizer.pth"):
            _replace_zip_entry(model, target, _torch_payload(marker))
        elif target == "checkpoint.json":
            (checkpoint / layout.MANIFEST_FILE).write_bytes(_payload(marker))
            continue
        elif target == "old pickle":
            (checkpoint / layout.STATISTICS_FILE).unlink()
            (checkpoint / layout.LEGACY_STATISTICS_FILE).write_bytes(_payload(marker))
            manifest = json.loads((checkpoint / layout.MANIFEST_FILE).read_text())
            manifest["format_version"] = 1
            manifest["sha256"].pop(layout.STATISTICS_FILE)
            (checkpoint / layout.MANIFEST_FILE).write_text(json.dumps(manifest))
        if target not in ("config.yaml", "metadata.json", "config tag"):
            _rehash(checkpoint)
    if target == "config.yaml":
        (run / layout.CONFIG_FILE).write_bytes(_payload(marker))
    elif target == "config tag":
        (run / layout.CONFIG_FILE).write_text(
            f"!!python/object/apply:builtins.open ['{marker}', w]\n"
        )
    elif target == "metadata.json":
        (run / layout.METADATA_FILE).write_bytes(_payload(marker))


TARGETS = [
    "statistics",
    "data",
    "policy.pth",
    "policy.optimizer.pth",
    "pytorch_variables.pth",
    "checkpoint.json",
    "config.yaml",
    "config tag",
    "metadata.json",
    "old pickle",
]


def _attempt(action, marker: Path) -> str:
    try:
        action()
    except (layout.RunDirError, ValueError) as err:
        outcome = f"refused: {err}"
    except SystemExit as err:
        outcome = f"exit {err.code}"
    else:
        outcome = "ok"
    assert not marker.exists(), f"the payload ran ({outcome})"
    return outcome


@pytest.mark.parametrize("target", TARGETS)
def test_a_payload_in_any_file_a_loader_reads_never_runs(run, tmp_path, target, capsys):
    marker = tmp_path / "marker"
    _plant(run, target, marker)
    # Resume needs something to train: drop final/ so it starts from the last checkpoint.
    outcomes = {
        "evaluate": _attempt(lambda: load_run(run, "best"), marker),
        "export": _attempt(lambda: export_run(run, tmp_path / "export"), marker),
        "heldout": _attempt(
            lambda: _script("train", "heldout").main([str(run), "--seeds", "1"]), marker
        ),
    }
    shutil.rmtree(run / layout.FINAL_DIR, ignore_errors=True)
    outcomes["resume"] = _attempt(
        lambda: train(tiny(total_timesteps=320), run, resume=True, verbose=0), marker
    )
    outcomes["convert without --trust-pickles"] = _attempt(
        lambda: _script("train", "convert_run").main([str(run)]), marker
    )
    capsys.readouterr()
    loads = {k: o for k, o in outcomes.items() if k != "convert without --trust-pickles"}
    if target in ("data", "pytorch_variables.pth"):  # never read: loading succeeds
        assert set(loads.values()) == {"ok"}, outcomes
    elif target == "policy.optimizer.pth":  # read by resume only
        assert [k for k, o in loads.items() if o != "ok"] == ["resume"], outcomes
    else:
        assert "ok" not in loads.values(), outcomes
    if target == "old pickle":
        refusal = outcomes["evaluate"]
        assert "convert_run.py" in refusal and "--trust-pickles" in refusal
        assert outcomes["convert without --trust-pickles"] == "ok"  # main() returned 2
        assert _script("train", "convert_run").main([str(run)]) == 2


def test_a_payload_in_the_sweep_state_is_refused_before_ray_reads_it(tmp_path):
    marker = tmp_path / "marker"
    experiment = tmp_path / sweep_dir.TUNE_DIR
    experiment.mkdir()
    (experiment / "tuner.pkl").write_bytes(b"state")
    (experiment / "experiment_state-1.json").write_text("{}")
    with pytest.raises(ValueError, match=r"tune_state\.json is missing"):
        sweep_tune_state.check_tune_state(tmp_path)  # a sweep killed hard: no record
    sweep_tune_state.record_tune_state(tmp_path)
    sweep_tune_state.check_tune_state(tmp_path)  # as this code left it
    (experiment / "tuner.pkl").write_bytes(_payload(marker))
    with pytest.raises(
        ValueError, match=r"differs from .*tune_state\.json \(1 files: tuner\.pkl\)"
    ):
        sweep_tune_state.check_tune_state(tmp_path)
    (experiment / "trial").mkdir()
    (experiment / "trial" / "params.pkl").write_bytes(_payload(marker))
    with pytest.raises(ValueError, match=r"2 files"):
        sweep_tune_state.check_tune_state(tmp_path)
    assert not marker.exists()


# --------------------------------------------------------------------------- damaged files
@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (
            lambda r: (r / layout.METADATA_FILE).write_bytes(b"\xff\xfe{}"),
            r"metadata\.json is corrupt: not UTF-8",
        ),
        (
            lambda r: (r / layout.METADATA_FILE).write_text("[1, 2]"),
            r"metadata\.json is corrupt: a JSON list",
        ),
        (
            lambda r: (r / layout.METADATA_FILE).write_text("{"),
            r"metadata\.json is corrupt \(not valid JSON",
        ),
        (lambda r: _drop_env_key(r, "observation_shape"), r"metadata\.json: 'env' has no 'obs"),
        (lambda r: (r / layout.METADATA_FILE).unlink(), r"metadata\.json is missing"),
        (lambda r: (r / layout.CONFIG_FILE).write_bytes(b"\xff"), r"config\.yaml is not UTF-8"),
        (lambda r: (r / layout.CONFIG_FILE).write_text("- 1\n"), r"config\.yaml is not a valid"),
        (
            lambda r: (r / layout.BEST_DIR / layout.MANIFEST_FILE).write_bytes(b"\x80"),
            r"best/checkpoint\.json is corrupt: not UTF-8",
        ),
        (
            lambda r: (r / layout.BEST_DIR / layout.MANIFEST_FILE).write_text("[]"),
            r"best/checkpoint\.json is corrupt: a JSON list",
        ),
        (
            lambda r: _drop_manifest_key(r, "observation_shape"),
            r"best/checkpoint\.json: 'observation_shape' is None",
        ),
        (lambda r: _drop_manifest_key(r, "steps"), r"best/checkpoint\.json: 'steps' is None"),
    ],
)
def test_a_damaged_file_is_one_error_naming_it(run, damage, message, capsys):
    damage(run)
    with pytest.raises(layout.RunDirError, match=message):
        load_run(run, "best")
    assert _script("train", "heldout").main is not None
    with pytest.raises(SystemExit) as done:
        _script("train", "heldout").main([str(run), "--seeds", "1"])
    assert done.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "\n".join(err) and err[-1].startswith("heldout.py: error: ")
    assert re.search(message, err[-1]) and "no config.yaml" not in err[-1]


def _drop_env_key(run: Path, key: str) -> None:
    info = json.loads((run / layout.METADATA_FILE).read_text())
    del info["env"][key]
    (run / layout.METADATA_FILE).write_text(json.dumps(info))


def _drop_manifest_key(run: Path, key: str) -> None:
    path = run / layout.BEST_DIR / layout.MANIFEST_FILE
    manifest = json.loads(path.read_text())
    del manifest[key]
    path.write_text(json.dumps(manifest))


# --------------------------------------------------------------------------- faults
def test_a_half_created_run_directory_is_recognised_and_overwrite_replaces_it(tmp_path):
    run = tmp_path / "half"
    run.mkdir()
    # an older version's Ctrl-C
    (run / layout.CONFIG_FILE).write_text(config_file.dump_config(tiny()))
    assert layout.is_incomplete_run_dir(run)
    with pytest.raises(layout.RunDirError, match=r"incomplete run directory .* --overwrite"):
        train(tiny(total_timesteps=128), run, verbose=0)
    with pytest.raises(layout.RunDirError, match=r"metadata\.json is missing"):
        load_run(run)
    summary = train(tiny(total_timesteps=128), run, overwrite=True, verbose=0)
    assert summary.status == "finished" and layout.is_run_dir(run)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_creation_is_atomic_a_failure_leaves_no_directory(tmp_path, monkeypatch):
    run = tmp_path / "new"

    def fail(*args, **kwargs):
        raise KeyboardInterrupt  # Ctrl-C while the metadata is being written

    monkeypatch.setattr(rd, "write_metadata", fail)
    with pytest.raises(KeyboardInterrupt):
        train(tiny(total_timesteps=128), run, verbose=0)
    assert list(tmp_path.iterdir()) == []


def test_a_kill_between_the_two_renames_of_best_keeps_a_loadable_best(run, monkeypatch):
    before = checkpoints.read_manifest(run / layout.BEST_DIR)
    monkeypatch.setattr(files, "_exchange", lambda a, b: False)  # a file system without it
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise SystemExit("killed")  # between the two renames
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    loaded = checkpoints.load_checkpoint(run / layout.FINAL_DIR)
    with pytest.raises(SystemExit):
        checkpoints.save_checkpoint(
            run / layout.BEST_DIR, loaded.model, loaded.statistics, reason="best"
        )
    monkeypatch.setattr(os, "replace", real)
    assert not (run / layout.BEST_DIR).exists()
    previous = checkpoints.checkpoint_path(run, "best")
    assert previous.name.startswith(".old-best")
    _, checkpoint = load_run(run, "best")
    assert checkpoint.manifest["steps"] == before["steps"]
    # The next resume restores it rather than deleting both copies.
    train(tiny(total_timesteps=320), run, resume=True, verbose=0)
    assert checkpoints.read_manifest(run / layout.BEST_DIR)["steps"] >= before["steps"]
    assert not [p for p in run.iterdir() if p.name.startswith(".")]


def test_replacing_a_checkpoint_exchanges_it_atomically(run):
    loaded = checkpoints.load_checkpoint(run / layout.FINAL_DIR)
    checkpoints.save_checkpoint(
        run / layout.BEST_DIR, loaded.model, loaded.statistics, reason="best"
    )
    assert checkpoints.read_manifest(run / layout.BEST_DIR)["reason"] == "best"
    assert not [p for p in run.iterdir() if p.name.startswith(".")]


def test_a_second_writer_is_refused_naming_the_run(run, capsys):
    held = locking.lock(run)
    try:
        with pytest.raises(layout.RunDirError, match=f"run directory {run} is in use"):
            train(tiny(total_timesteps=320), run, resume=True, verbose=0)
        with pytest.raises(layout.RunDirError, match="in use"):
            train(tiny(), run, overwrite=True, verbose=0)
        ppo = _script("train", "ppo")
        code = ppo.main(["--resume", str(run), "--total-timesteps", "320"])
        assert code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and str(run) in err[0] and "in use" in err[0]
    finally:
        held.release()
    assert not (run / layout.LOCK_FILE).exists()
    train(tiny(total_timesteps=320), run, resume=True, verbose=0)


@pytest.mark.parametrize("where", ["checkpoint", "evaluation"])
def test_a_full_disk_is_one_line_and_the_last_checkpoint_survives(run, where, monkeypatch, capsys):
    from tendon_walker_env.runs import vec_normalize

    shutil.rmtree(run / layout.FINAL_DIR)
    last = checkpoints.list_checkpoints(run)[-1]

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(run / "somefile"))

    if where == "checkpoint":
        monkeypatch.setattr(vec_normalize, "save_statistics", full)
    else:
        monkeypatch.setattr(results, "write_evaluations", full)
    ppo = _script("train", "ppo")
    code = ppo.main(["--resume", str(run), "--total-timesteps", "512"])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no space left on device" in err[0], err
    assert (
        f"keeps its last complete checkpoint {checkpoints.list_checkpoints(run)[-1].path} "
        in err[0]
    )
    monkeypatch.undo()
    checkpoints.load_checkpoint(last.path)
    assert checkpoints.list_checkpoints(run)[-1].steps >= last.steps
    assert not [p for p in run.rglob(".tmp-*")]


def test_resume_refuses_a_run_of_other_settings_as_evaluation_does(run):
    info = json.loads((run / layout.METADATA_FILE).read_text())
    info["env"]["settings"]["controller"]["hip_kp"] += 1.0  # another version's gain
    (run / layout.METADATA_FILE).write_text(json.dumps(info))
    with pytest.raises(layout.RunDirError, match="settings differ") as evaluation:
        load_run(run, "best")
    with pytest.raises(layout.RunDirError, match="settings differ") as resume:
        train(tiny(total_timesteps=320), run, resume=True, verbose=0)
    assert str(evaluation.value) == str(resume.value)
