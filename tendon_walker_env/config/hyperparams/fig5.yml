# The Fig. 5 task (README, "Trained on the Fig. 5 task"): the benchmark's hyperparameters
# (ppo.yml) on a task that visits every panel of the paper's Fig. 5. Ramps at accelerations
# drawn up to 1.2 m/s^2 run between speed levels 0.1 m/s apart that include the figure's
# 0.6, 0.7, 0.8 and 0.9 m/s, each level held 1-2 cycles; the policy also steers the gait.
#
#     python train/ppo.py --hyperparams fig5 --mass 30
#
# trains docs/runs/fig5_30kg's configuration (--mass 0.5 and 80: the other two).  The
# entry is ppo.yml's (``base``: its values, and its comments say why) with the values below
# over it; as there, only what differs is written.
TendonWalker-v0:
  base: ppo
  total_timesteps: 1000000       # the best checkpoints came at 150,000-600,000 steps
  env_kwargs:
    speed_mps: 0.6
    accel_mps2: 1.2
    speed_profile: levels
    gait_actions: true
  # The speed levels by walker: 0.1 m/s apart, from a slow walk to about the walker's fastest.
  mass_overrides:
    - max_mass_kg: 2.0
      env_kwargs: {speed_min_mps: 0.2, speed_max_mps: 0.9, speed_levels: 8}
    - max_mass_kg: 40.0
      env_kwargs: {speed_min_mps: 0.3, speed_max_mps: 1.2, speed_levels: 10}
    - max_mass_kg: 1000.0
      env_kwargs: {speed_min_mps: 0.3, speed_max_mps: 1.5, speed_levels: 13}
