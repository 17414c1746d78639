# The paper's transportation task (configs/icub_transport.yaml, whose every choice this file keeps
# and explains) in a scene of two obstacles (issue 23): the paper's point obstacle and a 3 cm
# sphere further along the path, the Fajen field acting at the hand, elbow, mid-forearm and palm,
# each obstacle's term scaled by exp(-k d). `make reproduce-scenes` runs it.

run:
  name: icub_two_obstacles   # artifacts in runs/icub_two_obstacles/, reports in reports/icub_two_obstacles/
  seed: 0                # drives the demonstrations' variations, the GMM initialisation and learn-hyper

robot:
  kind: urdf
  model: iCubGazeboV2_5  # the paper's robot, from the icub-models wheel (never downloaded)
  joints: [r_shoulder_pitch, r_shoulder_roll, r_shoulder_yaw, r_elbow,
           r_wrist_prosup, r_wrist_pitch, r_wrist_yaw]   # the paper's 7 right-arm joints
  frame: r_hand
  # Choice: the root link stands 0.6 m above the world origin (about iCub's standing hip height)
  # and 5 cm ahead of it, turned by yaw = pi so that the robot faces +x (iCub's root x axis
  # points backwards) and its right arm works at negative y. The paper's obstacle
  # (0.31, -0.25, 0.73) is then in front of the right shoulder, 0.21 m from it, inside the arm's
  # comfortable reach.
  base_xyz: [0.05, 0.0, 0.6]
  base_rpy: [0.0, 0.0, 3.141592653589793]
  locked: {}             # every other joint (legs, torso, head, left arm) at 0 rad

# The paper's point obstacle, and a sphere of radius 3 cm whose surface the demonstrated path (at
# about t = 5.2 s, 0.343 -0.117 0.766 on seed 0) passes 7 mm from: the hand must clear both.
obstacles:
  - position: [0.31, -0.25, 0.73]   # the paper's, world frame
    safety_radius: 0.05  # choice: 5 cm from every obstacle's surface, as in the paper's config
  - position: [0.37, -0.11, 0.79]
    radius: 0.03
    safety_radius: 0.05

demos:
  kind: synthetic        # or: kind: file, path: my_demos.csv (see README, "Recorded demonstrations")
  count: 5               # the paper's five kinesthetic demonstrations
  duration: 8.0          # choice: an unhurried transport
  dt: 0.02               # choice: 50 Hz, a common rate for iCub's joint encoders
  # Choice: the hand starts low at the right side, passes in front of the right shoulder and ends
  # high in front of the chest. The via posture was solved by IK to put the hand on the paper's
  # obstacle: the obstacle lies on the mean path, midway (a test checks it).
  start: [-0.3, 0.9, 0.0, 0.5, 0.0, 0.0, 0.0]
  via: [-0.827, 0.893, 0.222, 0.787, -0.009, 0.039, 0.0]
  end: [-1.3, 0.2, 0.7, 1.0, 0.0, 0.0, 0.0]
  via_at: 0.5
  deviation: 0.06        # choice: rad; spread of the demonstrations' smooth deviations
  duration_spread: 0.08  # choice: each demonstration lasts 8 s +- 8 %
  warp: 0.1              # choice: each has its own timing
  noise: 1.0e-3          # choice: encoder noise, rad
  velocity_noise: 5.0e-3 # choice: velocity estimate noise, rad/s
  margin: 0.02           # every sample must stay 0.02 rad inside the URDF limits

fit:
  components: 5          # the paper's five Gaussians
  max_iter: 300
  tol: 1.0e-7            # stop when the log-likelihood per sample gains less than this
  reg_covar: 1.0e-6      # relative: this times each dimension's variance over all samples is added to
                         # every covariance's diagonal, so dimensions in s, m, rad and their rates fare alike
  init: kmeans++

fuse:
  damping: 0.02          # damped least squares near singularities (largest damping)
  singular_value: 0.02   # damping starts below this smallest singular value of J
  feedback: 1.0          # closed-loop IK: each step corrects the previous step's Cartesian error
  regularisation: 1.0e-8

