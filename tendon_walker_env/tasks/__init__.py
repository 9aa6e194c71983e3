"""What a walk is asked and how it is judged: the reward terms (:mod:`.reward`) and the
per-episode metrics (:mod:`.metrics`) computed from what the env returns."""
