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
  # obstacle. A straight line aimed at the obstacle gets no Fajen steering at all (r = 0 in (14));
  # configs/toy_straight.yaml takes the straight path with the obstacle 1 mm off it.
  bump: 0.05
  # Choice: the Fajen term grows with speed and the Khatib term does not, so the duration sets how
  # strong one is against the other at the paper's gamma and eta. 0.2 s lies inside the band of
  # durations where both of the paper's claims hold on this path; the scan below and its figure
  # (reports/toy/fig_scan.png) show the whole band, and that the shipped set-up was chosen in it.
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

# Stage scan: Table 1's two ratios for every demonstration bump x duration below, each a toy path
# as in `demos` with only these two changed, everything else (obstacle, fields, DMP) as above.
# The grid spans the set-up's scales, not where the claims hold. Bumps in steps of 1 cm from 0 (the
# straight path through the obstacle, where the Fajen field is zero) to 0.11 m, where the
# demonstration passes 8.7 cm from the obstacle: clear of the 5 cm safety radius (from a bump of
# 0.062 m on, the demonstration needs no avoiding) yet inside Khatib's range rho0 = 0.15 m.
# Durations from 0.1 s (peak speed 19 m/s) to 1 s (1.9 m/s), 5x slower than shipped, closer
# spaced at the short end, where the two fields' balance changes fastest. Both lists include the
# shipped 0.05 m and 0.2 s.
scan:
  bumps: [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1, 0.11]
  durations: [0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]

# setups: the straight demonstration offset from the obstacle, a companion run whose Table 1 this
# report shows beside its own (configs/toy_straight.yaml, runs/toy_straight/).
report:
  dpi: 120
  setups: [toy_straight.yaml]
