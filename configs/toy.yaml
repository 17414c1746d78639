# The paper's toy example (Duan et al. 2020, §4.1, Table 1, Figure 4).
# A point moves from (0, 0) to (1, 0) past an obstacle at (0.3, 0); the Khatib and the Fajen
# fields are compared by RMSE and by the Procrustes distance. Every value the paper does not give
# is a choice made here, and says why. Units: m, s, rad.

run:
  name: toy              # artifacts in runs/toy/, reports in reports/toy/
  seed: 0                # no stage of the toy draws random numbers; recorded all the same

robot:
  kind: point            # identity kinematics: the coordinates are the Cartesian position
  dim: 2
  # No lower/upper: the paper's toy uses a plain DMP. Giving them makes it a constrained DMP.

obstacle:
  position: [0.3, 0.0]   # the paper's
  safety_radius: 0.05    # choice: drawn in Figure 4 and checked in table1.md; not used by the fields

demos:
  kind: toy
  start: [0.0, 0.0]      # the paper's
  goal: [1.0, 0.0]       # the paper's
  # Choice: a minimum-jerk path with a lateral bump y = bump sin(pi s), passing 4 cm above the
  # obstacle. A straight line aimed at the obstacle gets no Fajen steering at all (r = 0 in (14)).
  bump: 0.05
  # Choice: the Fajen term grows with speed and the Khatib term does not, so the duration sets how
  # strong one is against the other at the paper's gamma and eta. 0.2 s lies inside the band of
  # durations where both of the paper's claims hold on this path (see README, "The toy example").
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

report:
  dpi: 120
