"""The run directory: what a training writes and evaluation and export read (:mod:`.run_dir`:
layout, metadata, checkpoints; :mod:`.vec_normalize`: the observation statistics, with a
compiled training step).  Imports neither the trainer nor the evaluation."""

import tendon_walker_env.tasks  # noqa: F401  (the reward terms a config.yaml's env config fills in)
