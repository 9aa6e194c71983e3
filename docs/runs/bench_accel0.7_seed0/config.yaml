# Resolved training configuration: every hyperparameter and env keyword.
env_id: TendonWalker-v0
env_kwargs:
  mass_kg: 30.0
  speed_mps: null
  accel_mps2: 0.7
  speed_min_mps: null
  speed_max_mps: null
  steady_cycles: 2
  speed_profile: alternating
  speed_levels: 4
  hold_cycles: 2
  tendons: true
  tendon_stiffness_scale: 1.0
  actuation: proximal
  residual_scale: 0.4
  gait_actions: false
  tracking_reward_weight: 1.0
  speed_reward_weight: 1.0
  cost_of_transport_reward_weight: 4.0
  recovery_reward_weight: 2.0
  healthy_reward: 1.0
  tracking_scale_rad: 0.1
  speed_scale: 0.1
  cost_of_transport_scale: 1.0
  speed_window_s: null
  cost_of_transport_window_s: 0.0
  nominal_speed_factor: 1.0
  control_period_s: null
  ideal_sensors: false
  sensor_latency_s: null
  delay_compensation: false
  pre_push_off: false
  compensated_latency_s: null
  sensor_noise_scale: 1.0
  domain_randomization: 0.0
  reset_noise_scale: 1.0
  push_impulse: 0.0
  terminate_when_unhealthy: true
  healthy_height_fraction: 0.6
  healthy_pitch_range_rad:
  - -0.8
  - 0.8
  width: 480
  height: 480
  controller_backend: auto
total_timesteps: 450000
n_envs: 32
vec_env: parallel
seed: 0
device: cpu
torch_threads: 1
check_distributions: false
normalize_observations: true
normalize_rewards: true
clip_observations: 10.0
clip_rewards: 10.0
checkpoint_every_steps: 100000
eval_every_steps: 50000
eval_background: true
eval_episodes: 5
eval_seed: 1000000
best_metric: task_return
ppo:
  learning_rate: 0.001
  learning_rate_end: 0.0
  n_steps: 128
  batch_size: 256
  n_epochs: 8
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: null
policy_kwargs:
  log_std_init: -2.0
  net_arch:
    pi:
    - 64
    - 64
    vf:
    - 64
    - 64
  activation_fn: tanh
  ortho_init: true
  fused_adam: true
