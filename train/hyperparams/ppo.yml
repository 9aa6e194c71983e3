# PPO hyperparameters, keyed by env id (as rl-baselines3-zoo's hyperparams/ppo.yml), read by
# tendon_walker_env.config.train: typed, nothing is evaluated; an unknown key or a wrong
# type is an error naming it.  Command-line flags override these values.  Write floats with
# a decimal point (YAML reads 3e-4 as a string).
TendonWalker-v0:
  total_timesteps: 450000        # the benchmark meets its held-out targets by 250,000-300,000 (README)
  n_envs: 2                      # two envs in one process: the fastest set-up on 2 cores
  vec_env: inline                # in this process, the suite's own VecEnv: dummy's results, faster
  torch_threads: 1               # torch's default of 2 threads made PPO 4-12x slower here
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
    n_steps: 1024                # per env: 2048 steps per update with 2 envs
    batch_size: 64
    n_epochs: 10
    gamma: 0.99                  # 100-step (2 s at 30 kg) horizon: about three cycles
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    target_kl: null
  policy_kwargs:
    log_std_init: -2.0           # exploration std 0.135 of the action (5 % of a limit at residual_scale 0.4)
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    ortho_init: true             # action head x0.01: the residual starts at ~0
  env_kwargs:
    # Twice the env's default residual range: on the controller with placement_cv 0.6 the
    # benchmark run reached a held-out cost of transport of about 0.55 with it, 0.90 without.
    residual_scale: 0.4
    # Hold each speed bound for 1-2 cycles (the env's default is 0-1): a ramp's cycle-long
    # windows then see steady speed on both sides, so the acceleration a policy achieves on
    # it can be measured, and the ramps stop coming in step with the gait, where a policy
    # learns the rhythm instead of the ramps (README, "The benchmark run").
    hold_cycles: 2
    # Four times the env's default weight on the cost of transport and twice on the recovery
    # ratio: with the gated reward, weight 2 on the cost of transport learned to keep up
    # with the ramps long before it learned to walk cheaply (seed 0, exploration std 0.37:
    # a cost of transport of 1.16 at 350,000 steps, where weight 4 reached 0.74; README).
    cost_of_transport_reward_weight: 4.0
    recovery_reward_weight: 2.0
  # Entries {max_mass_kg: M, ...} override the values above for walkers up to M kg; none is
  # needed today: the env derives its target speeds from the mass by dynamic similarity.
  mass_overrides: []
