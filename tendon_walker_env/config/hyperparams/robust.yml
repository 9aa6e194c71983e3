# A policy for the robot (README, "Which policy on a robot"): the benchmark's hyperparameters
# (ppo.yml) trained on what a robot brings. The readings arrive 10 ms late (five control
# ticks at 30 kg, where the uncompensated walk falls from 6 ms) and the controller predicts
# the present from them (delay compensation); each reset draws the floor friction, the
# strings' stiffness and the trunk's mass (a payload) within +-30 % of nominal, which the
# controller's model does not know; and the trunk is pushed about every 4 s, up to 0.5 m
# sqrt(g L) (40 N s at 30 kg) forward or backward.
#
#     python train/ppo.py --hyperparams robust --accel 0.7
#
# trains docs/runs/robust_accel0.7_seed0's configuration.  The entry is ppo.yml's (``base``:
# its values, and its comments say why) with the values below over it.
TendonWalker-v0:
  base: ppo
  env_kwargs:
    sensor_latency_s: 0.01
    delay_compensation: true
    domain_randomization: 0.3
    push_impulse: 0.5
