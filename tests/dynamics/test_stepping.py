"""Free run and k-step prediction of scikit-learn models on the engine's loop: the plan
resolved from a model, the feature rows the model sees, the divergence bound that stops a
trajectory, the speed along a run, the fast path of linear models."""

import copy
import warnings

import numpy as np
import pandas as pd
import pytest
from _plants import plant_record
from sklearn.linear_model import Lars, LinearRegression, Ridge
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils._param_validation import InvalidParameterError

from skgp_ehsi.dynamics import (
    DynamicFeatures,
    make_one_step_data,
    simulate_record,
)
from skgp_ehsi.dynamics._stepping import (
    Plan,
    _linear_predictor,
    default_bound,
    filtered_speed,
    free_run,
    resolve_plan,
    run_steps,
)

DT, TAU = 0.01, 0.02


def fitted_pipeline(record, target="position", **feature_params):
    feature_params.setdefault("speed_time_constant", TAU)
    model = make_pipeline(DynamicFeatures(**feature_params), LinearRegression())
    return model.fit(*make_one_step_data(record, target=target))


def plan(predict, *, speed="derived", position_lags=0, command_lags=0, sampling_period=0.5,
         alpha=0.0, increment=False, silence_names=False):
    """A Plan with a hand-written predictor, so that every step can be computed by hand."""
    return Plan(predict, speed, position_lags, command_lags, sampling_period, alpha, increment,
                silence_names)


class Recorder:
    """A predictor that keeps a copy of every feature matrix it is given."""

    def __init__(self, function):
        self.function = function
        self.seen = []

    def __call__(self, X):
        self.seen.append(X.copy())
        return self.function(X)


def windows(n_steps, rows):
    """The commands of ``n_steps`` steps, each step's (n_traj, command_lags + 1) rows, as
    run_steps reads them: (n_steps, command_lags + 1, n_traj)."""
    return np.stack([np.asarray(rows(j), dtype=float).T for j in range(n_steps)]) \
        if n_steps else np.empty((0, 1, 1))


def constant(n_steps, n_traj, value=0.0, width=1):
    return windows(n_steps, lambda j: np.full((n_traj, width), value))


# -- the feature rows and the state update --------------------------------------------------------


def test_rows_hold_position_speed_command_then_lags_and_the_state_moves_on():
    predict = Recorder(lambda X: X[:, 0] + 1.0)
    position, speed = np.array([[1.0, 0.5]]), np.array([0.25])
    positions, steps = run_steps(
        plan(predict, position_lags=1, command_lags=1), position, speed,
        windows(3, lambda j: np.array([[10.0 + j, 9.0 + j]])), 100.0,
    )
    np.testing.assert_array_equal(steps, [-1])
    # x1 position, x2 speed, x3 command, then the position lag and the command lag; the speed
    # is the backward difference of the predictions ((2 - 1) / 0.5 = 2).
    np.testing.assert_array_equal(
        np.vstack(predict.seen),
        [[1.0, 0.25, 10.0, 0.5, 9.0], [2.0, 2.0, 11.0, 1.0, 10.0], [3.0, 2.0, 12.0, 2.0, 11.0]],
    )
    np.testing.assert_array_equal(positions, [[2.0], [3.0], [4.0]])
    # The caller's state is read, not written.
    np.testing.assert_array_equal(position, [[1.0, 0.5]])
    np.testing.assert_array_equal(speed, [0.25])


def test_without_speed_the_command_follows_the_position():
    predict = Recorder(lambda X: X[:, 0] + X[:, 1])
    positions, _ = run_steps(plan(predict, speed=None), np.zeros((1, 1)), np.zeros(1),
                             constant(2, 1, 2.0), 100.0)
    np.testing.assert_array_equal(np.vstack(predict.seen), [[0.0, 2.0], [2.0, 2.0]])
    assert positions[-1, 0] == 4.0


def test_an_increment_model_adds_its_prediction_to_the_current_position():
    the_plan = plan(lambda X: np.full(X.shape[0], 0.5), increment=True)
    positions, _ = run_steps(the_plan, np.array([[1.0]]), np.zeros(1), constant(4, 1), 100.0)
    np.testing.assert_array_equal(positions[:, 0], [1.5, 2.0, 2.5, 3.0])
    speeds = filtered_speed(positions, np.array([1.0]), np.zeros(1), the_plan)
    np.testing.assert_array_equal(speeds[:, 0], [1.0, 1.0, 1.0, 1.0])  # 0.5 per 0.5 s


