# The paper's toy example (Duan et al. 2020, §4.1, Table 1), second set-up: a straight
# demonstration from (0, 0) to (1, 0) that passes 1 mm from the obstacle. configs/toy.yaml (the
# shipped set-up, a path with a 5 cm bump) shows this run's Table 1 beside its own. Everything
# but the demonstration's bump and the obstacle's position is as in configs/toy.yaml; every value
# the paper does not give is a choice, and says why. Units: m, s, rad.

run:
  name: toy_straight     # artifacts in runs/toy_straight/, reports in reports/toy_straight/
  seed: 0                # no stage of the toy draws random numbers; recorded all the same

robot:
  kind: point            # identity kinematics: the coordinates are the Cartesian position
  dim: 2
  # No lower/upper: the paper's toy uses a plain DMP. Giving them makes it a constrained DMP.

obstacle:
  # Choice: the paper's (0.3, 0) moved 1 mm off the straight path. On the path, the Fajen field is
  # exactly zero (r = 0 in (14): the turning sense is undefined), so the paper's comparison needs
  # some offset. 1 mm is small against every length of the problem (1/50 of the safety radius,
  # 1/150 of rho0, 1/300 of the obstacle's distance from the start) and of the order of the DMP's
  # own imitation error (rmse_none = 1.0e-3 m in configs/toy.yaml): an obstacle nearer the path
  # than the DMP reproduces it cannot be told from one on it. The choice is not the verdict's:
  # for offsets from 0.1 to 20 mm, ratio (a) falls from 4.1 to 1.4 and ratio (b) rises from 0.29
  # to 0.87, so claim (b) fails at every offset, and claim (a) reaches the paper's magnitude
  # (>= 1.82) for offsets up to about 9 mm.
  position: [0.3, -0.001]
  safety_radius: 0.05    # choice: drawn in Figure 4 and checked in table1.md; not used by the fields

demos:
  kind: toy
  start: [0.0, 0.0]      # the paper's
  goal: [1.0, 0.0]       # the paper's
  # Choice: a straight minimum-jerk path, as the paper's text reads ("a point moves from (0, 0) to
  # (1, 0) with an obstacle located at midway (0.3, 0)"), with the obstacle on the line.
  bump: 0.0
  # Choice: as in configs/toy.yaml, so that the two set-ups differ in the path alone.
  duration: 0.2
  dt: 1.0e-3             # choice: 201 samples

train_cdmp:
  n_basis: 30            # choice: RBFs spread evenly in time
  alpha: 4.0             # choice: canonical decay, the phase ends at exp(-4) = 0.018
  kp: 400.0              # choice: stiffness of (23); kv defaults to critical damping 2 sqrt(kp)
  ridge: 1.0e-8          # choice: ridge factor of the weight fit
  dt: 1.0e-3             # choice: integration step, equal to the demonstration's
  damping: 1.0e-3        # tanh-space damping of the coupling map (only with robot limits)
  divergence_margin: 1.0 # a rollout leaving the demonstration's box grown by 1 m is an error
  fields:
    khatib:
      eta: 0.12          # the paper's
      rho0: 0.15         # the paper's
    fajen:
      gamma: 2000.0      # the paper's
      beta: 6.366197723675814   # the paper's 20/pi

evaluate:
  n_samples: 101         # choice: both paths resampled to 101 time-indexed points

# Stage scan: the same grid as configs/toy.yaml (see there), here around this config's obstacle,
# 1 mm below the straight path; the cell of bump 0 and 0.2 s is this run's own set-up.
scan:
  bumps: [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1, 0.11]
  durations: [0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]

report:
  dpi: 120
  # No set-ups of its own: configs/toy.yaml shows this run beside the shipped one.
