"""The run directory: what a training writes and evaluation and export read.

- :mod:`.layout`: the names of its files, the format versions, the errors naming a bad file,
  whether a path holds a run;
- :mod:`.files`: atomic writes and directory exchanges, bounded JSON reads, SHA-256;
- :mod:`.locking`: the run's lock, one writer at a time;
- :mod:`.run_dir`: creating a run directory;
- :mod:`.config_file`: ``config.yaml``, the resolved training config;
- :mod:`.metadata`: ``metadata.json`` and ``command.txt``, the env layout and provenance;
- :mod:`.results`: ``evaluations.csv`` and ``summary.json``;
- :mod:`.checkpoints`: writing, finding and loading checkpoints;
- :mod:`.model`: a checkpoint's PPO, its weights read as weights only;
- :mod:`.vec_normalize`: the observation statistics, with a compiled training step;
- :mod:`.convert`: converting a run of the old (pickle) checkpoint format.

Imports neither the trainer nor the evaluation."""

import tendon_walker_env.tasks  # noqa: F401  (the reward terms a config.yaml's env config fills in)
