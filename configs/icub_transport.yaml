# The paper's transportation task on the iCub right arm (Duan et al. 2020, §4.2), as far as it is
# built: five demonstrations, GMMs in Cartesian and joint space, and the fused trajectory.
# Every value the paper does not give is a choice made here, and says why. Units: m, s, rad.

run:
  name: icub_transport   # artifacts in runs/icub_transport/, reports in reports/icub_transport/
  seed: 0                # drives the demonstrations' variations and the GMM initialisation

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

obstacle:
  position: [0.31, -0.25, 0.73]   # the paper's, world frame
  safety_radius: 0.05    # choice: 5 cm, checked by later stages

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
  reg_covar: 1.0e-6      # added to every covariance's diagonal
  init: kmeans++

fuse:
  damping: 0.02          # damped least squares near singularities (largest damping)
  singular_value: 0.02   # damping starts below this smallest singular value of J
  feedback: 1.0          # closed-loop IK: each step corrects the previous step's Cartesian error
  regularisation: 1.0e-8

report:
  dpi: 120
