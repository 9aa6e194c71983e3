# The Fig. 5 task on the push-off walk: the shipped fig5 task (its levels 0.1 m/s apart,
# ramps up to 1.2 m/s^2, gait actions) with pre_push_off on and the speed levels inside
# what that walk holds. After a hard braking ramp its nominal controller stalls over the
# stance foot at fig5's slowest levels (0.2 m/s at 0.5 kg, 0.3 m/s at 30 and 80 kg), and
# the 0.5 kg walker stalls at 0.9 m/s (above its top speed), so the levels here are
# 0.3-0.8 m/s at 0.5 kg, 0.4-1.2 at 30 kg and 0.5-1.5 at 80 kg.
#
#     python eval/recovery_curves.py --source nominal --task eval/data/fig5_push_off_task.yml ...
#
# (docs/evaluation.md, "The nominal controller with the push-off"). Only what differs from
# fig5 is written.
TendonWalker-v0:
  base: fig5
  env_kwargs:
    pre_push_off: true
  mass_overrides:
    - max_mass_kg: 2.0
      env_kwargs: {speed_min_mps: 0.3, speed_max_mps: 0.8, speed_levels: 6}
    - max_mass_kg: 40.0
      env_kwargs: {speed_min_mps: 0.4, speed_levels: 9}
    - max_mass_kg: 1000.0
      env_kwargs: {speed_min_mps: 0.5, speed_levels: 11}
