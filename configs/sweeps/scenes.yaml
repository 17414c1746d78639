# The arm (configs/icub_two_obstacles.yaml: the field at the hand, elbow, mid-forearm and palm,
# k = 10 /m) in 30 random scenes of 1-3 obstacles, radii 0-4 cm, some moving, each under 3 seeds
# (issue 23): `make reproduce-scenes`, or `lamic sweep configs/sweeps/scenes.yaml`. Each case
# learns its own CrKR policy (the scene translated within learn_hyper.region) and is judged by
# evaluate's rows; reports/scenes/summary.html counts them over the feasible cases ("Verdicts over
# the scenes", also reports/scenes/verdicts.json) and compares CrKR with the grid optimum fixed.
#
# Choices, from the problem's scales. The centres are drawn along the hand's path without a field
# (seed 0, train-cdmp's rollouts/none/x at t = 3, 4, 5 and 6 s: the stretch where the hand moves),
# +-3 cm off it per axis: every obstacle is one the motion meets, most of them needing avoidance
# (the 5 cm safety radius plus up to 4 cm of radius exceeds the offset). Speeds 0.5-2 cm/s, so that
# a moving obstacle travels 4-16 cm over the 8 s motion, about one to three safety radii. 30% of
# the obstacles move. 3 seeds give each scene a spread (demonstrations, GMM and learning redrawn).
# `ends` redraws an obstacle that would cover the hand's start or goal (train-cdmp refuses such a
# scene: the case could not start): the start and goal are the mean over seeds 0-9 of FK of the
# fused trajectory's ends, and the margin, 4 cm, is the largest distance of one seed's goal from
# that mean (3.6 cm; the starts differ by 1 mm), so that no seed's end falls inside.
base: ../icub_two_obstacles.yaml
scenes:
  seed: 2023
  count: 30
  obstacles: [1, 3]
  anchors: [[0.273, -0.288, 0.672], [0.312, -0.241, 0.717], [0.343, -0.117, 0.766], [0.328, -0.030, 0.796]]
  offset: 0.03
  radius: [0.0, 0.04]
  moving: 0.3
  speed: [0.005, 0.02]
  safety_radius: 0.05
  ends: {start: [0.238, -0.297, 0.622], goal: [0.322, -0.017, 0.807], duration: 8.0, margin: 0.04}
seeds: [0, 1, 2]
until: evaluate
metrics: [min_obstacle_distance, min_link_distance, goal_error, joint_limit_violations, landscape_safe_cells,
          heldout_needy_safe_share, fixed_needy_safe_share, min_obstacle_distance_without_field]
