"""Hostile input to every entry point (``train/``, ``eval/``, ``policies/``, ``bench/``):
each refusal is one line naming the flag, path or file and what is allowed, exit status 2,
before any work and with nothing written.  Families, each parametrised over the scripts:
a repeated flag; a bad output path; a bad run or export directory to read; YAML aliases
and huge inputs (bounded messages); and the specific cases that once fell short."""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import sys
from pathlib import Path

import pytest

from tendon_walker_env import cli
from tendon_walker_env.config import hyperparameters as config_hyperparams

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "docs" / "runs" / "bench_accel0.7_seed0"
EXPORT = ROOT / "policies" / "accel0.7_30kg"
SCRIPTS = sorted(
    str(path.relative_to(ROOT))
    for folder in ("train", "eval", "policies", "bench")
    for path in (ROOT / folder).glob("*.py")
)
NOT_YET: dict[str, str] = {}
"""Scripts whose parser is not (yet) the shared one, with why."""
MAX_MESSAGE_BYTES = 2000


def _load(script: str):
    path = ROOT / script
    if str(path.parent) not in sys.path:  # train/heldout.py and sweep.py import ppo
        sys.path.insert(0, str(path.parent))
    name = "hostile_" + script.replace("/", "_").removesuffix(".py")
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def _marked(scripts):
    return [
        pytest.param(s, marks=pytest.mark.xfail(reason=NOT_YET[s], strict=True))
        if s in NOT_YET
        else s
        for s in scripts
    ]


def _refused(call, capsys) -> str:
    """stderr of ``call()``, which must exit 2 with one error line after argparse's usage."""
    with pytest.raises(SystemExit) as done:
        call()
    err = capsys.readouterr().err
    assert done.value.code == 2, err
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert len(errors) == 1, err
    assert err.rstrip("\n").splitlines()[-1] == errors[0], err  # the error is the last line
    assert len(err.encode()) < MAX_MESSAGE_BYTES + 3000  # usage + one bounded line
    assert len(errors[0].encode()) < MAX_MESSAGE_BYTES
    return errors[0]


def _parse(script: str, argv: list[str]):
    return lambda: _load(script).build_parser().parse_args(argv)


# ----------------------------------------------------------------- one parser layer
def test_every_script_is_listed_and_builds_its_parser_from_the_shared_one():
    assert len(SCRIPTS) >= 21
    for script in SCRIPTS:
        text = (ROOT / script).read_text()
        if script in NOT_YET:
            continue
        assert "argparse.ArgumentParser(" not in text, script
        assert "def build_parser" in text, script


@pytest.mark.parametrize("script", _marked(SCRIPTS))
def test_the_parser_is_the_shared_one(script):
    assert isinstance(_load(script).build_parser(), cli.ArgumentParser)


