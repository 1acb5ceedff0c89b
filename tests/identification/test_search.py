"""The identifier's search: the structure, evolution in it, the model kept (the input-lag
structures of ``product_check`` here; evolution and the candidates in test_identifier.py and
test_selection.py)."""

import numpy as np
import pytest

from skgp_ehsi import GPSystemIdentifier

SMALL = dict(population_size=60, generations=4, horizon=20, switch_generation=2,
             function_set=("add", "sub", "mul", "tanh"), random_state=0)


def product_plant(n=600, seed=0):
    """``y[k+1] = 0.6 y[k] + 0.3 u[k] + u[k-2] u[k-3]``: input lags that act in a product."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, n)
    y = np.zeros(n)
    for k in range(3, n - 1):
        y[k + 1] = 0.6 * y[k] + 0.3 * u[k] + u[k - 2] * u[k - 3]
    return u, y + 0.01 * rng.standard_normal(n)


@pytest.fixture(scope="module")
def two_structures():
    u, y = product_plant()
    settings = dict(SMALL, output_lags="auto", input_lags="auto", speed=None,
                    product_check=True)
    return u, y, {rule: GPSystemIdentifier(**settings, selection_rule=rule).fit(u[:, None], y)
                  for rule in ("one_standard_error", "lowest_error")}


def test_both_input_lag_structures_are_evolved_and_the_chosen_one_is_reported(two_structures):
    _, _, models = two_structures
    for rule, model in models.items():
        table = model.structures_
        assert len(table) == 2 and table["input_lags"].iloc[1] == 3, rule
        assert table["input_lags"].iloc[0] < 3
        assert table["blocked_cv_rms"].notna().all() and table["chosen"].sum() == 1
        chosen = table[table["chosen"]].iloc[0]
        assert model.input_lags_ == chosen["input_lags"]
        assert model.max_lag_ == max(model.output_lags_, model.input_lags_)
        assert len(model.feature_names_[0]) == chosen["n_regressors"]
    lowest = models["lowest_error"].structures_
    assert lowest["chosen"].idxmax() == lowest["blocked_cv_rms"].idxmin()


def test_the_reported_structure_is_the_one_that_predicts(two_structures):
    u, y, models = two_structures
    model = models["one_standard_error"]
    refit = GPSystemIdentifier(**model.get_params()).set_params(input_lags=model.input_lags_)
    refit.fit(u[:, None], y)
    # One structure when the lags are given; the same seed evolves the same model in it.
    assert len(refit.structures_) == 1 and refit.structures_["blocked_cv_rms"].isna().all()
    assert refit.expression_ == model.expression_
    np.testing.assert_array_equal(refit.predict(u[:, None]), model.predict(u[:, None]))


def test_without_the_product_check_one_structure_is_evolved(two_structures):
    u, y, models = two_structures
    model = GPSystemIdentifier(**models["lowest_error"].get_params())
    model.set_params(product_check=False).fit(u[:, None], y)
    assert len(model.structures_) == 1 and model.structures_["chosen"].all()
    assert model.input_lags_ == models["lowest_error"].structures_["input_lags"].iloc[0]


def test_the_search_and_the_linear_models_mixins_share_no_name():
    # Either would shadow the other's method in GPSystemIdentifier (it happened: a _search).
    from skgp_ehsi._identification.linear import LinearModelsMixin
    from skgp_ehsi._identification.search import SearchMixin

    def names(cls):
        return {name for name in vars(cls) if not name.startswith("__")}

    assert not names(SearchMixin) & names(LinearModelsMixin)
