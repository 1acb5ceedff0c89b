"""The one GP parameter table agrees with every place that repeats it."""

import inspect
import re

from numpydoc.docscrape import ClassDoc

from skgp_ehsi import GPRegressor, GPSystemIdentifier
from skgp_ehsi._common.params import (
    GP_PARAMETERS,
    IDENTIFIER_DEFAULTS,
    IDENTIFIER_EXCLUDED,
    build_config,
)

#: Parameters the estimators handle themselves instead of passing them to the engine's config.
HANDLED_BY_THE_ESTIMATOR = {"n_runs", "seed_programs", "model_selection", "n_jobs",
                            "random_state", "verbose", "warm_start"}


def _defaults(estimator) -> dict:
    signature = inspect.signature(estimator.__init__)
    return {name: p.default for name, p in signature.parameters.items() if name != "self"}


def test_the_regressors_signature_is_the_table():
    assert _defaults(GPRegressor) == {name: p.default for name, p in GP_PARAMETERS.items()}
    assert GPRegressor._parameter_constraints == {
        name: p.constraints for name, p in GP_PARAMETERS.items()}


def test_the_identifiers_shared_part_is_the_table_with_its_stated_departures():
    defaults = _defaults(GPSystemIdentifier)
    shared = {name: p.default for name, p in GP_PARAMETERS.items()
              if name not in IDENTIFIER_EXCLUDED} | IDENTIFIER_DEFAULTS
    assert {name: defaults[name] for name in shared if name in defaults} == shared
    assert not IDENTIFIER_EXCLUDED & set(defaults)
    for name in shared:
        assert GPSystemIdentifier._parameter_constraints[name] == GP_PARAMETERS[name].constraints


def test_the_regressors_docstring_states_every_default_of_the_table():
    documented = {p.name: p.type for p in ClassDoc(GPRegressor)["Parameters"]}
    assert set(documented) == set(GP_PARAMETERS)
    for name, parameter in GP_PARAMETERS.items():
        stated = re.search(r"default=(.+)$", documented[name])
        assert stated, (name, documented[name])
        default = parameter.default
        text = stated.group(1).replace('"', "'")  # the docstrings quote with "
        if isinstance(default, tuple) and all(isinstance(v, str) for v in default):
            assert text.startswith("("), (name, text)  # the function names, written out
        else:
            assert text == repr(default), (name, text, default)


def test_the_identifiers_docstring_names_the_shared_parameters_and_departures():
    text = GPSystemIdentifier.__doc__
    block = text[text.index("population_size, generations"):text.index("The GP settings")]
    listed = {name.strip() for name in block.replace("\\", "").split(",")}
    assert listed == set(GP_PARAMETERS) - IDENTIFIER_EXCLUDED
    for name, value in IDENTIFIER_DEFAULTS.items():
        assert f"``{name}={value!r}``".replace("'", '"') in text, name


class _Recorder(dict):
    def __init__(self, values):
        super().__init__(values)
        self.read = set()

    def __getitem__(self, key):
        self.read.add(key)
        return super().__getitem__(key)


def test_every_other_parameter_reaches_the_engine():
    params = _Recorder(GPRegressor().get_params())
    build_config(params, 3)
    assert params.read == set(GP_PARAMETERS) - HANDLED_BY_THE_ESTIMATOR