def _single_flags(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [
        action
        for action in parser._actions
        if action.option_strings and not isinstance(action, cli.REPEATABLE_ACTIONS)
    ]


@pytest.mark.parametrize("script", _marked(SCRIPTS))
def test_a_repeated_flag_is_refused_naming_it(script, capsys):
    parser = _load(script).build_parser()
    flags = _single_flags(parser)
    assert flags, script
    for action in flags:
        flag = action.option_strings[-1]
        for argv in ([flag, "1", flag, "1"], [f"{flag}=1", flag, "2"]):
            line = _refused(lambda argv=argv: parser.parse_args(argv), capsys)
            assert flag in line and "more than once" in line, (script, line)


@pytest.mark.parametrize(
    ("script", "argv", "flag"),
    [
        ("train/sweep.py", ["--accel", "0.3", "--accel", "0.7", "--out", "x"], "--accel"),
        ("train/sweep.py", ["--acc", "0.3", "--accel", "0.7", "--out", "x"], "--accel"),
        ("train/ppo.py", ["--env-kwargs", "a=1", "--env-kwargs", "b=2"], "--env-kwargs"),
        ("train/heldout.py", [str(RUN), "--env-kwargs", "a=1", "--env-kwargs", "b=2"], "--env"),
        ("eval/evaluate.py", ["--masses", "30", "--masses", "0.5"], "--masses"),
        ("train/ppo.py", ["--progress-bar", "--no-progress-bar"], "--progress-bar"),
    ],
)
def test_the_cases_of_repeated_flags(script, argv, flag, capsys):
    assert flag in _refused(_parse(script, argv), capsys)


def test_an_append_flag_may_repeat(capsys):
    args = (
        _load("eval/recovery_curves.py")
        .build_parser()
        .parse_args(["--out", "unused", "--run-dir", str(RUN), "--run-dir", str(RUN)])
    )
    assert args.run_dir == [RUN, RUN]


def test_a_value_after_the_end_of_flags_is_not_a_flag():
    parser = cli.ArgumentParser(prog="t")
    parser.add_argument("--x")
    parser.add_argument("rest", nargs="*")
    assert parser.parse_args(["--x", "1", "--", "--x"]).rest == ["--x"]
    assert parser.parse_args(["--x", "-1"]).x == "-1"


# ----------------------------------------------------------------- outputs
OUTPUTS = [
    ("train/ppo.py", "--run-dir", "dir"),
    ("train/sweep.py", "--out", "dir"),
    ("train/sweep.py", "--best-out", "file"),
    ("train/plot.py", "--out", "file"),
    ("train/heldout.py", "--out", "dir"),
    ("eval/evaluate.py", "--out", "dir"),
    ("eval/recovery_curves.py", "--out", "dir"),
    ("eval/energy_cycle.py", "--out", "dir"),
    ("eval/nominal_walk.py", "--out", "dir"),
    ("eval/tendon_table.py", "--out", "dir"),
    ("eval/filmstrip.py", "--out", "dir"),
    ("eval/chatter_table.py", "--out", "dir"),
    ("eval/speed_tracking.py", "--out", "dir"),
    ("eval/tune_controller.py", "--out", "file"),
    ("policies/export.py", "--out", "dir"),
    ("bench/bench_sweep.py", "--out", "dir"),
]
"""Every flag of a script that names something to write, and whether a directory or file."""
SUFFIX = {"train/sweep.py": ".yml", "train/plot.py": ".png", "eval/tune_controller.py": ".json"}


def _bad_outputs(tmp_path: Path, suffix: str) -> dict[str, str]:
    existing = tmp_path / "existing_file"
    existing.write_text("keep me")
    return {
        "under a file": str(existing / f"out{suffix}"),
        "in /proc": f"/proc/tendon-walker-test/out{suffix}",
        "in /sys": f"/sys/tendon-walker-test{suffix}",
        "in /dev": f"/dev/tendon-walker-test{suffix}",
        "name over 255 bytes": str(tmp_path / ("n" * 300 + suffix)),
        "unicode name over 255 bytes": str(tmp_path / ("é" * 130 + suffix)),
        "newline": str(tmp_path / f"a\nb{suffix}"),
        "empty": "",
        "dash": "-",
        "directory for a file" if suffix else "file for a directory": str(
            tmp_path if suffix else existing
        ),
    }


@pytest.mark.parametrize(
    "case",
    ["under a file", "in /proc", "in /sys", "in /dev", "name over 255 bytes",
     "unicode name over 255 bytes", "newline", "empty", "dash", "wrong kind"],
)  # fmt: skip
@pytest.mark.parametrize(("script", "flag", "kind"), OUTPUTS)
def test_a_bad_output_path_is_refused_naming_the_flag_writing_nothing(
    script, flag, kind, case, tmp_path, capsys
):
    suffix = SUFFIX.get(script, "") if kind == "file" else ""
    paths = _bad_outputs(tmp_path, suffix)
    path = paths.get(case) or next(v for k, v in paths.items() if "for a" in k)
    before = sorted(p.name for p in tmp_path.iterdir())
    line = _refused(_parse(script, [flag, path]), capsys)
    assert f"argument {flag}" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert (tmp_path / "existing_file").read_text() == "keep me"


def test_the_output_types_accept_good_paths_and_leave_nothing(tmp_path):
    assert cli.output_dir(str(tmp_path / "new" / "deeper")) == tmp_path / "new" / "deeper"
    assert cli.output_file(".png")(str(tmp_path / "new" / "x.png")) == tmp_path / "new" / "x.png"
    assert cli.output_dir("é" * 100) == Path("é" * 100)  # 200 bytes: allowed
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(argparse.ArgumentTypeError, match=r"does not end in \.png"):
        cli.output_file(".png")(str(tmp_path / "x.jpg"))


# ----------------------------------------------------------------- directories to read
READERS = [
    ("train/ppo.py", ["--resume"]),
    ("train/plot.py", []),
    ("train/heldout.py", []),
    ("eval/evaluate.py", ["--out", "unused", "--run-dir"]),
    ("eval/recovery_curves.py", ["--out", "unused", "--source", "policy", "--run-dir"]),
    ("eval/energy_cycle.py", ["--out", "unused", "--source", "policy", "--run-dir"]),
    ("policies/export.py", ["--out", "unused", "--run-dir"]),
    ("bench/bench_policy.py", ["--run-dir"]),
]


@pytest.mark.parametrize("case", ["missing", "a file", "not a run", "in /proc", "empty"])
@pytest.mark.parametrize(("script", "before"), READERS)
def test_a_bad_run_directory_is_refused_naming_it(script, before, case, tmp_path, capsys):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "not_a_run").mkdir()
    path = {
        "missing": str(tmp_path / "missing"),
        "a file": str(tmp_path / "a_file"),
        "not a run": str(tmp_path / "not_a_run"),
        "in /proc": "/proc/self",
        "empty": "",
    }[case]
    line = _refused(_parse(script, [*before, path]), capsys)
    assert repr(path) in line or case == "in /proc", line
    assert "run directory" in line or "/proc" in line or "not a path" in line


