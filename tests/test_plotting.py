import io
import re
import sys
import warnings

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from skgp_ehsi import GPRegressor
from skgp_ehsi.datasets import load_actuator, load_actuator_records
from skgp_ehsi.dynamics import (
    DynamicFeatures,
    SimulationDivergedWarning,
    predict_k_step,
    simulate_free_run,
    simulate_record,
)
from skgp_ehsi.plotting import (
    plot_commands,
    plot_history,
    plot_pareto_front,
    plot_residuals,
    plot_trajectories,
    plot_tree,
)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def fit():
    data = load_actuator(as_frame=True)
    model = GPRegressor(population_size=60, generations=5, random_state=0)
    model.fit(data.data.iloc[:800], data.target.iloc[:800])
    records = {name: record.iloc[:800] for name, record in load_actuator_records().items()}
    features = DynamicFeatures(speed_time_constant=data.speed_time_constant)
    return model, records, features


def _png_size(figure) -> int:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=50)
    assert buffer.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
    return len(buffer.getvalue())


def _labels(ax):
    return [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]


def test_plot_history_of_a_fit(fit):
    model, _, _ = fit
    ax = plot_history(model)
    assert _labels(ax) == ["best", "mean", "median"]
    assert ax.get_yscale() == "log" and ax.get_xlabel() == "generation"
    assert ax.get_ylabel() == "training error (sse)" and ax.get_title() == "Fitness history"
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), model.history_["best_error"])
    assert _png_size(ax.figure) > 5000


def test_plot_history_into_given_axes_and_checks_columns():
    _, ax = plt.subplots()
    history = pd.DataFrame({"best_error": [1.0, 0.5], "mean_error": [np.inf, 2.0]})
    assert plot_history(history, ax=ax, columns=["best_error", "mean_error"], log=False) is ax
    assert np.isnan(ax.get_lines()[1].get_ydata()[0])  # a generation with no finite error
    with pytest.raises(ValueError, match="median_error"):
        plot_history(history)
    with pytest.raises(ValueError, match="not fitted"):
        plot_history(GPRegressor())


def test_plot_pareto_front_marks_the_selected_model(fit):
    model, _, _ = fit
    ax = plot_pareto_front(model)
    assert _labels(ax) == ["non-dominated programs", "selected model"]
    star = ax.get_lines()[1]
    selected = model.pareto_front_[model.pareto_front_["selected"]]
    assert len(selected) == 1 and star.get_xdata()[0] == selected["complexity"].iloc[0]
    assert ax.texts and ax.texts[0].get_text()[:10] == model.expression_[:10]
    assert _png_size(ax.figure) > 5000


def test_plot_tree_draws_every_node_and_edge(fit):
    model, _, _ = fit
    ax = plot_tree(model)
    assert len(ax.texts) == model.program_.size
    assert len(ax.get_lines()) == model.program_.size - 1
    assert re.match(rf"Expression tree: {model.program_.size} nodes", ax.get_title())
    assert _png_size(ax.figure) > 5000


def test_plot_tree_layout_centres_parents():
    ax = plot_tree("u * (v + 2.0)", feature_names=["u", "v"])
    positions = {t.get_text(): t.get_position() for t in ax.texts}
    assert positions["\u00d7"] == ((0.0 + 1.5) / 2, -1)
    assert positions["+"] == (1.5, -2) and positions["u"] == (0.0, -2)
    assert positions["v"] == (1.0, -3) and positions["2"] == (2.0, -3)


def test_plot_trajectories_of_several_records(fit):
    model, records, features = fit
    names = ["train", "validation_1"]
    panels = [
        {"free run": simulate_record(model, records[n], features=features),
         "one step": predict_k_step(model, records[n], 1, features=features)}
        for n in names
    ]
    axes = plot_trajectories(panels, titles=names)
    assert len(axes) == 2 and [a.get_title() for a in axes] == names
    for ax in axes:
        labels = _labels(ax)
        assert labels[0] == "measured"
        assert labels[1].startswith("free run (RMS ") and labels[1].endswith(" rad)")
        assert labels[2].startswith("one step (RMS ")
        assert ax.get_xlabel() == "time [s]" and ax.get_ylabel() == "position [rad]"
    assert _png_size(axes[0].figure) > 10000


def test_plot_trajectories_of_arrays_and_a_diverged_run():
    ax = plot_trajectories({"a": np.arange(5.0), "b": np.arange(5.0) + 1},
                           measured=np.arange(5.0), quantity="angle", unit="deg")
    assert _labels(ax) == ["measured", "a (RMS 0 deg)", "b (RMS 1 deg)"]
    assert ax.get_xlabel() == "sample" and ax.get_ylabel() == "angle [deg]"

    class Doubling:  # x1' = 2 x1: diverges
        def predict(self, X):
            return 2.0 * np.asarray(X)[:, 0]

    with pytest.warns(SimulationDivergedWarning):
        result = simulate_free_run(Doubling(), np.zeros(40), 1.0, sampling_period=0.1)
    ax = plot_trajectories(result)
    assert _labels(ax) == ["free run", "free run diverged"]
    with pytest.raises(ValueError, match="list of 2"):
        plot_trajectories([np.zeros(3), np.zeros(3)], measured=np.zeros(3))
    with pytest.raises(ValueError, match="2 Axes"):
        plot_trajectories([np.zeros(3), np.zeros(3)], ax=plt.subplots()[1])


