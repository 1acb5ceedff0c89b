"""A tiny main job shared by the tests of what the experiment's modules make of its result."""

import pytest

from skgp_ehsi import GPRegressor
from skgp_ehsi.datasets import load_actuator_records
from skgp_ehsi.dynamics import DynamicFeatures
from skgp_ehsi.experiment import MAIN_JOB_SETTINGS, run_experiment

# The bundled data's speed filter, which the free runs re-apply.
_FEATURES = DynamicFeatures(speed_time_constant=0.02)


@pytest.fixture(scope="session")
def tiny_records():
    """400 samples of each bundled record, the training record in the middle."""
    records = load_actuator_records()
    return {name: records[name].iloc[:400] for name in ("validation_1", "train", "validation_2")}


@pytest.fixture(scope="session")
def tiny_experiment(tiny_records):
    """run_experiment with a search of 20 programs over 2 generations and two GP models
    (about 2 s); treat it as read-only."""
    gp = GPRegressor(**{**MAIN_JOB_SETTINGS, "population_size": 20, "generations": 2,
                        "n_runs": 1, "random_state": 0, "n_jobs": 1})
    return run_experiment(tiny_records, gp, features=_FEATURES, n_models=2,
                          max_candidates=2, refine_max_nfev=3)
