"""What the figures state, read from the axes they draw on: the fields' parameters in the
paper's symbols, fig7's closest approaches and safety radius, the learned (γ, β) it names, and
the push panel's verdict statistics."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pipeline import verdicts  # noqa: E402
from pipeline.core.learning import median_run  # noqa: E402
from pipeline.core.metrics import min_distance  # noqa: E402
from pipeline.report import arm, mic  # noqa: E402
from pipeline.paper import field_parameters  # noqa: E402
from pipeline.stages.arm import report as report_arm  # noqa: E402


@pytest.fixture
def ax():
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


def test_field_parameters_are_named_by_the_papers_symbols_in_its_order():
    assert field_parameters({"beta": 3.2, "gamma": 1260.0}) == "γ = 1260 s, β = 3.2 /rad"
    assert field_parameters({"gamma": 2000.0, "beta": 6.3662, "cutoff": True}) == "γ = 2000 s, β = 6.366 /rad, cut at φ ≥ π/2"
    assert field_parameters({"eta": 0.12, "rho0": 0.15}) == "η = 0.12 m⁴, ρ₀ = 0.15 m"


def test_the_distance_panel_states_each_paths_closest_approach_and_draws_the_radius(ax):
    t = np.linspace(0.0, 1.0, 50)
    obstacle = np.array([0.3, -0.2, 0.7])
    near = obstacle + np.c_[t - 0.5, 0.04 + 0 * t, 0 * t]
    far = near + [0.0, 0.05, 0.0]
    paths = {"near": (near, dict(color="tab:red")), "far": (far, dict(color="tab:blue"))}
    lines = arm._distances(ax, t, paths, obstacle, safety=0.05, margin=0.01)
    for line, (label, (x, _)) in zip(lines, paths.items()):
        assert line.get_label() == f"{label}; closest {1e3 * min_distance(x, obstacle)[0]:.1f} mm"
    levels = sorted(line.get_ydata()[0] for line in ax.get_lines() if len(set(line.get_ydata())) == 1 and len(line.get_ydata()) == 2)
    assert levels == pytest.approx([50.0, 60.0])  # r and r + m, in mm


class _Stub:
    """What _cartesian_paths reads of an artifact."""

    def __init__(self, arrays: dict, attrs: dict | None = None, config: dict | None = None):
        self.arrays, self.attrs, self.config = arrays, attrs or {}, config or {}

    def array(self, name, shape):
        return self.arrays[name]


def test_fig7_names_the_median_cost_runs_learned_gamma_beta_not_the_mean():
    k, runs = 5, 3
    x = np.zeros((k, 3))
    crkr = _Stub({"greedy/cost": np.array([3.0, 1.0, 2.0]), "greedy/gamma": np.array([1000.0, 5000.0, 2100.0]),
                  "greedy/beta": np.array([1.0, 4.0, 1.75]), "greedy/x": np.zeros((runs, k, 3))},
                 {"median_run": median_run(np.array([3.0, 1.0, 2.0]))})  # stored by learn-hyper, read by the report
    cdmp = _Stub({"reference/x": x, "rollouts/none/x": x, "rollouts/fajen/x": x}, {"field": "fajen"},
                 {"train_cdmp": {"fields": {"fajen": {"gamma": 1260.0, "beta": 3.2}}}})
    assert report_arm.median_run(crkr) == 2
    labels = list(report_arm._cartesian_paths(cdmp, crkr, "executed", x))
    learned = [label for label in labels if label.startswith("learned")]
    assert learned == ["learned (γ, β) = (2100, 1.75): the greedy policy of learn-hyper run 2 (median cost of 3) at this obstacle"]
    assert "Fajen field as configured: γ = 1260 s, β = 3.2 /rad" in labels


def test_the_push_panel_prints_the_statistics_its_verdicts_judge(ax):
    rows = [verdicts.judge("minimal intervention (full reading): pushes", "share of instants", 0.76, ">=", 0.8, 25),
            verdicts.judge("minimal intervention (full reading): grows", "Spearman", 0.208, ">=", 0.3, 50)]
    pushes = {"variance_high": np.array([1e-3, 2e-3]), "variance_low": np.array([1e-5, 2e-5]),
              "deviation_high": np.array([1e-2, 2e-2]), "deviation_low": np.array([1e-3, 2e-3]), "verdicts": rows}
    mic._push_panel(ax, pushes)
    assert ax.get_title().split("\n") == ["share of instants: 0.76 (≥ 0.8) → fails", "Spearman: 0.208 (≥ 0.3) → fails"]
