"""Shared test set-up: headless rendering before anything imports MuJoCo; and, where
``TENDON_WALKER_REQUIRE_COMPILED=1`` (CI sets it), a session that fails at once if either
compiled extension is missing, instead of skipping the tests that compare it with Python
(both are optional at install time, so a C file that stops compiling would otherwise pass)."""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def pytest_sessionstart(session):
    if os.environ.get("TENDON_WALKER_REQUIRE_COMPILED") != "1":
        return
    from tendon_walker_env.runs.vec_normalize import COMPILED_STEP_AVAILABLE
    from tendon_walker_env.sim import native

    missing = [
        name
        for name, built in (
            ("tendon_walker_env.sim._native", native.available()),
            ("tendon_walker_env.runs._vec_normalize", COMPILED_STEP_AVAILABLE),
        )
        if not built
    ]
    if missing:
        raise pytest.UsageError(
            f"TENDON_WALKER_REQUIRE_COMPILED=1 but not built: {', '.join(missing)} (a C "
            "compiler error at install time; reinstall with `pip install -e .` to see it)"
        )
