# The toy example (configs/toy.yaml) over the demonstration's bump (m) and duration (s): where do
# the paper's two claims hold? `make reproduce-sweeps`, or `lamic sweep configs/sweeps/toy_setup.yaml`.
# Claim (a), the Procrustes distance prefers Fajen: ratio_procrustes = procrustes_khatib /
# procrustes_fajen > 1; claim (b), the RMSE prefers Khatib: ratio_rmse = rmse_fajen / rmse_khatib
# > 1 (README, "The toy example"). reports/toy_setup/summary.html maps both over the grid.
#
# Choices: the bumps span the shipped scan's range (0-0.11 m) and the durations its 0.1-1 s, four
# values each, so each claim's region shows at a glance; the shipped demonstration (bump 0.05 m,
# 0.2 s) is on the grid. The toy draws nothing, so one seed is enough.
base: ../toy.yaml
grid:
  demos.bump: [0.02, 0.05, 0.08, 0.11]
  demos.duration: [0.1, 0.2, 0.4, 0.8]
seeds: [0]
until: evaluate
# The summary's figures: where each claim holds (1) or fails (0), at all and at the paper's
# magnitudes (the verdicts of reports/<run>/metrics.json), and the two ratios behind them.
metrics:
  - "holds: (a) the Procrustes distance prefers Fajen"
  - "holds: (b) RMSE prefers Khatib"
  - "holds: (a) and (b) together"
  - "holds: (a) the Procrustes distance prefers Fajen, at the paper's magnitude"
  - "holds: (b) RMSE prefers Khatib, at the paper's magnitude"
  - "holds: (a) and (b) together at the paper's magnitudes"
  - ratio_procrustes
  - ratio_rmse
