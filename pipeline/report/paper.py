"""Values reported by Duan et al. (2020), quoted for side-by-side comparison."""

# Table 1 of the paper: imitation metrics of the toy example (§4.1).
TABLE1 = {
    "rmse": {"khatib": 0.37, "fajen": 0.41},
    "procrustes": {"khatib": 3.06, "fajen": 0.92},
}

# The arm experiment (§4.2): the learned field for the paper's obstacle, and no joint-limit violation.
ARM = {"learned_gamma": 1260.0, "learned_beta": 3.2, "joint_limit_violations": 0.0}
