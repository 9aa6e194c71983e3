# The policy for a robot (README, "Which policy on a robot"): the robot policy's
# hyperparameters (robust.yml: readings 10 ms late, delay compensation, +-30 % friction,
# string stiffness and trunk mass at every reset) on the command envelope of the default
# walk, with random pushes and the capture step.  Each reset draws the profile among
# alternating ramps, speed levels, ramps at random magnitudes and a steady speed, its
# speeds within 0.2-1.0 m/s (the default walk holds 0.2-0.9 m/s steady at 30 kg,
# docs/figures/envelope, and the benchmark's policies walk its 1.0 m/s) and its
# accelerations up to 0.7 m/s^2 (the benchmark's); random pushes on the trunk, forward and
# backward with equal odds, about one every 4 s, each up to 0.5 m sqrt(g L) (40 N s at
# 30 kg); and the nominal controller takes a capture step (capture_step: the swing foot
# held near the capture point of the measured motion, a step backward when the body falls
# back past the stance foot).
#
#     python train/ppo.py --hyperparams robot
#
# trains docs/runs/robot_30kg's configuration.  The entry is robust.yml's (``base``: its
# values, and ppo.yml's under them) with the values below over it.
TendonWalker-v0:
  base: robust
  # The delay compensation steps the controller's model six times a tick: a step costs
  # about four of ppo.yml's, and 1,000,000 steps take 17 min with two trainings at once.
  total_timesteps: 1000000
  env_kwargs:
    command_profiles: [alternating, levels, random, steady]
    accel_mps2: 0.7
    speed_min_mps: 0.2
    speed_max_mps: 1.0
    speed_levels: 7
    push_impulse_msqrtgl: 0.5
    capture_step: true
