# The benchmark's PPO hyperparameters, keyed by env id (as rl-baselines3-zoo's
# hyperparams/ppo.yml), read by tendon_walker_env.config.train: typed, nothing is evaluated;
# an unknown key or a wrong type is an error naming it.  Only the values that differ from
# the defaults of TrainConfig, PPOConfig, PolicyConfig and EnvConfig are written here (their
# docstrings give every default and why); command-line flags override these values.  Write
# floats with a decimal point (YAML reads 3e-4 as a string).
#
#     python train/ppo.py --accel 0.7            # this file ("ppo") is the default
TendonWalker-v0:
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
  # The env derives its target speeds from the mass by dynamic similarity; mass_overrides
  # (entries {max_mass_kg: M, ...} over the values above for walkers up to M kg) change
  # only the step size of the small walker.
  mass_overrides:
    # A constant 6e-4 at 0.5 kg: the default decay from 1e-3 to 0 reached a held-out cost
    # of transport of 0.71 and 91 % of the target's travel there (seed 0), the constant
    # step 0.52 and 95 % (docs/training.md, "At 80 kg and 0.5 kg").
    - max_mass_kg: 2.0
      ppo:
        learning_rate: 6.0e-4
        learning_rate_end: null
