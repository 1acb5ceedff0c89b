"""The whole identified model as C: one step ``x[k+1] = F(x[k], u[k])``, for a controller.

:func:`~skgp_ehsi.export.to_c` gives an identifier's one-step function ``f`` of its regressors;
a model to simulate or to close a loop around also needs what turns ``f`` into the next state:
the increment (or the Runge-Kutta step of a continuous-time model), the speed filter and the
shift of the lags. :func:`c_step_source` writes all of it, for
:meth:`skgp_ehsi.GPSystemIdentifier.to_c_step`, on the state of ``linearize`` and
``state_update``, with the same operations in the same order as ``state_update``.
"""

from __future__ import annotations

from collections.abc import Sequence

from .._version import __version__
from ..dynamics.derivative import speed_step
from ..dynamics.linearization import state_layout
from ..gp.program import Program
from ..gp.simulation import SimulationLayout
from ._c import _C_IDENTIFIER, _C_KEYWORDS, _body, _c_literal, _comment, preamble

__all__ = ["c_step_source"]


def _derivative_lines(layout: SimulationLayout, dt: str) -> list[str]:
    """A discrete model's derivative states after the output's step (``speed_step``'s
    recursion, the training filter): the speed from the output, the acceleration from the
    speed."""
    alpha = _c_literal(layout.alpha)
    lines = []
    for d in range(1, 1 + layout.n_derivatives):
        old, new = f"state[{d - 1}]", f"next[{d - 1}]"
        lines.append(f"next[{d}] = {alpha} * state[{d}] + (1.0 - {alpha}) * "
                     f"(({new} - {old}) / {dt});")
    return lines


def _runge_kutta_lines(n_states: int, function: str, dt: str) -> list[str]:
    """One classical Runge-Kutta step of ``(y, y', ..., y^(n))``, the model giving
    ``y^(n+1)``, as :func:`skgp_ehsi.gp.simulation.runge_kutta_step` takes it."""
    n = n_states
    lines = [f"double skgp_k[4][{n}], skgp_at[{n}];", "int s, i;",
             f"for (i = 0; i < {n}; ++i) skgp_at[i] = state[i];",
             "for (s = 0; s < 4; ++s) {",
             f"    for (i = 0; i < {n}; ++i) x[i] = skgp_at[i];",
             f"    for (i = 0; i + 1 < {n}; ++i) skgp_k[s][i] = skgp_at[i + 1];",
             f"    skgp_k[s][{n - 1}] = {function}(x);",
             "    if (s < 3) {",
             f"        const double skgp_h = s < 2 ? 0.5 * {dt} : {dt};",
             f"        for (i = 0; i < {n}; ++i) skgp_at[i] = state[i] + skgp_h * skgp_k[s][i];",
             "    }",
             "}",
             f"for (i = 0; i < {n}; ++i) {{",
             f"    next[i] = state[i] + ({dt} / 6.0) * (skgp_k[0][i] + 2.0 * skgp_k[1][i]"
             " + 2.0 * skgp_k[2][i] + skgp_k[3][i]);",
             "}"]
    return lines


def _lag_lines(layout: SimulationLayout) -> list[str]:
    """The lags move one sample on: the newest takes the current output or input."""
    lines = []
    first = 1 + layout.n_derivatives
    for k in range(layout.output_lags - 1, 0, -1):
        lines.append(f"next[{first + k}] = state[{first + k - 1}];")
    if layout.output_lags:
        lines.append(f"next[{first}] = state[0];")
    first += layout.output_lags
    for e in range(layout.n_inputs):
        start = first + e * layout.input_lags
        for k in range(layout.input_lags - 1, 0, -1):
            lines.append(f"next[{start + k}] = state[{start + k - 1}];")
        if layout.input_lags:
            lines.append(f"next[{start}] = u[{e}];")
    return lines


def c_step_source(program: Program, layout: SimulationLayout, regressor_names: Sequence[str],
                  expression: str, function_name: str = "skgp_step",
                  static: bool = False) -> str:
    """C99 source of one step of the model ``program`` stepped on ``layout``: the code of
    :meth:`skgp_ehsi.GPSystemIdentifier.to_c_step`, which documents it.

    ``regressor_names`` are the layout's regressors in row order, ``expression`` the
    equation the header comment quotes.
    """
    if not isinstance(function_name, str) or not _C_IDENTIFIER.match(function_name) or (
            function_name in _C_KEYWORDS):
        raise ValueError(f"function_name must be a C identifier, got {function_name!r}.")
    names = [str(n) for n in regressor_names]
    if layout.n_derivatives and layout.derivative_step is not speed_step and (
            not layout.continuous):
        raise ValueError("to_c_step writes the speed filter of skgp_ehsi.dynamics.speed_step; "
                         "this model's derivative states follow another rule.")
    state_rows, input_rows = state_layout(layout)
    n_states, n_inputs = len(state_rows), len(input_rows)
    f_name = f"{function_name}_f"
    statements, result = _body(program, [f"x[{j}]" for j in range(layout.n_features)])
    dt = _c_literal(layout.sampling_period)
    if layout.continuous:
        meaning = (f"d^{1 + layout.n_derivatives}y/dt^{1 + layout.n_derivatives}, integrated by "
                   "one classical Runge-Kutta step of the output and its derivatives "
                   "(inputs and lags held)")
        update = _runge_kutta_lines(1 + layout.n_derivatives, f_name, dt)
    else:
        meaning = ("the increment y[k+1] - y[k]" if layout.increment else "the next output")
        update = [f"const double skgp_f = {f_name}(x);",
                  "next[0] = state[0] + skgp_f;" if layout.increment else "next[0] = skgp_f;",
                  *_derivative_lines(layout, dt)]
    macro = function_name.upper()
    storage = "static inline " if static else ""
    header = _comment([
        f"{function_name}: generated by skgp_ehsi {__version__} with "
        "skgp_ehsi.export.to_c_step.",
        "",
        "One step of the identified model, next = F(state, u); the output is state[0].",
        f"f = {expression}",
        f"f is {meaning}; sampling period {layout.sampling_period!r} s"
        + (f", speed filter coefficient {layout.alpha!r}." if layout.n_derivatives
           and not layout.continuous else "."),
        "State, in order:",
        *(f"state[{i}]  {names[r]}" for i, r in enumerate(state_rows)),
        "Inputs, in order:",
        *(f"u[{j}]  {names[r]}" for j, r in enumerate(input_rows)),
        "Double precision throughout; build with -ffp-contract=off, never -ffast-math.",
    ])
    regressors = ([f"x[{r}] = state[{i}];" for i, r in enumerate(state_rows)]
                  + [f"x[{r}] = u[{j}];" for j, r in enumerate(input_rows)])
    lines = [
        *header,
        *preamble(function_name),
        f"#define {macro}_N_STATES {n_states}",
        f"#define {macro}_N_INPUTS {n_inputs}",
        "",
        f"/* The one-step model f of the {layout.n_features} regressors. */",
        f"static inline double {f_name}(const double *x)",
        "{",
        *(["    (void)x;"] if not program.features_used() else []),
        *(f"    {s}" for s in statements),
        f"    return {result};",
        "}",
        "",
        f"{storage}void {function_name}(const double *state, const double *u, double *next)",
        "{",
        f"    double x[{layout.n_features}];",
        *(["    (void)u;"] if not n_inputs else []),
        *(f"    {line}" for line in (*regressors, *update, *_lag_lines(layout))),
        "}",
    ]
    return "\n".join(lines) + "\n"