train_cdmp:
  n_basis: 40            # choice: RBFs over the 8 s movement
  alpha: 4.0             # choice
  kp: 1600.0             # choice: stiffness of (23) in tanh space; kv = 2 sqrt(kp)
  ridge: 1.0e-8
  dt: 0.04               # choice: 200 integration steps over the 8 s movement
  damping: 1.0e-2        # tanh-space damping of the field's map near a joint limit
  limit_margin: 0.01     # a fused trajectory closer than this to a limit is pulled inside
  # How the Cartesian field p_x enters tanh space (README, "The field map"). tanh: through the
  # tanh coordinates' Jacobian, p_xi = J_xi^T (J_xi J_xi^T + mu^2 I)^-1 p_x with J_xi = J D, the
  # literal reading of "modifications exerted in tanh space" (Algorithm 2), which never pushes a
  # joint that sits near its limit (D -> 0 there). joint: D^+ J^+ p_x, as built before issue 22.
  field_map: tanh
  # Choice: mu = 0.01 m per unit xi, from the measured singular values of J_xi along the path
  # without a field (train-cdmp stores them): the smallest one is 0.0157-0.0159 at its minimum and
  # 0.028-0.031 at its median on seeds 0-4 (0.029-0.030 at the obstacle). mu below that minimum
  # passes every direction the unperturbed motion uses (sigma^2 / (sigma^2 + mu^2) >= 0.71 at the
  # minimum, >= 0.89 at the median) and damps only directions that collapse under 1 cm per unit
  # xi (the arm straightening, a joint pinned at its limit), capping the gain at 1 / (2 mu) = 50.
  # The report's field-map table and learn-hyper's landscape under both maps show what it leaves.
  tanh_pinv_damping: 1.0e-2
  pinv_damping: 1.0e-3   # m; the joint map's damping of J^+ (the paper config executes that map)
  # Where the field acts: left out, so the iCub default: the hand, the elbow, mid-forearm and the
  # palm (pipeline.robots.DEFAULT_CONTROL_POINTS), each through its own point Jacobian.
  fields:
    fajen:               # the paper's field for the arm
      gamma: 1260.0      # the paper's learned value, used by this reproduction
      beta: 3.2          # the paper's learned value
      # Choice: k = 10 /m = 1 / (2 r), r the safety radius: an obstacle steers in full near its
      # safety ring and fades over two safety radii (exp(-1) at 10 cm, 0.14 at 20 cm), so that one
      # far along the path does not steer the hand from the start (with k = 0 every obstacle of a
      # scene steers from anywhere: eq. (12) has no distance). configs/sweeps/toy_scenes.yaml
      # shows k = 0 beside it on the toy.
      falloff: 10.0

learn_hyper:
  runs: 5                # the paper's
  initial: 20            # the paper's
  trials: 800            # the paper's
  ridge: 0.5             # the paper's lambda
  bandwidth: 0.02        # choice: m, the kernel's length scale over obstacle positions
  region: [0.05, 0.05, 0.05]   # choice: training obstacles within +-5 cm of obstacle.position
  gamma_range: [300.0, 30000.0] # choice: the initial samples' gamma, log-uniform
  beta_range: [0.5, 10.0]      # choice: the initial samples' beta, log-uniform
  exploration: 0.3       # choice: noise std in log units per unit of CrKR sigma(s)
  penalty: 20.0          # choice: cost per unit of relative safety-radius shortfall (see README)
  # choice: m; the penalty starts at safety_radius + margin, so that the optimum keeps clear of the
  # radius instead of sitting on it. 1 cm is the scale of what lies between the learned path and the
  # hand: FK of the fused joints strays up to 7.4 mm from the Cartesian GMR mean (fuse), the CDMP
  # reproduces the fused joints within 4e-3 rad (~2 mm at the hand), and the tracking controller
  # adds its own error; it is 20 % of the radius (verdicts.FUSION_ERROR_SHARE). learn-hyper rescores
  # its landscape at 0, 0.5, 1 and 2 cm (crkr.h5 landscape/margin/*) to show what the choice moves.
  margin: 0.01
  landscape: 40          # the issue's minimum: a 40 x 40 log grid of (gamma, beta) at the paper's obstacle
  # How a sample's cost c enters CrKR's C = diag(w). Both are learned on the same random draws and
  # reported side by side; this one is executed. cost: eq. (25) as printed, w = c. reward: the
  # reward-weighted CrKR of Kober et al. (2012), w = exp(c / T): with w = c the ridge of a sample
  # grows only linearly with its cost and the greedy mean stays at the prior (3000, 2.24) whatever
  # the landscape says (issue 22).
  weights: reward
  # Choice: T = 2, in cost units (a clean pass costs 1-3, a collision or a saturated rollout 24),
  # chosen on seeds 0-4 only by a rule fixed before the runs: the most seeds on which the executed
  # hand keeps the radius and the held-out needy safe share reaches 0.8, ties broken by the median
  # regret. Seeds 0-4 (keeps r / needy >= 0.8 / both / median regret): T = 0.5: 1 / 0 / 0 / 2.71;
  # 1: 3 / 5 / 3 / 1.04; 2: 4 / 5 / 4 / 0.68; 4: 4 / 4 / 3 / 0.57 (README, "Two weightings, the same draws").
  temperature: 2.0
  # The greedy policy and the number of CrKR components: tried for the obstacles met head-on (the
  # path without a field passes within 6 mm of them on seeds 3-9), not kept: local_best and modes: 2
  # do not lift those seeds to the radius (README, "Head-on obstacles").
  greedy: mean
  modes: 1
  heldout: 50            # choice: greedy rollouts at held-out obstacles per run

