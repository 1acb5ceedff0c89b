"""GPSystemIdentifier: records, MISO, several outputs, free run (scikit-learn's checks are in
tests/test_sklearn_checks.py)."""

import re
import warnings

import numpy as np
import pandas as pd
import pytest
from sklearn.exceptions import DataDimensionalityWarning

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi.datasets import load_actuator_records
from skgp_ehsi.dynamics import SimulationDivergedWarning, derive_speed

DT = 0.01
# Fixed lags, so that the regressors a test names are known; the other defaults (term models,
# free-run refinement, the engine) stay.
SMALL = dict(population_size=60, generations=8, horizon=20, switch_generation=2,
             function_set=("add", "sub", "mul", "tanh"), output_lags=0, input_lags=0,
             random_state=0)

# -- synthetic plants of known structure ---------------------------------------------------------


def steps(rng, n, width=25, low=-1.0, high=1.0):
    return np.repeat(rng.uniform(low, high, n // width + 1), width)[:n]


def first_order(u, disturbance=None, y0=0.0, a=0.1):
    """``y[k+1] = y[k] + a (tanh(u[k]) - y[k]) + 0.05 d[k]``."""
    y = np.full(u.size, y0)
    d = np.zeros(u.size) if disturbance is None else disturbance
    for k in range(u.size - 1):
        y[k + 1] = y[k] + a * (np.tanh(u[k]) - y[k]) + 0.05 * d[k]
    return y


def record(u, y, **extra):
    frame = pd.DataFrame({"time": np.arange(u.size) * DT, "command": u, "position": y})
    return frame.assign(**extra)


def test_miso_command_and_measured_disturbance():
    rng = np.random.default_rng(1)
    u, d = steps(rng, 400), steps(rng, 400, width=40)
    X, y = np.column_stack([u, d]), first_order(u, d)
    rng = np.random.default_rng(2)
    u_val, d_val = steps(rng, 400, low=-1.2, high=1.2), steps(rng, 400, width=40)
    X_val = np.column_stack([u_val, d_val])
    scores = []
    for seed in range(5):
        model = GPSystemIdentifier(speed=None, **(SMALL | {"random_state": seed})).fit(X, y)
        assert model.n_features_in_ == 2 and model.feature_names_[0] == ["y", "u0", "u1"]
        assert "u1" in model.expression_ and "u0" in model.expression_
        scores.append(model.score(X_val, first_order(u_val, d_val)))
    # Measured over seeds 0-9 (numpy 2.4.6): 0.955-0.9997, median 0.9910 over seeds 0-4, where
    # one seed in three is below 0.99; a linear ARX model scores 0.9909.
    assert np.median(scores) > 0.985, scores


def test_several_records_are_not_joined():
    rng = np.random.default_rng(3)
    starts = (0.0, 0.8, -0.6)
    records = [record(u, first_order(u, y0=y0))
               for u, y0 in zip([steps(rng, 250) for _ in starts], starts, strict=True)]
    model = GPSystemIdentifier(speed=None, **SMALL).fit(records)
    validation = record(u := steps(rng, 300), first_order(u, y0=0.5))
    assert model.score(validation) > 0.99
    predictions = model.predict(records[:2])
    assert [p.shape for p in predictions] == [(250,), (250,)]
    # Each record's free run starts from its own measured state.
    assert [p[0] for p in predictions] == [0.0, 0.8]
    assert model.score(records) > 0.99


def test_one_model_per_output():
    rng = np.random.default_rng(4)
    U = np.column_stack([steps(rng, 300), steps(rng, 300, width=30)])
    Y = np.column_stack([first_order(U[:, 0]), first_order(U[:, 1], a=0.2)])
    model = GPSystemIdentifier(speed=None, **SMALL).fit(U, Y)
    assert model.n_outputs_ == 2 and len(model.programs_) == 2
    assert model.predict(U).shape == (300, 2)
    assert [names[0] for names in model.feature_names_] == ["y0", "y1"]
    U_val = np.column_stack([steps(rng, 300), steps(rng, 300, width=30)])
    Y_val = np.column_stack([first_order(U_val[:, 0]), first_order(U_val[:, 1], a=0.2)])
    assert model.score(U_val, Y_val) > 0.98


def test_measured_speed_equals_derived_when_the_logger_filter_matches():
    rng = np.random.default_rng(5)
    u = steps(rng, 300)
    y = first_order(u)
    rec = record(u, y, speed=derive_speed(y, DT, 0.02))
    settings = dict(SMALL, generations=4, speed_time_constant=0.02)
    measured = GPSystemIdentifier(speed="measured", **settings).fit(rec)
    derived = GPSystemIdentifier(speed="derived", **settings).fit(rec.drop(columns="speed"))
    assert measured.expression_ == derived.expression_
    assert measured.sampling_period_ == pytest.approx(DT)
    assert measured.feature_names_[0] == ["position", "position_speed", "command"]
    with pytest.raises(ValueError, match="speed='measured'"):
        GPSystemIdentifier(speed="measured", **settings).fit(np.c_[u], y)


def test_acceleration_needs_speed():
    rng = np.random.default_rng(6)
    u = steps(rng, 100)
    with pytest.raises(ValueError, match="acceleration"):
        GPSystemIdentifier(speed=None, acceleration=True, **SMALL).fit(u[:, None], u)
    model = GPSystemIdentifier(acceleration=True, **dict(SMALL, generations=3))
    model.fit(u[:, None], first_order(u))
    assert model.feature_names_[0] == ["y", "y_speed", "y_accel", "u0"]


@pytest.mark.parametrize(
    ("initial_output", "message"),
    [([np.nan], "NaN or infinity"),
     ([0.1, 0.2, 0.3, 0.4], "has 4 samples, but the model starts from max_lag_ \\+ 1 = 3"),
     ([[0.1, 0.2]], r"shape \(n_initial,\) or \(n_initial, 1\), got \(1, 2\)"),
     ([], "shape"),
     (["a"], "initial_output must be numbers")],
)
def test_a_bad_initial_state_is_named(initial_output, message):
    u = steps(np.random.default_rng(7), 200)
    model = GPSystemIdentifier(speed=None, **dict(SMALL, output_lags=2)).fit(u[:, None],
                                                                     first_order(u))
    with pytest.raises(ValueError, match=message):
        model.predict(u[:, None], initial_output=initial_output)


def test_predict_from_a_given_initial_state_and_divergence():
    rng = np.random.default_rng(7)
    u = steps(rng, 200)
    model = GPSystemIdentifier(speed=None, **dict(SMALL, output_lags=2)).fit(u[:, None],
                                                                     first_order(u))
    start = model.predict(u[:, None], initial_output=[0.3])
    assert start[:3].tolist() == [0.3, 0.3, 0.3]  # padded at rest before the first sample
    with pytest.warns(SimulationDivergedWarning):
        far = model.predict(u[:, None], initial_output=[1e9])
    assert np.isnan(far[-1])
    with pytest.warns(SimulationDivergedWarning):
        assert model.score(u[:, None], np.full(200, 1e9)) == -np.inf


def test_the_divergence_band_follows_outputs_in_small_units():
    u = steps(np.random.default_rng(7), 200)
    y = 1e-3 * first_order(u)  # millimetres logged in metres: the band is 1000 max|y|, not 1000
    model = GPSystemIdentifier(speed=None, **dict(SMALL, output_lags=2)).fit(u[:, None], y)
    bound = 1e3 * np.abs(y).max()
    with pytest.warns(SimulationDivergedWarning, match=f"left \\+-{bound:g}"):
        far = model.predict(u[:, None], initial_output=[2 * bound])
    assert np.isnan(far[-1])


def test_fewer_rows_than_weights_are_said_and_a_single_row_is_refused():
    u = steps(np.random.default_rng(7), 200)
    model = GPSystemIdentifier(speed=None, **SMALL)
    with pytest.warns(DataDimensionalityWarning, match=r"leave 2 one-step row\(s\) to fit, "
                      r"with 0 lag\(s\); the model linear in its 2 regressors has 3 weights"):
        model.fit(u[:3, None], first_order(u)[:3])
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataDimensionalityWarning)
        model.fit(u[:4, None], first_order(u)[:4])  # 3 rows, 3 weights
    with pytest.raises(ValueError, match=r"leave 1 one-step row.* once validation_fraction=0\.99 "
                                         "is held out"):
        model.set_params(validation_fraction=0.99).fit(u[:, None], first_order(u))


def test_the_identifier_reports_an_exact_linear_law_without_a_rounding_intercept():
    u = np.random.default_rng(0).uniform(-1, 1, 200)
    y = np.zeros(200)
    for k in range(199):
        y[k + 1] = 0.9 * y[k] + 0.2 * u[k]
    model = GPSystemIdentifier(speed=None, output_lags=0, input_lags=0, population_size=20,
                               generations=2, random_state=0).fit(u[:, None], y)
    assert sorted(model.expression_.split(" + ")) == ["-0.1 * y", "0.2 * u0"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_model_of_the_next_output_keeps_the_input_it_needs(seed):
    # A fast-sampled mass-spring-damper with a saturated force: its output's spread dwarfs
    # the increments, so pruning by a share of it once left only y[k+1] = 2 y - y_lag1
    # (free-run R^2 0.009 on these seeds before the budget became the increment's).
    rng = np.random.default_rng(1)
    n, dt = 1500, 0.01
    u = np.repeat(rng.uniform(-1, 1, n // 50), 50)
    y, position, speed = np.zeros(n), 0.0, 0.0
    for k in range(n - 1):
        for _ in range(10):
            speed += (-40 * position - 6 * speed + 40 * np.clip(u[k], -0.6, 0.6)) * dt / 10
            position += speed * dt / 10
        y[k + 1] = position
    model = GPSystemIdentifier(target="output", output_lags=1, input_lags=1, population_size=60,
                               generations=6, function_set=("add", "sub", "mul", "tanh"),
                               random_state=seed, sampling_period=dt).fit(u[:, None], y)
    assert "u0" in model.expression_
    assert model.score(u[:, None], y) > 0.99


def test_history_says_which_loss_ranked_each_generation():
    rng = np.random.default_rng(8)
    u = steps(rng, 200)
    model = GPSystemIdentifier(speed=None, **SMALL).fit(u[:, None], first_order(u))
    assert len(model.history_) == SMALL["generations"] == model.n_generations_
    assert model.history_["fitness"].tolist() == ["one_step"] * 2 + ["multiple_shooting"] * 6


def test_same_seed_same_model_for_any_n_jobs():
    rng = np.random.default_rng(9)
    u = steps(rng, 200)
    y = first_order(u)
    settings = dict(SMALL, population_size=30, generations=4, n_runs=2, speed=None)
    serial = GPSystemIdentifier(n_jobs=1, **settings).fit(u[:, None], y)
    parallel = GPSystemIdentifier(n_jobs=2, **settings).fit(u[:, None], y)
    assert serial.expression_ == parallel.expression_
    columns = [c for c in serial.history_.columns if c != "elapsed_seconds"]
    pd.testing.assert_frame_equal(serial.history_[columns], parallel.history_[columns])


# -- the bundled actuator data -------------------------------------------------------------------


def _free_run_rms(model, record):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimulationDivergedWarning)
        simulated = model.predict(record)
    error = simulated[1:] - record["position"].to_numpy()[1:]
    return np.sqrt(np.mean(error**2)) if np.all(np.isfinite(error)) else np.inf


# Same settings and budget (population x generations) for both fitnesses: single trees as
# fitted, without the refinement by free run that would blur the difference between them.
ACTUATOR = dict(speed="derived", speed_time_constant=0.02, function_set=("add", "sub", "mul",
                "tanh"), init_depth=(2, 4), population_size=150, generations=25, horizon=10,
                switch_generation=5, output_lags=0, input_lags=0, max_terms=1,
                refine_by_free_run=False, engine="auto")
SEEDS = range(10)


def test_simulation_error_simulates_the_training_record_better_than_one_step():
    # Measured on seeds 0-9 with the compiled engine (numpy 2.3.5, numba 0.68.1, x86_64): the
    # free-run RMS on the training record was 13.7-28.3 mrad (median 19.0) with the
    # simulation-error fitness and 15.0-38.1 (median 28.2) one step ahead; the simulation-error
    # GP was better for 10 of the 10 seeds (8 of 10 with the numpy engine on numpy 2.4.6), so
    # the claim is the medians' ratio (0.68), not a per-seed win. On the validation records the
    # two fitnesses were alike at this small budget (medians 16.2 against 19.5 and 34.5
    # against 33.8 mrad, two one-step divergences); benchmarks/freerun.py measures them at a
    # larger one. engine="auto", the identifier's default: compiled where numba is installed
    # (the figures above), numpy otherwise (the 8 of 10 and medians 19.2 against 28.3 mrad
    # were measured on it, numpy 2.4.6).
    train = load_actuator_records()["train"]
    medians = {}
    for fitness in ("one_step", "multiple_shooting"):
        errors = [_free_run_rms(GPSystemIdentifier(fitness=fitness, random_state=seed,
                                                   **ACTUATOR).fit(train), train)
                  for seed in SEEDS]
        medians[fitness] = np.median(errors)
    assert medians["multiple_shooting"] < 0.85 * medians["one_step"], medians


def test_the_reported_model_has_no_pole_where_a_free_run_may_take_its_states(
        first_order_plant):
    from skgp_ehsi.gp.intervals import is_bounded

    u, y = first_order_plant(seed=1, n_steps=30)
    model = GPSystemIdentifier(speed=None, horizon=10, population_size=60, generations=6,
                               switch_generation=2, function_set=("add", "sub", "mul", "div"),
                               random_state=1).fit(u, y)
    # Regressors in the identifier's order: the output, then the input. (Without the check,
    # this seed reports a model dividing by u0, which crosses zero.)
    lows, highs = np.array([y.min(), u.min()]), np.array([y.max(), u.max()])
    assert model.feature_names_[0] == ["y", "u0"]
    assert is_bounded(model.program_, lows, highs), model.expression_
    # The output's range widened by divergence_margin ranges, where fitting lets a run go.
    reach = np.array([model.divergence_margin * np.ptp(y), 0.0])
    assert is_bounded(model.program_, lows - reach, highs + reach), model.expression_


def test_the_singularity_check_reaches_past_the_states_measured_range_only():
    from skgp_ehsi.dynamics import speed_step
    from skgp_ehsi.gp.simulation import SimulationLayout

    model = GPSystemIdentifier(divergence_margin=0.5)
    layout = SimulationLayout(n_inputs=2, output_lags=1, input_lags=1, n_derivatives=1,
                              derivative_step=speed_step)
    names = ["y", "y_speed", "u0", "u1", "y_lag1", "u0_lag1", "u1_lag1"]
    assert layout.n_features == len(names)
    margins = dict(zip(names, model._box_margins(layout), strict=True))
    assert margins == {"y": 0.5, "y_speed": 0.5, "u0": 0.0, "u1": 0.0, "y_lag1": 0.5,
                       "u0_lag1": 0.0, "u1_lag1": 0.0}
    assert GPSystemIdentifier(singularity_check=False)._box_margins(layout) == ()


# -- inputs that would leak the output, records that contradict the model ----------------------


@pytest.mark.parametrize("inputs", [["command", "position"], ["speed"]])
def test_the_output_or_its_speed_among_the_inputs_is_refused(inputs):
    record = load_actuator_records()["train"].iloc[:200]
    with pytest.raises(ValueError, match=r"include the output or speed column\(s\)"):
        GPSystemIdentifier(inputs=inputs, **SMALL).fit(record)


def test_a_misspelt_time_column_is_refused():
    record = load_actuator_records()["train"].iloc[:200]
    with pytest.raises(ValueError, match="time_column 'tme' is not a column of record 0"):
        GPSystemIdentifier(time_column="tme", **SMALL).fit(record)


def test_predict_refuses_a_record_sampled_at_another_rate():
    records = load_actuator_records()
    model = GPSystemIdentifier(speed_time_constant=0.02, **SMALL).fit(records["train"].iloc[:300])
    slower = records["validation_1"].iloc[:300].assign(
        time=lambda frame: frame["time"] * 2)
    with pytest.raises(ValueError, match=re.escape("sampled every 0.02 s, but the model was "
                                                   "fitted at 0.01 s")):
        model.predict(slower)
    with pytest.raises(ValueError, match=re.escape("sampled every 0.02 s")):
        model.score(slower)


def test_a_sampling_period_that_contradicts_the_time_stamps_is_refused():
    record = load_actuator_records()["train"].iloc[:200]
    with pytest.raises(ValueError, match=re.escape("sampling_period=0.02 contradicts the "
                                                   "records' time stamps, 0.01 s apart")):
        GPSystemIdentifier(sampling_period=0.02, **SMALL).fit(record)


# -- continuous-time models (target="derivative") -----------------------------------------------


def continuous_first_order(u, dt=0.05, a=-2.0, b=3.0):
    """Samples of ``dy/dt = a y + b tanh(2 u)`` with ``u`` held over each period (exact)."""
    phi = np.exp(a * dt)
    y = np.zeros(u.size)
    for k in range(u.size - 1):
        y[k + 1] = phi * y[k] + (phi - 1.0) / a * b * np.tanh(2.0 * u[k])
    return y


def test_a_continuous_time_model_identifies_a_first_order_plant():
    rng = np.random.default_rng(0)
    u, u_val = steps(rng, 400, width=20), steps(rng, 400, width=20)
    y, y_val = continuous_first_order(u), continuous_first_order(u_val)
    settings = SMALL | {"generations": 10, "population_size": 100}
    errors, rest_points = [], []
    for seed in range(3):
        model = GPSystemIdentifier(target="derivative", speed=None, sampling_period=0.05,
                                   **(settings | {"random_state": seed})).fit(u[:, None], y)
        prediction = model.predict(u_val[:, None], initial_output=y_val[:1])
        errors.append(np.sqrt(np.mean((prediction - y_val) ** 2)) / y_val.std())
        # The model is dy/dt = f: at rest under u = 0.3 the plant holds 1.5 tanh(0.6).
        (equilibrium,) = model.equilibria(0.3)
        rest_points.append(equilibrium)
    # Measured on seeds 0-2 (numpy 2.3.5, numba 0.68.1): 0.18-0.26 % of the output's spread,
    # the equilibria within 0.0005 of the plant's 0.8054.
    assert max(errors) < 0.02, errors
    np.testing.assert_allclose(rest_points, 1.5 * np.tanh(0.6), atol=0.005)


def test_the_state_update_of_a_continuous_time_model_steps_as_its_free_run(
        stepped_and_free_run):
    # The state holds the output and its speed, the model's own integral of f; one
    # state_update is one Runge-Kutta period, as in predict. Whatever model 3 generations
    # find, the two must step alike.
    rng = np.random.default_rng(0)
    u = steps(rng, 300)
    settings = SMALL | {"generations": 3, "output_lags": 1, "input_lags": 1,
                        "sampling_period": 0.02}
    model = GPSystemIdentifier(target="derivative", speed="derived", **settings).fit(
        u[:, None], mass_spring_damper(u))
    start = model.linearize(0.2, y=0.05)
    assert start.state_names == ["y", "y_speed", "y_lag1", "u0_lag1"]
    command = np.r_[np.full(5, 0.2), np.linspace(0.2, 0.9, 60)]
    stepped, free_run = stepped_and_free_run(model, start, command)
    np.testing.assert_allclose(stepped, free_run, rtol=1e-12, atol=1e-14)


def mass_spring_damper(u, dt=0.02):
    """Samples of ``y'' = -25 y - 4 y' + 10 u`` from rest, ``u`` held over each period
    (the exact discretisation)."""
    from scipy.linalg import expm

    A, B = np.array([[0.0, 1.0], [-25.0, -4.0]]), np.array([[0.0], [10.0]])
    transition = expm(np.block([[A, B], [np.zeros((1, 3))]]) * dt)
    state, y = np.zeros(2), np.empty(u.size)
    for k in range(u.size):
        y[k] = state[0]
        state = transition[:2, :2] @ state + transition[:2, 2] * u[k]
    return y


# The eigenvalues of expm(0.02 * [[0, 1], [-25, -4]]): exp(0.02 (-2 +- sqrt(21) j)).
EXPECTED_POLES = np.exp(0.02 * (-2.0 + np.array([-1.0, 1.0]) * np.sqrt(21.0) * 1j))


def test_a_continuous_time_model_with_a_speed_recovers_a_mass_spring_damper():
    # The speed is the model's own state, the integral of f = y'', and every period is
    # integrated by Runge-Kutta: the law itself is in the search space, so the free run is
    # almost exact, where a discrete increment model of the same budget is not.
    rng = np.random.default_rng(0)
    u, u_val = steps(rng, 500), steps(rng, 500)
    y, y_val = mass_spring_damper(u), mass_spring_damper(u_val)
    settings = SMALL | {"generations": 10, "population_size": 100, "sampling_period": 0.02}
    errors = {"derivative": [], "increment": []}
    for target, seed in [(target, seed) for target in errors for seed in range(3)]:
        model = GPSystemIdentifier(target=target, speed="derived",
                                   **(settings | {"random_state": seed})).fit(u[:, None], y)
        prediction = model.predict(u_val[:, None], initial_output=y_val[:1])
        errors[target].append(np.sqrt(np.mean((prediction - y_val) ** 2)) / y_val.std())
        if target == "derivative":
            # At rest under u = 0.3: 25 y = 10 u; the Runge-Kutta step's poles are those of
            # exp(0.02 J), J = [[0, 1], [-25, -4]], to fourth order, and the static gain 0.4.
            np.testing.assert_allclose(model.equilibria(0.3), [0.12], atol=1e-4)
            linear = model.linearize(0.3)
            assert linear.is_equilibrium and linear.is_stable
            np.testing.assert_allclose(np.sort_complex(linear.poles), EXPECTED_POLES,
                                       atol=1e-6)
            assert linear.static_gain[0] == pytest.approx(0.4, abs=1e-6)
    # Measured on seeds 0-2 (numpy 2.3.5, numba 0.68.1): derivative 3.7e-7 to 4.9e-7 of the
    # output's spread (the law, -25 y - 4 y' + 10 u, up to 1e-5 terms); increment 1.9-2.3 %.
    # The poles were 3.2e-8 to 4.5e-8 from exp(0.02 J) (the Runge-Kutta step's own error is
    # about (0.02 |lambda|)^5 / 120 = 8e-8), the static gain 4e-9 to 1e-8 from 0.4.
    assert max(errors["derivative"]) < 1e-4, errors
    assert max(errors["derivative"]) < min(errors["increment"]) / 100, errors


@pytest.mark.needs_numba
def test_constants_are_fitted_on_the_numpy_tape_on_either_engine(constant_fit_engines):
    u = np.random.default_rng(0).uniform(-1, 1, (80, 1))
    y = np.convolve(u[:, 0], [0.0, 0.5, 0.3])[:80]
    GPSystemIdentifier(population_size=30, generations=3, engine="compiled", random_state=0,
                       n_jobs=1).fit(u, y)
    assert constant_fit_engines == {"numpy"}

