# The arm with the obstacle moved over a 3 x 3 grid around the paper's position (configs/
# icub_transport.yaml: [0.31, -0.25, 0.73]), under 3 seeds: `make reproduce-sweeps`, or
# `lamic sweep configs/sweeps/obstacles.yaml`. Its summary (reports/obstacles/summary.html) shows
# how the learned policy's cost, its safety and its (γ, β) vary with where the obstacle is: the
# paper's premise that the field's parameters should depend on the obstacle's position.
#
# Choices, from the problem's scales: the steps are 4 cm in x (forward) and z (up), the size of
# the 5 cm safety radius and inside learn-hyper's +-5 cm training region, so every tested obstacle
# is one the policy was trained around; y stays at the paper's. Three seeds give each position a
# spread (each seed redraws the demonstrations, the GMM and learning). Demos, fit and fuse do not
# read the obstacle: the stage cache computes them once per seed, not once per variant.
base: ../icub_transport.yaml
grid:
  obstacle.position.0: [0.27, 0.31, 0.35]
  obstacle.position.2: [0.69, 0.73, 0.77]
seeds: [0, 1, 2]
# The summary is the sweep's report: a report per variant would add about 3 s each and repeat it.
until: evaluate
# What the summary's figures show (summary.csv has every metric): the learned policy's cost, its
# safety (closest approach with the learned field, and without any field for reference) and the
# (γ, β) it learned.
metrics: [final_cost_mean, greedy_min_distance, min_obstacle_distance, min_obstacle_distance_without_field,
          executed_clearance, learned_gamma, learned_beta]
