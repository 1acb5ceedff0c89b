"""Take a fitted model elsewhere: sympy, LaTeX, a NumPy callable, or C for a controller.

Every exporter accepts a fitted :class:`~skgp_ehsi.GPRegressor` (its ``program_``, linear
scaling included), a :class:`~skgp_ehsi.gp.program.Program`, or infix text.

- :func:`to_sympy`, :func:`to_latex`: the equation, simplified, for reading and for papers
  (needs the ``sympy`` extra: ``pip install "skgp_ehsi[sympy]"``).
- :func:`to_numpy_function`: a callable that predicts exactly as ``predict`` does.
- :func:`to_c`: a self-contained C99 function with the engine's protected operators.

A fitted ``GPSystemIdentifier``'s whole model, ``next = F(state, u)`` with the speed filter and
the lags, is one C99 function by its method ``to_c_step``.
"""

from ._c import to_c
from ._numpy import NumpyModel, to_numpy_function
from ._sympy import to_latex, to_sympy

__all__ = ["NumpyModel", "to_c", "to_latex", "to_numpy_function", "to_sympy"]