def test_the_speed_is_filtered_with_the_plans_pole():
    # From rest, a unit step of the position every 0.5 s: raw speed 2, filtered 1, 1.5, 1.75.
    predict = Recorder(lambda X: X[:, 0] + 1.0)
    the_plan = plan(predict, alpha=0.5)
    positions, _ = run_steps(the_plan, np.zeros((1, 1)), np.zeros(1), constant(4, 1), 100.0)
    speeds = filtered_speed(positions, np.zeros(1), np.zeros(1), the_plan)
    np.testing.assert_allclose(speeds[:3, 0], [1.0, 1.5, 1.75], rtol=0, atol=1e-15)
    # The model saw the same speeds, one step later, as its feature x2.
    np.testing.assert_array_equal([X[0, 1] for X in predict.seen[1:]], speeds[:3, 0])


def test_zero_steps_change_nothing():
    calls = Recorder(lambda X: X[:, 0])
    positions, steps = run_steps(plan(calls, position_lags=1), np.array([[1.0, 2.0]]),
                                 np.array([3.0]), constant(0, 1), 10.0)
    np.testing.assert_array_equal(steps, [-1])
    assert calls.seen == [] and positions.shape == (0, 1)


def test_the_commands_may_be_a_strided_view():
    # What free_run and predict_k_step pass: a view with a negative stride over the lags.
    command = np.arange(6.0)
    lagged = np.lib.stride_tricks.sliding_window_view(command, 2)[:, ::-1]  # [u[t], u[t-1]]
    view = np.lib.stride_tricks.sliding_window_view(lagged, 2, axis=0)[:3]  # 3 steps, 2 traj
    predict = Recorder(lambda X: X[:, 1])
    run_steps(plan(predict, speed=None, command_lags=1), np.zeros((2, 1)), np.zeros(2), view,
              10.0)
    np.testing.assert_array_equal(predict.seen[0], [[0.0, 1.0, 0.0], [0.0, 2.0, 1.0]])
    np.testing.assert_array_equal(predict.seen[2], [[2.0, 3.0, 2.0], [3.0, 4.0, 3.0]])


# -- the divergence bound -----------------------------------------------------------------------


def doubling(X):
    return 2.0 * X[:, 0] + 1.0  # 1, 3, 7, 15, ... from 0


def test_a_position_on_the_bound_is_kept_and_one_beyond_it_stops_the_trajectory():
    positions, steps = run_steps(plan(doubling), np.zeros((1, 1)), np.zeros(1), constant(6, 1),
                                 7.0)
    # |7| <= 7 is inside; 15 at step 3 is not, and nothing is written from there on.
    np.testing.assert_array_equal(steps, [3])
    np.testing.assert_array_equal(positions[:3, 0], [1.0, 3.0, 7.0])
    assert np.all(np.isnan(positions[3:, 0]))


def test_the_bound_applies_to_negative_positions_too():
    _, steps = run_steps(plan(lambda X: X[:, 0] - 4.0), np.zeros((1, 1)), np.zeros(1),
                         constant(5, 1), 10.0)
    np.testing.assert_array_equal(steps, [2])  # -4, -8 inside; -12 beyond


def test_the_loop_stops_calling_the_model_once_every_trajectory_diverged():
    calls = Recorder(lambda X: np.full(X.shape[0], np.nan))
    positions, steps = run_steps(plan(calls), np.zeros((2, 1)), np.zeros(2), constant(50, 2),
                                 10.0)
    np.testing.assert_array_equal(steps, [0, 0])
    assert len(calls.seen) == 1 and np.all(np.isnan(positions))


