"""scikit-learn's own estimator checks, on every estimator the package exports.

One list of configurations, one reason table: the checks that a time-series estimator fails by
design (its rows are not exchangeable) are expected failures with their reason, strictly, so a
check that starts passing is noticed.
"""

import warnings

from sklearn.exceptions import DataDimensionalityWarning
from sklearn.utils.estimator_checks import parametrize_with_checks

from skgp_ehsi import GPRegressor, GPSystemIdentifier
from skgp_ehsi.dynamics import DynamicFeatures, SimulationDivergedWarning

DT, TAU = 0.01, 0.03
# The checks feed random arrays of 1 to 10 columns: DynamicFeatures reads command and position
# from columns 0 and 1 and is given the sampling period, so that no column is a time stamp.
# (speed="measured" needs a third column, which the checks' 2-column data lacks; it is tested
# on records in tests/dynamics/test_features.py.)
ARRAY = {"time_column": None, "command_column": 0, "position_column": 1}
ESTIMATORS = [
    GPRegressor(population_size=50, generations=15, random_state=0),
    GPSystemIdentifier(population_size=20, generations=3, horizon=10, switch_generation=1,
                       random_state=0),
    GPSystemIdentifier(population_size=20, generations=3, fitness="one_step",
                       output_lags=1, input_lags=1, random_state=0),
    DynamicFeatures(**ARRAY, speed=None),
    DynamicFeatures(**ARRAY, speed=None, position_lags=2, command_lags=1),
    DynamicFeatures(**ARRAY, speed="derived", sampling_period=DT, speed_time_constant=TAU),
]
ORDER_REASON = (
    "rows are a time series: lagged values, the recursive speed filter and (in a free-run "
    "prediction) the output fed back depend on the previous rows, so reordering or "
    "subsetting the rows changes the results by design"
)


def _is_time_series(estimator) -> bool:
    if isinstance(estimator, GPSystemIdentifier):
        return True
    if isinstance(estimator, DynamicFeatures):
        return bool(estimator.position_lags or estimator.command_lags
                    or estimator.speed == "derived")
    return False


def expected_failed_checks(estimator):
    if not _is_time_series(estimator):
        return {}
    return {"check_methods_sample_order_invariance": ORDER_REASON,
            "check_methods_subset_invariance": ORDER_REASON}


@parametrize_with_checks(ESTIMATORS, expected_failed_checks=expected_failed_checks,
                         xfail_strict=True)
def test_sklearn_compatible(estimator, check):
    with warnings.catch_warnings():
        # The checks feed i.i.d. random rows; a free run on them may leave the bound.
        warnings.simplefilter("ignore", SimulationDivergedWarning)
        # Their records are a few rows of many inputs: fewer rows than the linear model has
        # weights, which the identifier says and the checks mean.
        warnings.simplefilter("ignore", DataDimensionalityWarning)
        check(estimator)