@pytest.mark.parametrize("script", ["bench/bench_policy.py"])
@pytest.mark.parametrize("case", ["missing", "a file", "a run directory"])
def test_a_bad_export_directory_is_refused_naming_it(script, case, tmp_path, capsys):
    (tmp_path / "a_file").write_text("x")
    path = {"missing": tmp_path / "nope", "a file": tmp_path / "a_file", "a run directory": RUN}
    line = _refused(_parse(script, ["--policy", str(path[case])]), capsys)
    assert "--policy" in line and "export directory" in line


def test_bench_policy_of_a_missing_run_directory_exits_2_naming_it(tmp_path, capsys):
    module = _load("bench/bench_policy.py")
    line = _refused(lambda: module.main(["--run-dir", str(tmp_path / "gone")]), capsys)
    assert "--run-dir" in line and "gone" in line and "does not exist" in line


# ----------------------------------------------------------------- YAML and huge inputs
BOMB = """a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
TendonWalker-v0: {n_envs: *d, ppo: {n_steps: *d}}
"""


@pytest.mark.parametrize(
    "text",
    [BOMB, "x: &anchor 1\nTendonWalker-v0: {n_envs: 2}\n", "TendonWalker-v0: {<<: *a}\n"],
    ids=["bomb", "anchor", "alias"],
)
def test_yaml_anchors_and_aliases_are_refused(text, tmp_path):
    path = tmp_path / "h.yml"
    path.write_text(text)
    with pytest.raises(ValueError, match="") as refused:
        config_hyperparams.load_hyperparameters(path, "TendonWalker-v0", 30.0)
    message = str(refused.value)
    assert str(path) in message and len(message) < MAX_MESSAGE_BYTES
    assert "\n" not in message


@pytest.mark.parametrize("script", ["train/ppo.py", "train/sweep.py", "bench/bench_train.py"])
def test_a_yaml_bomb_as_hyperparams_is_one_short_line(script, tmp_path, capsys):
    bomb = tmp_path / "bomb.yml"
    bomb.write_text(BOMB)
    out = tmp_path / "out"
    argv = ["--hyperparams", str(bomb)]
    argv += {"train/ppo.py": ["--run-dir", str(out)], "train/sweep.py": ["--out", str(out)]}.get(
        script, []
    )
    module = _load(script)
    line = _refused(lambda: module.main(argv), capsys)
    assert "aliases" in line and str(bomb) in line
    assert not out.exists()