@pytest.mark.parametrize("kind", ["time", "histogram", "predicted"])
def test_plot_residuals_of_a_simulation(fit, kind):
    model, records, features = fit
    result = simulate_record(model, records["validation_1"], features=features)
    ax = plot_residuals(result, kind=kind)
    assert ax.get_title().startswith("Position residuals: RMS ")
    label = "residual, measured - model [rad]"
    assert label in (ax.get_xlabel(), ax.get_ylabel())
    if kind == "time":
        assert _labels(ax)[0] == "residual" and ax.get_xlabel() == "time [s]"
    if kind == "histogram":
        assert len(ax.patches) > 5
    assert _png_size(ax.figure) > 5000


def test_plot_residuals_of_a_regressor(fit):
    model, _, _ = fit
    data = load_actuator(as_frame=True)
    ax = plot_residuals(model, data.target.iloc[:200], X=data.data.iloc[:200])
    residual = data.target.iloc[:200].to_numpy() - model.predict(data.data.iloc[:200])
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), residual)
    with pytest.raises(ValueError, match="X and measured"):
        plot_residuals(model, data.target)
    with pytest.raises(ValueError, match="kind"):
        plot_residuals(np.zeros(3), np.zeros(3), kind="qq")
    with pytest.raises(ValueError, match="measured output"):
        plot_residuals(np.zeros(3))


def test_plot_residuals_of_constant_residuals():
    ax = plot_residuals(np.full(30, 0.5), measured=np.ones(30), kind="histogram")
    assert sum(p.get_height() for p in ax.patches) == 30


def test_plot_commands_of_the_bundled_records():
    records = load_actuator_records()
    axes = plot_commands(records)
    assert [a.get_title() for a in axes] == ["train", "validation_1", "validation_2"]
    for ax, record in zip(axes, records.values(), strict=True):
        np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), record["command"])
        assert ax.get_ylabel() == "command [V]" and ax.get_xlabel() == "time [s]"
    assert _png_size(axes[0].figure) > 10000
    ax = plot_commands(load_actuator("validation_2"))
    assert ax.get_title() == "validation_2"
    assert plot_commands(records["train"], titles=["APRBS"]).get_title() == "APRBS"
    with pytest.raises(ValueError, match="titles has 1"):
        plot_commands(records, titles=["one"])
    with pytest.raises(ValueError, match="no 'u' column"):
        plot_commands(records["train"], column="u")


def test_missing_matplotlib_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    with pytest.raises(ImportError, match=re.escape('pip install "skgp_ehsi[plot]"')):
        plot_tree("x0 + 1.0")


def test_no_warning_from_plotting(fit):
    model, _, _ = fit
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plot_history(model)
        plot_pareto_front(model)
        plot_tree(model)


def test_a_plot_the_fitted_model_cannot_make_says_why():
    from skgp_ehsi import GPSystemIdentifier
    from skgp_ehsi.plotting import plot_pareto_front

    u = np.sin(np.linspace(0, 20, 120))
    model = GPSystemIdentifier(population_size=10, generations=1, random_state=0,
                               speed=None).fit(u[:, None], np.cumsum(u) * 0.01)
    with pytest.raises(TypeError, match="fitted GPSystemIdentifier has no pareto_front_"):
        plot_pareto_front(model)
    with pytest.raises(ValueError, match="not fitted yet"):
        plot_pareto_front(GPSystemIdentifier())


def test_plot_pareto_front_marks_other_models_and_keeps_the_label_inside():
    front = pd.DataFrame({"complexity": [3, 5, 9, 15], "error": [9.0, 2.0, 0.9, 0.5],
                          "expression": ["a", "b", "c", "d"], "selected": [False, True, False,
                                                                            False]})
    ax = plot_pareto_front(front, selected_label="the search's own pick",
                           others={"GP 1": (21, 0.7), "GP 2": (12, 1.1)})
    assert _labels(ax) == ["non-dominated programs", "the search's own pick", "GP 1 (21 nodes)",
                           "GP 2 (12 nodes)"]
    gp1 = ax.get_lines()[2]
    assert (gp1.get_xdata()[0], gp1.get_ydata()[0]) == (21, 0.7)
    # The star is on the left half: its label box opens to the right, away from the y-axis.
    assert ax.texts[0].get_horizontalalignment() == "left"
    plt.close(ax.figure)
