# The toy example (configs/toy.yaml) in random 2-D scenes (issue 23): 1-3 obstacles of radius
# 0-4 cm, some moving, Fajen against Khatib in each: `make reproduce-scenes`, or
# `lamic sweep configs/sweeps/toy_scenes.yaml`. reports/toy_scenes/summary.html shows, per scene,
# both fields' closest approach to any obstacle's surface and Table 1's two ratios.
#
# Choices, from the problem's scales. Centres along the demonstration (bump 0.05 m, from (0, 0) to
# (1, 0)) between 20 % and 80 % of its length, +-3 cm off it: every obstacle is one the path meets.
# Speeds 0.1-0.5 m/s, so that an obstacle moves 2-10 cm over the 0.2 s motion, between half and
# twice the safety radius. Both fields get the distance factor exp(-k d) with k = 10 /m, 1 / (2 r):
# an obstacle steers in full near its safety ring and fades over two safety radii (0.14 at 20 cm);
# the grid shows k = 0 (eq. 12 and 32 as printed, every obstacle steering from anywhere) beside it.
base: ../toy.yaml
scenes:
  seed: 20261222
  count: 30
  obstacles: [1, 3]
  anchors: [[0.2, 0.0345], [0.35, 0.0454], [0.5, 0.05], [0.65, 0.0454], [0.8, 0.0345]]
  offset: 0.03
  radius: [0.0, 0.04]
  moving: 0.3
  speed: [0.1, 0.5]
  safety_radius: 0.05
grid:
  train_cdmp.fields.fajen.falloff: [0.0, 10.0]
  train_cdmp.fields.khatib.falloff: [0.0, 10.0]
seeds: [0]
until: evaluate
metrics: [min_obstacle_distance_fajen, min_obstacle_distance_khatib, min_obstacle_distance_none,
          ratio_procrustes, ratio_rmse, goal_error_fajen, goal_error_khatib]
