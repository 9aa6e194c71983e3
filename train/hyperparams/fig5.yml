# The Fig. 5 task (README, "Trained on the Fig. 5 task"): the benchmark's hyperparameters
# (ppo.yml) on a task that visits every panel of the paper's Fig. 5. Ramps at accelerations
# drawn up to 1.2 m/s^2 run between speed levels 0.1 m/s apart that include the figure's
# 0.6, 0.7, 0.8 and 0.9 m/s, each level held 1-2 cycles; the policy also steers the gait.
#
#     python train/ppo.py --hyperparams train/hyperparams/fig5.yml --mass 30
#
# trains docs/runs/fig5_30kg's configuration (--mass 0.5 and 80: the other two). Every other
# value is ppo.yml's; its comments say why.
TendonWalker-v0:
  total_timesteps: 1000000       # the best checkpoints came at 150,000-600,000 steps
  n_envs: 2
  vec_env: inline
  torch_threads: 1
  normalize_observations: true
  normalize_rewards: true
  clip_observations: 10.0
  clip_rewards: 10.0
  checkpoint_every_steps: 100000
  eval_every_steps: 50000
  eval_episodes: 5
  eval_seed: 1000000
  best_metric: task_return
  ppo:
    learning_rate: 3.0e-4
    n_steps: 1024
    batch_size: 64
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    target_kl: null
  policy_kwargs:
    log_std_init: -2.0
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    ortho_init: true
  env_kwargs:
    speed_mps: 0.6
    accel_mps2: 1.2
    speed_profile: levels
    gait_actions: true
    residual_scale: 0.4
    hold_cycles: 2
    cost_of_transport_reward_weight: 4.0
    recovery_reward_weight: 2.0
  # The speed levels by walker: 0.1 m/s apart, from a slow walk to about the walker's fastest.
  mass_overrides:
    - max_mass_kg: 2.0
      env_kwargs: {speed_min_mps: 0.2, speed_max_mps: 0.9, speed_levels: 8}
    - max_mass_kg: 40.0
      env_kwargs: {speed_min_mps: 0.3, speed_max_mps: 1.2, speed_levels: 10}
    - max_mass_kg: 1000.0
      env_kwargs: {speed_min_mps: 0.3, speed_max_mps: 1.5, speed_levels: 13}
