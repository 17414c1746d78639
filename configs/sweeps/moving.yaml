# The moving obstacle (configs/icub_moving_obstacle.yaml) under both readings of a moving obstacle's
# field, over seeds 0-4 (issue 23): `relative`, the steering angle against the velocity relative to
# the obstacle (Hoffmann et al. 2009), and `static`, the field of an obstacle standing where it is
# now. reports/moving/summary.html shows each one's executed clearance; `make reproduce-scenes`.
base: ../icub_moving_obstacle.yaml
grid:
  train_cdmp.fields.fajen.motion: [relative, static]
seeds: [0, 1, 2, 3, 4]
until: evaluate
metrics: [min_obstacle_distance, executed_clearance, min_link_distance, goal_error, greedy_min_distance,
          heldout_needy_safe_share, learned_gamma, learned_beta]
