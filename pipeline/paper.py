"""Values reported by Duan et al. (2020), quoted for side-by-side comparison, and the paper's
symbols for the fields' parameters, so that every figure names them alike."""

# Table 1 of the paper: imitation metrics of the toy example (§4.1).
TABLE1 = {
    "rmse": {"khatib": 0.37, "fajen": 0.41},
    "procrustes": {"khatib": 3.06, "fajen": 0.92},
}

# The arm experiment (§4.2): the learned field for the paper's obstacle, and no joint-limit violation.
ARM = {"learned_gamma": 1260.0, "learned_beta": 3.2, "joint_limit_violations": 0.0}

# A field parameter's symbol and unit (config.KhatibField, config.FajenField).
SYMBOLS = {"gamma": ("γ", "s"), "beta": ("β", "/rad"), "eta": ("η", "m⁴"), "rho0": ("ρ₀", "m")}
CUTOFF = "cut at φ ≥ π/2"


def field_parameters(parameters: dict) -> str:
    """A field's parameters in the paper's symbols and order, e.g. "γ = 1260 s, β = 3.2 /rad"."""
    parts = [f"{symbol} = {parameters[key]:.4g} {unit}" for key, (symbol, unit) in SYMBOLS.items() if key in parameters]
    return ", ".join(parts + ([CUTOFF] if parameters.get("cutoff") else []))
