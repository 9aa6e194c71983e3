# The string study (docs/evaluation.md, "Do the strings pay?"): the benchmark's
# hyperparameters (ppo.yml) on walkers that differ only in their elastic strings.  Each
# variant is one string design; stiffnesses are k L / (m g), so one design is the same
# at every mass (today's: achilles 60, knee_spring 25, hip_spring 10; slack 0, 0.004, 0).
#
#     python train/sweep.py --hyperparams strings --accel 0.7 --mass 30 80 --seeds 3 \
#         --out runs/sweeps/strings                  # every design, on Ray Tune
#     python eval/string_designs.py runs/sweeps/strings --out docs/figures/string_designs
#     python train/ppo.py --hyperparams strings --variant hip_x6 --accel 0.7   # one design
#
# The entry is ppo.yml's (``base``: its values); the variants change only the strings.
TendonWalker-v0:
  base: ppo
  variants:
    none:                    # no strings at all: the baseline every design is judged against
      env_kwargs: {strings: false}
    today:                   # the default walker's strings
      env_kwargs: {}
    achilles_x3:             # three times the Achilles string: more push-off stored in stance
      env_kwargs: {achilles_stiffness_mg_per_l: 180.0}
    hip_x6:                  # six times the hip string, which today stretches 0.02 L at most
      env_kwargs: {hip_spring_stiffness_mg_per_l: 60.0}
    hip_x6_no_achilles:      # the hip string of hip_x6 without the Achilles string, whose
      env_kwargs:            # stance energy this gait returns after the foot leaves the ground
        hip_spring_stiffness_mg_per_l: 60.0
        achilles_stiffness_mg_per_l: 0.0
    all_x3:                  # every string three times as stiff
      env_kwargs:
        achilles_stiffness_mg_per_l: 180.0
        knee_spring_stiffness_mg_per_l: 75.0
        hip_spring_stiffness_mg_per_l: 30.0
