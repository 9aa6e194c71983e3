# The command envelope (README, "One policy for every command"): the benchmark's
# hyperparameters (ppo.yml) on episodes that each draw their command.  Each reset draws the
# profile among alternating ramps, speed levels, ramps at random magnitudes and a steady
# speed, its speeds inside the speed envelope that the nominal walk holds at the walker's
# mass (docs/figures/envelope: no fall, 90-110 % of the target's travel on 10 held-out
# seeds) and its accelerations up to 1.2 m/s^2; the levels and random profiles draw their
# ramps again during the episode.  The nominal walk is the push-off walk, which holds a
# wider envelope than the default walk at every mass and walks each speed more cheaply
# (docs/evaluation.md, "The nominal walk's speed envelope").
#
#     python train/ppo.py --hyperparams general --mass 30
#     python train/heldout.py RUN_DIR --grid              # the task grid against the nominal
#
# trains docs/runs/general_30kg's configuration (--mass 0.5 and 80: the other two).  The
# entry is ppo.yml's (``base``: its values and its mass overrides) with the values below
# over it.
TendonWalker-v0:
  base: ppo
  total_timesteps: 1500000
  env_kwargs:
    pre_push_off: true
    command_profiles: [alternating, levels, random, steady]
    accel_mps2: 1.2
    speed_levels: 7
  # The envelope by walker: the slowest and the fastest steady speed that the push-off walk
  # holds (the 0.5 kg walker's fastest is the top of the measured grid).
  mass_overrides:
    - max_mass_kg: 2.0
      env_kwargs: {speed_min_mps: 0.1, speed_max_mps: 0.76}
    - max_mass_kg: 40.0
      env_kwargs: {speed_min_mps: 0.2, speed_max_mps: 1.4}
    - max_mass_kg: 1000.0
      env_kwargs: {speed_min_mps: 0.24, speed_max_mps: 1.65}
