"""TendonWalker: learning energy-efficient walking on a tendon-driven MuJoCo biped.

Importing the package registers ``TendonWalker-v0`` with Gymnasium::

    import gymnasium
    import tendon_walker_env  # noqa: F401

    env = gymnasium.make("TendonWalker-v0", accel_mps2=0.7)

``gymnasium.make("tendon_walker_env:TendonWalker-v0")`` works without the import.
Registration does not import MuJoCo; the environment module loads on first ``make``.
"""

from __future__ import annotations

import gymnasium

__version__ = "0.1.0"

ENV_ID = "TendonWalker-v0"
MAX_EPISODE_STEPS = 1000
"""Steps per episode before truncation (20 s at the 30 kg default's 20 ms control period)."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="tendon_walker_env.envs.tendon_walker:TendonWalkerEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "__version__"]