def test_a_huge_hyperparameter_file_is_refused_by_size(tmp_path):
    path = tmp_path / "huge.yml"
    path.write_text(
        "TendonWalker-v0:\n  n_envs: 2\n" + "#" * (config_hyperparams.MAX_YAML_BYTES + 1)
    )
    with pytest.raises(ValueError, match="larger than"):
        config_hyperparams.load_hyperparameters(path, "TendonWalker-v0", 30.0)


@pytest.mark.parametrize(
    "text",
    [
        "TendonWalker-v0:\n  n_envs: [" + ", ".join(["1"] * 100_000) + "]\n",
        "TendonWalker-v0:\n  " + "k" * 200_000 + ": 1\n",
        "TendonWalker-v0:\n  ppo: " + "[" * 5000 + "]" * 5000 + "\n",
        "TendonWalker-v0:\n  n_envs: '" + "x" * 300_000 + "'\n",
        "\xff\xfe not utf-8",
        "[" * 100_000,
    ],
    ids=["long list", "long key", "deep nesting", "long string", "not utf-8", "unclosed"],
)
def test_hyperparameter_errors_are_bounded(text, tmp_path):
    path = tmp_path / "h.yml"
    path.write_bytes(text.encode("latin-1") if "\xff" in text else text.encode())
    with pytest.raises(ValueError) as refused:
        config_hyperparams.resolve_train_config(path)
    assert len(str(refused.value)) < MAX_MESSAGE_BYTES and "\n" not in str(refused.value)