# Minimal intervention control (26)-(31), run in both readings of the precision on the same
# reference; the report shows both. The scale of R is R / (median(Q) dt^2), median over the
# positive eigenvalues of every Q_t: << 1 is dead-beat (any error is cancelled within a step or
# two, whatever the variance), >> 1 lazy (the commands' cost outweighs the tracking). Measured on
# the shipped run (seed 0): median(Q) dt^2 = 22 for the full reading, 9.6 for the position one.
control:
  # the reading whose motion is executed and scored by evaluate. Both are computed and reported.
  # Choice: position. The full reading (eq. 26 as printed) has a closed loop that amplifies a
  # disturbance at every step (spectral radius 1.054, |Phi(T, 0)| = 30 over the movement): its
  # q-qd cross-covariance rewards drifting along the demonstrations' correlation. The position
  # reading's loop is stable (0.94). A stability argument, not a verdict: both track the
  # reference alike when nothing pushes them.
  precision: position
  horizon: 10            # choice: m = 10 steps, 0.4 s ahead at train_cdmp.dt
  regularisation: 1.0e-6 # rad^2 (and rad^2/s^2) added to the covariance before it is inverted
  track: learned         # follow the learned field's avoidance (the median learn-hyper run)
  full:
    # the paper's R. R / (median(Q) dt^2) = 4.5e-4: dead-beat (damping ~ 1/dt everywhere); kept
    # because it is the paper's value, and the sensitivity shows what other values give.
    control_weight: 1.0e-2
  position:
    # choice, from the scale: R / (median(Q) dt^2) = 1 / 9.6 = 0.10, and R over the first
    # command's own precision term in (31) (S_u^T Qbar S_u) 0.28: R is a fraction of what it
    # competes with, neither dead-beat (the full reading's 4.5e-4) nor lazy (> 1). At the median
    # precision the loop's natural frequency (Q/R)^(1/4) is 8.8 rad/s, between the movement's
    # 2 pi / 8 s = 0.8 rad/s and the sampling's 1/dt = 25 rad/s. Not chosen from the verdict: the
    # sensitivity (R = 1e-3 .. 1e3) shows every value.
    control_weight: 1.0
    velocity_weight: 0.0 # s^2/rad^2; Calinon et al. (2014) track positions only
  pushes: 25             # instants along the movement, the minimum issue 10 asks (2 pushes each)
  push_speed: 0.2        # rad/s: a light nudge; it moves q by dt * 0.2 = 8 mrad in its first step, inside the fused
                         # joints' spread (standard deviations 1.5-62 mrad)
  push_window: 0.6       # s: 15 steps, longer than the position reading's time constant at the median precision (1/8.8 rad/s = 0.11 s)
  sensitivity: [1.0e-3, 1.0e-2, 1.0e-1, 1.0, 10.0, 100.0, 1000.0]   # R, six decades around both readings' choices

report:
  dpi: 120
  # every verdict is computed over these run seeds: seed 0 is this run, seeds 1-4 are companion
  # runs icub_transport-seed1 .. -seed4 (each redraws the demonstrations, the GMM start and the
  # learning), which `lamic run` brings up to date before this report
  seeds: [0, 1, 2, 3, 4]
