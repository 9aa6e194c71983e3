# A policy for the robot (README, "Which policy on a robot"): the benchmark's hyperparameters
# (ppo.yml) trained on what a robot brings. The readings arrive 10 ms late (five control
# ticks at 30 kg, where the uncompensated walk falls from 6 ms) and the controller predicts
# the present from them (delay compensation); each reset draws the floor friction, the
# strings' stiffness and the trunk's mass (a payload) within +-30 % of nominal, which the
# controller's model does not know.  Random pushes in training (push_impulse 0.5, seed 0)
# made both the pushes survived and the cost of transport worse (docs/evaluation.md), so
# there are none here.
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
