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