@pytest.mark.parametrize(
    ("script", "argv"),
    [
        ("train/ppo.py", ["--accel", "x" * 100_000]),
        ("train/ppo.py", ["--env-kwargs", "k" * 100_000 + "=1", "--run-dir", "{tmp}/r"]),
        ("train/ppo.py", ["--env-kwargs", "x" * 100_000, "--run-dir", "{tmp}/r"]),
        ("train/ppo.py", ["--seed", "9" * 4000]),
        ("eval/evaluate.py", ["--prefix", "p" * 100_000]),
        ("eval/nominal_walk.py", ["--mass", "1" * 5000]),
        ("eval/nominal_walk.py", ["--seed", "9" * 4000]),
        ("eval/recovery_curves.py", ["--source", "s" * 100_000]),
        ("train/plot.py", [str(RUN), "--metrics", "m" * 100_000]),
        ("policies/export.py", ["--checkpoint", "c" * 100_000]),
        ("eval/nominal_walk.py", ["--" + "x" * 100_000]),
    ],
)
def test_error_messages_stay_small_for_huge_inputs(script, argv, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    module = _load(script)
    _refused(lambda: module.main(argv), capsys)


# ----------------------------------------------------------------- the specific cases
@pytest.mark.parametrize("script", ["eval/evaluate.py"])
def test_an_over_long_prefix_is_refused_before_any_work(script, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["--run-dir", str(RUN), "--out", str(out), "--prefix", "p" * 252]
    line = _refused(_parse(script, argv), capsys)
    assert "--prefix" in line and "251" in line
    assert _load(script).build_parser().parse_args([*argv[:-1], "p" * 251]).prefix == "p" * 251
    for bad in ("", ".", "..", "a/b", "a\nb", "a\0b"):
        assert "--prefix" in _refused(_parse(script, [*argv[:-1], bad]), capsys)
    assert not out.exists()


def test_evaluate_with_ten_steps_writes_its_tables(tmp_path, capsys):
    module = _load("eval/evaluate.py")
    argv = ["--run-dir", str(RUN), "--out", str(tmp_path / "e"), "--seeds", "1"]
    argv += ["--accels", "0.7", "--max-episode-steps", "10", "--workers", "1", "--no-progress"]
    assert module.main(argv) == 0
    assert {p.suffix for p in (tmp_path / "e").iterdir()} == {".csv", ".md", ".png"}


@pytest.mark.parametrize("source", ["nominal", "policy"])
def test_recovery_curves_with_ten_steps_writes_its_files(source, tmp_path, capsys):
    module = _load("eval/recovery_curves.py")
    argv = ["--source", source, "--out", str(tmp_path / "c"), "--seeds", "1"]
    argv += ["--accel-count", "3", "--max-episode-steps", "10", "--workers", "1"]
    argv += ["--no-progress"]
    argv += ["--run-dir", str(RUN)] if source == "policy" else ["--masses", "30"]
    argv += [] if source == "policy" else ["--speeds", "0.8", "--ramp-accels", "0.7"]
    assert module.main(argv) == 0
    assert any(p.suffix == ".png" for p in (tmp_path / "c").iterdir())


def _fake_run(tmp_path: Path, config: bytes) -> Path:
    run = tmp_path / "run"
    shutil.copytree(RUN, run, ignore=shutil.ignore_patterns("best", "final", "checkpoints"))
    (run / "config.yaml").write_bytes(config)
    return run


@pytest.mark.parametrize(
    "config",
    [b"::: [garbage", b"- a list\n", b"\xff\xfe\x00", BOMB.encode(), b"env_id: 3\n"],
    ids=["invalid", "a list", "binary", "aliases", "wrong type"],
)
def test_plot_of_a_garbage_config_is_one_line_naming_it(config, tmp_path, capsys):
    run = _fake_run(tmp_path, config)
    before = sorted(p.name for p in run.iterdir())
    module = _load("train/plot.py")
    line = _refused(lambda: module.main([str(run)]), capsys)
    assert "config.yaml" in line
    assert sorted(p.name for p in run.iterdir()) == before


def test_plot_refuses_a_bad_out_before_reading_anything(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    module = _load("train/plot.py")
    for out in (tmp_path / "f" / "x.png", tmp_path, "/proc/x.png", tmp_path / "x.txt"):
        assert "--out" in _refused(
            lambda out=out: module.main([str(RUN), "--out", str(out)]), capsys
        )


def test_a_rejected_sweep_writes_nothing(tmp_path, capsys):
    pytest.importorskip("ray")
    from tendon_walker_env.training import sweep, sweep_spec

    out = tmp_path / "sweep"
    spec = sweep_spec.SweepSpec(
        mode="grid",
        accels_mps2=(0.7,),
        hyperparams=str(config_hyperparams.hyperparameter_file("ppo")),
        overrides={"total_timesteps": 2048},
    )
    for address, ip in (("auto", "127.0.0.2"), ("not an address", None), ("local", "nope")):
        with pytest.raises(ValueError):
            sweep.run_sweep(spec, out, address=address, node_ip_address=ip)
        assert not out.exists()
    module = _load("train/sweep.py")
    for argv in (
        ["--address", "auto", "--node-ip-address", "127.0.0.2"],
        ["--address", "bogus"],
        ["--accel", "9"],
        ["--accel", "nan"],
        ["--mass", "-1"],
    ):
        line = _refused(lambda argv=argv: module.main([*argv, "--out", str(out)]), capsys)
        assert "error" in line
        assert not out.exists()


def test_the_battery_cases_fixed(tmp_path, capsys):
    ppo = _load("train/ppo.py")
    run = str(tmp_path / "r")
    line = _refused(lambda: ppo.main(["--total-timesteps", str(10**30), "--run-dir", run]), capsys)
    assert "--total-timesteps" in line and "at most" in line
    line = _refused(_parse("train/ppo.py", ["--run-dir", str(tmp_path / "a\u202eb")]), capsys)
    assert "--run-dir" in line and "format character" in line
    for step in ("\u0663", "9" * 40):
        assert "--checkpoint" in _refused(
            _parse("train/heldout.py", [str(RUN), "--checkpoint", step]), capsys
        )
    assert list(tmp_path.iterdir()) == []