def test_after_a_divergence_the_model_sees_only_the_trajectories_still_running():
    # Trajectory 1 steps by its command 6 and leaves the bound 10 at its second step.
    calls = Recorder(lambda X: X[:, 0] + X[:, 2])
    commands = windows(4, lambda j: np.array([[1.0], [6.0], [2.0]]))
    positions, steps = run_steps(plan(calls), np.zeros((3, 1)), np.zeros(3), commands, 10.0)
    np.testing.assert_array_equal(steps, [-1, 1, -1])
    assert [X.shape[0] for X in calls.seen] == [3, 3, 2, 2]
    np.testing.assert_array_equal(positions[:, 0], [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(positions[:, 2], [2.0, 4.0, 6.0, 8.0])
    assert positions[0, 1] == 6.0 and np.all(np.isnan(positions[1:, 1]))


def test_a_speed_that_overflows_is_divergence_even_inside_the_bound():
    positions, steps = run_steps(plan(lambda X: X[:, 0] + 1e300, sampling_period=1e-10),
                                 np.zeros((1, 1)), np.zeros(1), constant(3, 1), 1e308)
    np.testing.assert_array_equal(steps, [0])
    assert np.all(np.isnan(positions))


def test_floating_point_trouble_in_the_model_is_divergence_not_a_warning():
    # pytest turns RuntimeWarning into an error: the loop must silence it and report the step.
    _, steps = run_steps(plan(lambda X: np.log(X[:, 0] - 1.0)), np.zeros((1, 1)), np.zeros(1),
                         constant(3, 1), 10.0)
    np.testing.assert_array_equal(steps, [0])


def test_a_models_own_non_finite_warning_is_silenced():
    def warns(X):
        warnings.warn(f"{X.shape[0]} of {X.shape[0]} predictions are not finite", UserWarning,
                      stacklevel=2)
        return np.full(X.shape[0], np.inf)

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, steps = run_steps(plan(warns), np.zeros((1, 1)), np.zeros(1), constant(3, 1), 10.0)
    np.testing.assert_array_equal(steps, [0])


@pytest.mark.parametrize("silence", [True, False])
def test_the_feature_name_warning_is_silenced_only_when_the_plan_says_so(silence):
    def warns(X):
        warnings.warn("X does not have valid feature names, but the model was fitted with them",
                      UserWarning, stacklevel=2)
        return X[:, 0]

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_steps(plan(warns, silence_names=silence), np.zeros((1, 1)), np.zeros(1),
                  constant(2, 1), 10.0)
    assert len(caught) == (0 if silence else 2)


# -- free_run: the initial state and the outputs --------------------------------------------------


def test_a_short_history_is_edge_padded_before_the_first_sample():
    predict = Recorder(lambda X: X[:, 0])
    command = np.array([[3.0, 4.0, 5.0]])
    free_run(plan(predict, position_lags=2, command_lags=1), command, np.array([[0.7]]),
             np.array([[0.1]]), 10.0)
    # At rest before the start: the position lags repeat 0.7, the command lag repeats 3.
    np.testing.assert_array_equal(predict.seen[0], [[0.7, 0.1, 3.0, 0.7, 0.7, 3.0]])
    np.testing.assert_array_equal(predict.seen[1][0, 2:], [4.0, 0.7, 0.7, 3.0])


def test_a_history_of_several_samples_starts_from_its_last_one():
    predict = Recorder(lambda X: X[:, 0])
    command = np.array([[3.0, 4.0, 5.0, 6.0]])
    out_position, out_speed, diverged_at = free_run(
        plan(predict, position_lags=1, command_lags=1), command, np.array([[0.2, 0.4]]),
        np.array([[0.0, 0.8]]), 10.0,
    )
    # Current position 0.4 with lag 0.2; current command 4 (sample 1) with lag 3.
    np.testing.assert_array_equal(predict.seen[0], [[0.4, 0.8, 4.0, 0.2, 3.0]])
    assert len(predict.seen) == 2  # 4 samples, 2 of them given
    np.testing.assert_array_equal(out_position, [[0.2, 0.4, 0.4, 0.4]])
    np.testing.assert_array_equal(out_speed[:, :2], [[0.0, 0.8]])
    np.testing.assert_array_equal(diverged_at, [-1])


def test_a_diverged_free_run_is_nan_after_its_diverging_sample():
    out_position, out_speed, diverged_at = free_run(
        plan(doubling), np.zeros((2, 8)), np.array([[0.0], [-1.0]]), np.zeros((2, 1)), 7.0
    )
    # From 0: 1, 3, 7, then 15 at sample 4; from -1 the model stays at -1.
    np.testing.assert_array_equal(diverged_at, [4, -1])
    np.testing.assert_array_equal(out_position[0, :4], [0.0, 1.0, 3.0, 7.0])
    assert np.all(np.isnan(out_position[0, 4:])) and np.all(np.isnan(out_speed[0, 4:]))
    np.testing.assert_array_equal(out_position[1], np.full(8, -1.0))


# -- default_bound --------------------------------------------------------------------------------


def test_the_default_bound_is_a_thousand_times_the_largest_absolute_reference():
    assert default_bound(np.array([0.5, -2.0, 1.0]), None) == 2000.0


@pytest.mark.parametrize("reference", [np.zeros(4), np.array([])])
def test_a_reference_at_rest_or_empty_gives_a_bound_of_a_thousand(reference):
    assert default_bound(reference, None) == 1000.0


def test_a_given_bound_wins_over_the_reference():
    bound = default_bound(np.array([1e6]), 3)
    assert bound == 3.0 and isinstance(bound, float)


@pytest.mark.parametrize("bound", [0.0, -1.0, float("nan")])
def test_a_bound_that_is_not_positive_is_refused(bound):
    with pytest.raises(ValueError, match="divergence_bound must be > 0"):
        default_bound(np.ones(3), bound)


# -- resolve_plan ---------------------------------------------------------------------------------


def test_a_pipeline_of_features_alone_is_refused():
    with pytest.raises(ValueError, match="holds only DynamicFeatures; it needs a regressor"):
        resolve_plan(make_pipeline(DynamicFeatures()), None, DT, None, "position")


def test_features_of_another_type_are_refused_by_name():
    model = LinearRegression().fit(np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(TypeError, match="features must be a DynamicFeatures, got StandardScaler"):
        resolve_plan(model, StandardScaler(), DT, None, "position")


def test_invalid_feature_settings_are_refused_before_simulating():
    model = LinearRegression().fit(np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(InvalidParameterError, match="position_lags"):
        resolve_plan(model, DynamicFeatures(position_lags=-1), DT, None, "position")


def test_a_model_without_predict_is_refused_by_name():
    class Opaque:
        pass

    with pytest.raises(TypeError, match=r"The model \(Opaque\) has no predict method"):
        resolve_plan(Opaque(), None, DT, None, "position")


def test_the_plan_checks_the_size_of_what_the_model_returns():
    class TwoValues:
        def predict(self, X):
            return np.zeros(2)

    resolved = resolve_plan(TwoValues(), None, DT, None, "position")
    with pytest.raises(ValueError, match="The model returned 2 values for 3 rows"):
        resolved.predict(np.zeros((3, 3)))


def test_the_plan_reads_the_pipelines_features_and_target():
    model = fitted_pipeline(plant_record(), target="increment", speed="derived", position_lags=1)
    resolved = resolve_plan(model, None, None, None, "increment")
    assert resolved.increment and resolved.speed == "derived" and resolved.position_lags == 1
    assert resolved.sampling_period == pytest.approx(DT)
    assert resolved.alpha == pytest.approx(np.exp(-DT / TAU), rel=1e-12)


def test_without_speed_or_period_a_step_is_one_unit_of_time():
    model = LinearRegression().fit(np.zeros((3, 2)), np.zeros(3))
    resolved = resolve_plan(model, DynamicFeatures(speed=None), None, None, "position")
    assert resolved.sampling_period == 1.0 and resolved.alpha == 0.0


def test_a_measured_speed_may_take_its_filter_from_the_caller():
    # The features did not derive the speed, so the logger's filter is declared here.
    model = LinearRegression().fit(np.zeros((3, 3)), np.zeros(3))
    resolved = resolve_plan(model, DynamicFeatures(speed="measured"), DT, TAU, "position")
    assert resolved.alpha == pytest.approx(np.exp(-DT / TAU), rel=1e-12)


def test_a_longer_pipeline_predicts_with_everything_after_the_features():
    record = plant_record()
    model = make_pipeline(DynamicFeatures(speed_time_constant=TAU), StandardScaler(), Ridge())
    model.fit(*make_one_step_data(record))
    resolved = resolve_plan(model, None, None, None, "position")
    X = np.random.default_rng(0).normal(size=(5, 3))
    np.testing.assert_array_equal(resolved.predict(X), model[1:].predict(X))


def test_names_known_to_the_model_are_silenced_in_the_loop():
    names = pd.DataFrame(np.zeros((3, 3)), columns=["x1", "x2", "x3"])
    named = LinearRegression().fit(names, np.zeros(3))
    unnamed = LinearRegression().fit(names.to_numpy(), np.zeros(3))
    assert resolve_plan(named, None, DT, None, "position").silence_names
    assert not resolve_plan(unnamed, None, DT, None, "position").silence_names


# -- the fast path of linear models ---------------------------------------------------------------


class ValidatingLinearRegression(LinearRegression):
    """A linear model whose predict is not LinearRegression's own: the general path."""

    def predict(self, X):
        return super().predict(X)


def test_a_linear_model_steps_on_its_coefficients_with_the_same_trajectory():
    from skgp_ehsi.dynamics._stepping import _linear_predictor

    record = plant_record()
    fast = fitted_pipeline(record, speed="derived")
    general = make_pipeline(DynamicFeatures(speed="derived", speed_time_constant=TAU),
                            ValidatingLinearRegression())
    general.fit(*make_one_step_data(record))
    assert _linear_predictor(fast[-1]) is not None and _linear_predictor(general[-1]) is None
    np.testing.assert_array_equal(simulate_record(fast, record).position,
                                  simulate_record(general, record).position)


def test_models_that_inherit_linear_regressions_predict_take_the_fast_path():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(30, 3))
    model = Lars().fit(X, X @ [1.0, -2.0, 0.5] + 0.3)
    fast = _linear_predictor(model)
    assert fast is not None
    np.testing.assert_allclose(fast(X), model.predict(X), rtol=0, atol=1e-12)


class ClippedLinearRegression(LinearRegression):
    """A linear model whose own predict differs from the product: it must be called."""

    def predict(self, X):
        return np.clip(super().predict(X), -1.0, 1.0)


def test_an_own_predict_and_several_outputs_take_the_general_path():
    X = np.random.default_rng(0).normal(size=(30, 3))
    # Which scikit-learn models have their own predict varies by release (Ridge had none in
    # 1.8 and has one in 1.9), so the rule is tested on a model of our own.
    assert _linear_predictor(ClippedLinearRegression().fit(X, 3 * X[:, 0])) is None
    # Two outputs give a 2-D coef_; the simulator steps one position.
    assert _linear_predictor(LinearRegression().fit(X, X[:, :2])) is None


# -- a model that hands over its program ---------------------------------------------------------


class _ByPredict:
    """The same GP model seen only through ``predict``: the loop calls it at every step."""

    def __init__(self, model):
        self.model = model
        self.n_features_in_ = model.n_features_in_

    def predict(self, X):
        return self.model.predict(X)


@pytest.fixture(scope="module")
def gp_increment_model():
    from skgp_ehsi import GPRegressor

    record = plant_record()
    features = DynamicFeatures(speed_time_constant=TAU)
    X, y = make_one_step_data(record, target="increment")
    rows = features.fit_transform(X)
    model = GPRegressor(population_size=40, generations=3, function_set=("add", "mul", "tanh"),
                        random_state=0).fit(rows, y)
    return model, features, record


@pytest.mark.parametrize("engine",
                         ["numpy", pytest.param("compiled", marks=pytest.mark.needs_numba)])
def test_a_gp_model_steps_its_program_as_its_predict_would(gp_increment_model, engine):
    model, features, record = gp_increment_model
    model = copy.deepcopy(model).set_params(engine=engine)
    program, plan_engine = model._stepping_program()
    assert program is model.program_ and plan_engine == engine
    assert resolve_plan(model, features, None, None, "increment").program is model.program_
    direct = simulate_record(model, record, target="increment", features=features)
    through_predict = simulate_record(_ByPredict(model), record, target="increment",
                                      features=features)
    if engine == "numpy":  # the same evaluation, so the same bits
        np.testing.assert_array_equal(direct.position, through_predict.position)
    else:  # tanh's last bits may differ between the engines
        np.testing.assert_allclose(direct.position, through_predict.position, rtol=1e-12,
                                   atol=1e-15)


def test_a_handed_over_program_is_stepped_without_calling_predict(gp_increment_model):
    model, features, record = gp_increment_model

    class ProgramOnly:
        n_features_in_ = model.n_features_in_

        def predict(self, X):
            raise AssertionError("predict was called in a free run")

        def _stepping_program(self):
            return model.program_, "numpy"

    result = simulate_record(ProgramOnly(), record, target="increment", features=features)
    expected = simulate_record(_ByPredict(model), record, target="increment", features=features)
    np.testing.assert_array_equal(result.position, expected.position)
