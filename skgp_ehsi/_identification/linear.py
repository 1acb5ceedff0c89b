"""The control engineer's bridge of GPSystemIdentifier: equilibria, linearisation, one step,
and the model's answer to the steps of a measured record.

A mixin so that the estimator's module keeps to fitting and free run; it reads only what
``fit`` learned (``programs_``, ``feature_names_``, ``sampling_period_``, the layout and the
predict band).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from sklearn.utils.validation import check_is_fitted

from ..dynamics._stepping import BOUND_FACTOR
from ..dynamics.linearization import (
    Linearization,
    equilibria,
    linearize,
    operating_point,
    state_and_input_names,
    state_update,
)
from ..dynamics.steps import find_steps
from ..export._c_step import c_step_source
from .records import read_records

__all__ = ["LinearModelsMixin"]


class LinearModelsMixin:
    """Operating points and linear models of a fitted :class:`GPSystemIdentifier`."""

    def equilibria(self, u, output=0, search=None) -> np.ndarray:
        """Outputs at which the constant input(s) ``u`` hold output ``output``'s model at rest.

        Parameters
        ----------
        u : float or array-like of shape (n_inputs,)
        output : int, default=0
        search : (float, float) or None, default=None
            The output range searched; None: twice the largest training output magnitude
            (at least 1) on each side of 0.

        Returns
        -------
        outputs : ndarray
            Sorted; see :func:`skgp_ehsi.dynamics.linearization.equilibria`.
        """
        check_is_fitted(self)
        return equilibria(self.programs_[output], self._layout(), self._operating_input(u),
                          self._search(search))

    def linearize(self, u, y=None, output=0, search=None) -> Linearization:
        """The discrete-time state space of output ``output``'s model at rest (of its
        Runge-Kutta step over one sampling period, for ``target="derivative"``).

        Parameters
        ----------
        u : float or array-like of shape (n_inputs,)
            The constant input(s) of the operating point.
        y : float or None, default=None
            The output at the operating point (every lag equal to it, derivatives 0); None:
            the stable equilibrium under ``u`` (a ValueError lists the equilibria when there
            is none or more than one in ``search``).
        output : int, default=0
        search : (float, float) or None, default=None
            As in :meth:`equilibria`.

        Returns
        -------
        Linearization
            ``A, B, C, D``, ``poles``, ``static_gain``, ``pole_table()``, ``to_dlti()``,
            ``to_control()``; see :mod:`skgp_ehsi.dynamics.linearization`.
        """
        check_is_fitted(self)
        program, layout, u = self.programs_[output], self._layout(), self._operating_input(u)
        names = self.feature_names_[output]
        if y is None:
            y = operating_point(program, layout, u, names, self._search(search))
        return linearize(program, layout, u, float(y), names)

    def state_update(self, state, u, output=0) -> np.ndarray:
        """One step of output ``output``'s model: the next state from ``state`` and input(s)
        ``u``, on the state of :meth:`linearize` (``Linearization.state_names``; its
        ``state`` is a start). Closes a loop around the equation, one sample at a time; see
        :func:`skgp_ehsi.dynamics.linearization.state_update`."""
        check_is_fitted(self)
        layout = self._layout()
        state = np.asarray(state, dtype=float).ravel()
        n_states = 1 + layout.n_derivatives + layout.output_lags + (
            layout.n_inputs * layout.input_lags)
        if state.size != n_states:
            raise ValueError(f"state must hold the model's {n_states} states, got "
                             f"{state.size}.")
        return state_update(self.programs_[output], layout, state, self._operating_input(u))

    def to_control(self, output=0):
        """The whole equation of output ``output`` as a python-control ``NonlinearIOSystem``
        (discrete, the sampling period), on the state of :meth:`linearize` (the optional
        ``control`` extra)."""
        check_is_fitted(self)
        try:
            import control
        except ImportError as error:
            from .._extras import install_hint

            raise ImportError(f"to_control needs python-control: {install_hint('control')}"
                              ) from error
        program, layout = self.programs_[output], self._layout()
        states, inputs = state_and_input_names(layout, self.feature_names_[output])
        return control.nlsys(
            lambda t, x, u, params: state_update(program, layout, x, u),
            lambda t, x, u, params: x[:1], dt=self.sampling_period_,
            states=states, inputs=inputs, outputs=["y"])

    def to_c_step(self, function_name="skgp_step", *, output=0, static=False) -> str:
        """The whole model of output ``output`` as one C99 step function, for a controller or
        a hardware-in-the-loop rig.

        ``void <function_name>(const double *state, const double *u, double *next)`` computes
        the next state from the state and the current input(s), as :meth:`state_update`
        does: the regressors are read from the state and the inputs, the one-step model ``f``
        (the equation of ``expressions_``) gives the output's increment, the next output or,
        with ``target="derivative"``, the time derivative of its highest state integrated by
        one Runge-Kutta step; the derivative states follow by the speed filter of the training
        records and the lags shift by one sample. The output is ``state[0]``;
        ``<FUNCTION_NAME>_N_STATES`` and ``_N_INPUTS`` give the sizes, and the header comment
        names every state (``Linearization.state_names``). ``next`` must not overlap
        ``state``.

        As for :func:`skgp_ehsi.export.to_c`: ``<math.h>`` only (link with ``-lm``), 64-bit
        ``double``, the engine's protected operators, and no ``-ffast-math``. Built with
        ``-ffp-contract=off`` (no fused multiply-adds), its sums, products and quotients are
        :meth:`state_update`'s to the bit; ``tanh``, ``exp``, ``log``, ``sin`` and ``cos`` come
        from the target's ``libm``. Unlike :meth:`predict` it does not stop a run that leaves
        the range of the training data: a controller should check the output it reads.

        Parameters
        ----------
        function_name : str, default="skgp_step"
            Name of the C function, a C identifier; the one-step model is
            ``<function_name>_f(const double *x)`` of the regressors.
        output : int, default=0
        static : bool, default=False
            Declare the step ``static inline`` so that the code can live in a header.

        Returns
        -------
        source : str

        Examples
        --------
        >>> import numpy as np
        >>> from skgp_ehsi import GPSystemIdentifier
        >>> u = np.random.default_rng(0).uniform(-1, 1, (80, 1))
        >>> y = np.convolve(u[:, 0], [0.0, 0.5, 0.3])[:80]
        >>> model = GPSystemIdentifier(population_size=30, generations=3, random_state=0,
        ...                            n_jobs=1).fit(u, y)
        >>> source = model.to_c_step("plant_step")
        >>> "void plant_step(const double *state, const double *u, double *next)" in source
        True
        """
        check_is_fitted(self)
        if not 0 <= output < len(self.programs_):
            raise ValueError(f"output must be in [0, {len(self.programs_)}), got {output!r}.")
        return c_step_source(self.programs_[output], self._layout(),
                             self.feature_names_[output], self.expressions_[output],
                             function_name, static)

    def step_responses(self, X, y=None, *, input=0, output=0, min_size=0.1,
                       min_hold=10) -> pd.DataFrame:
        """The model against a measured record around each step of one of its inputs.

        Every step of input ``input`` (:func:`skgp_ehsi.dynamics.steps.find_steps`: a jump of
        at least ``min_size`` of the input's range, held ``min_hold`` samples before and
        after) gets a free run of its own, fed the measured inputs, from ``min_hold``
        samples before the step (at least ``max_lag_ + 1``, the measured outputs there its
        initial state) to the end of its hold. Steps too close to the record's start for
        that initial state are left out.

        Parameters
        ----------
        X : array-like, DataFrame record or list of records
            As in :meth:`score`.
        y : array-like, list or None
            Measured outputs, as in :meth:`score`.
        input, output : int, default=0
        min_size : float, default=0.1
        min_hold : int, default=10

        Returns
        -------
        responses : DataFrame
            One row per sample of each step's window: ``record``, ``step`` (numbered from
            0 over all records), ``size`` (the input's jump), ``sample`` (index in the
            record), ``time`` (from the step, in units of the sampling period's),
            ``input``, ``measured``, ``simulated`` (NaN after a divergence).
        """
        check_is_fitted(self)
        for name, value, limit in (("input", input, self.n_features_in_),
                                   ("output", output, self.n_outputs_)):
            if int(value) != value or not 0 <= value < limit:
                raise ValueError(f"{name} must be an index below {limit}, got {value!r}.")
        records = read_records(self, X, y, reset=False, record_mode=self._record_mode,
                               need_outputs=True)
        frames, number = [], 0
        for r, (u, measured) in enumerate(zip(records.inputs, records.outputs, strict=True)):
            speed = records.speeds[r] if records.speeds is not None else None
            for step in find_steps(u[:, input], min_size=min_size, min_hold=min_hold):
                start = step.index - max(min_hold, self.max_lag_ + 1)
                if start < 0:
                    continue
                window = slice(start, step.index + step.hold)
                simulated = self._simulate(u[window], measured[window],
                                           None if speed is None else speed[window])
                samples = np.arange(window.start, window.stop)
                frames.append(pd.DataFrame({
                    "record": r, "step": number, "size": step.size, "sample": samples,
                    "time": (samples - step.index) * self.sampling_period_,
                    "input": u[window, input], "measured": measured[window, output],
                    "simulated": simulated[:, output]}))
                number += 1
        columns = ["record", "step", "size", "sample", "time", "input", "measured",
                   "simulated"]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
            columns=columns)

    def _operating_input(self, u) -> np.ndarray:
        u = np.asarray(u, dtype=float).ravel()
        if u.size != self.n_features_in_ or not np.all(np.isfinite(u)):
            raise ValueError(f"u must be {self.n_features_in_} finite input value(s), got "
                             f"{u.tolist()}.")
        return u

    def _search(self, search) -> tuple[float, float]:
        if search is None:
            scale = max(self._band[1] / BOUND_FACTOR, 1.0)  # the documented floor of 1
            return (-2.0 * scale, 2.0 * scale)
        low, high = (float(v) for v in search)
        if not (np.isfinite(low) and np.isfinite(high) and low < high):
            raise ValueError(f"search must be (low, high) with low < high, got {search!r}.")
        return low, high
