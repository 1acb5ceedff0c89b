"""The search of GPSystemIdentifier: the structure, evolution in it, and the reported model.

A mixin so that the estimator's module keeps to its parameters, ``fit``'s input checks and
free run. It reads the estimator's parameters and the attributes ``fit`` has set before it
(``n_outputs_``, ``sampling_period_``, the record mode), and sets the learned attributes:
``speed_``, the lags, ``max_lag_``, ``orders_``, ``structures_``, the programs, expressions,
histories, regressor names and candidate tables, and the run's ``best_error_``,
``n_generations_`` and ``stop_reason_``.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from functools import partial

import numpy as np
import pandas as pd
from sklearn.exceptions import DataDimensionalityWarning
from sklearn.utils import check_random_state

from .._common.params import build_config, parse_seed_programs, resolved_engine
from .._common.progress import progress_reporter
from .._common.results import (
    EXPRESSION_PRECISION,
    history_frame,
    merged_front,
    scaled_program,
    select_from_front,
    warn_if_poles,
)
from ..dynamics._stepping import BOUND_FACTOR
from ..gp.program import Program
from ..gp.runs import best_run, run_independent
from ..gp.schedule import run_with_switch
from ..gp.simplify import simplify
from ..gp.simulation import SimulationLayout, make_simulation_data, one_step_data, output_band
from ..gp.terms import linear_program, without_rounding_intercept
from .orders import choose_structure, warn_if_few_scored
from .records import trajectory
from .selection import (
    blocked_cv_folds,
    choose_model,
    preferred_structure,
    split_tails,
    structure_score,
)

__all__ = ["SearchMixin"]


class SearchMixin:
    """Structure choice, evolution and model choice of :class:`GPSystemIdentifier`."""

    def _evolve_structures(self, records) -> None:
        """Choose the structure, evolve every output's model in it (in each of two input-lag
        structures with ``product_check``, keeping the one the selection rule prefers), and
        set the learned attributes."""
        per_speed = {speed: self._trajectories(records, speed) for speed in self._speeds()}
        self.speed_, self.output_lags_, input_options = self._orders(per_speed)
        per_output = per_speed[self.speed_]
        scale = float(np.max(np.abs(np.concatenate(records.outputs)))) or 1.0
        # predict() stops a trajectory where the dynamics module's free run does.
        self._band = (-BOUND_FACTOR * scale, BOUND_FACTOR * scale)
        # One draw for every structure: each is evolved from the same seeds.
        seeds = check_random_state(self.random_state).randint(2**31 - 1, size=self.n_outputs_)
        fits = []
        for input_lags in input_options:
            self.input_lags_ = input_lags
            fits.append(self._fit_structure(records, per_output, seeds, len(input_options) > 1))
        scored = [(score, self._layout(input_lags=lags).n_features)
                  for (score, _), lags in zip(fits, input_options, strict=True)]
        best = preferred_structure(scored, self.selection_rule) if len(fits) > 1 else 0
        self.structures_ = pd.DataFrame({
            "output_lags": self.output_lags_, "input_lags": input_options,
            "n_regressors": [size for _, size in scored],
            "blocked_cv_rms": [np.nan if score is None else score.rms for score, _ in scored],
            "chosen": [k == best for k in range(len(fits))],
        })
        for name, value in fits[best][1].items():
            setattr(self, name, value)

    def _fit_structure(self, records, per_output, seeds, compared: bool) -> tuple:
        """Evolve and choose every output's model with the lags set; returns the
        :func:`structure_score` of the chosen models (if ``compared``, else None) and the
        learned attributes, which the next structure's fit overwrites."""
        self.max_lag_ = max(self.output_lags_, self.input_lags_)
        for k, u in enumerate(records.inputs):
            if u.shape[0] < self.max_lag_ + 2:
                raise ValueError(
                    f"record {k} is too short: {self.max_lag_} lag(s) need at least "
                    f"{self.max_lag_ + 2} samples, got n_samples={u.shape[0]}."
                )
        if (self.ranking == "blocked_cv" and self.refine_by_free_run
                and self.validation_fraction is None):
            blocked_cv_folds(per_output[0], self.max_lag_)  # refuse short records before evolving
        layout = self._layout()
        all_names = self._regressor_names()
        # Constants are fitted on the numpy tape on either engine: the compiled tape is as good
        # over 60 seeds (benchmarks/constant_fit.md) but fails the suite's simulation-error
        # claim on the seeds that claim names (docs/system_identification.md).
        config = replace(build_config(self.get_params(deep=False), layout.n_features),
                         box_margins=self._box_margins(layout))
        self.programs_, self.expressions_, self.histories_, self.feature_names_ = [], [], [], []
        self.candidates_ = []
        baseline = self._baseline(config, layout)
        estimation = []
        for o, (names, trajectories) in enumerate(zip(all_names, per_output, strict=True)):
            held_out = None
            if self.validation_fraction is not None:
                trajectories, held_out = split_tails(trajectories, self.validation_fraction,
                                                     self.max_lag_)
            self._check_rows_to_fit(trajectories, layout.n_features)
            prior = parse_seed_programs(self.seed_programs, names, config.function_set,
                                        config.max_depth, config.max_size)
            states = self._evolve(config, layout, trajectories, prior, baseline, int(seeds[o]))
            self._keep(states, names, config, layout, trajectories, held_out, baseline, prior,
                       int(seeds[o]))
            estimation.append(trajectories)
        learned = {name: getattr(self, name) for name in (
            "max_lag_", "input_lags_", "programs_", "expressions_", "histories_",
            "feature_names_", "candidates_", "best_error_", "n_generations_", "stop_reason_")}
        if not compared:
            return None, learned
        return structure_score(
            self.programs_, estimation, layout, divergence_margin=self.divergence_margin,
            max_terms=config.max_terms, refine=self.refine_by_free_run, engine=config.engine,
        ), learned

    def _check_rows_to_fit(self, trajectories, n_features: int) -> None:
        """Evolution fits least-squares weights on the one-step rows: with fewer than two
        there is nothing to fit, and with fewer rows than the model linear in the
        regressors has weights not even that model is determined (said, not refused:
        scikit-learn's own checks fit such records)."""
        rows = sum(t.n_samples - self.max_lag_ - 1 for t in trajectories)
        needed = n_features + 1
        if rows >= needed:
            return
        held_out = ("" if self.validation_fraction is None else
                    f" once validation_fraction={self.validation_fraction:g} is held out")
        message = (
            f"The records leave {rows} one-step row(s) to fit{held_out}, with "
            f"{self.max_lag_} lag(s); the model linear in its {n_features} regressors has "
            f"{needed} weights, one per regressor and an intercept. Give longer records, "
            "fewer lags or inputs, or a smaller validation_fraction."
        )
        if rows < 2:
            raise ValueError(message)
        warnings.warn(message + " The data do not determine the model.",
                      DataDimensionalityWarning, stacklevel=6)

    def _speeds(self) -> list:
        """The speed options tried: both for ``"auto"`` (only the derived speed carries an
        acceleration), else the setting."""
        if self.speed != "auto":
            return [self.speed]
        return ["derived"] if self.acceleration else ["derived", None]

    def _trajectories(self, records, speed) -> list[list]:
        """Per output, the records as trajectories with the derivative states ``speed`` asks
        for."""
        n_derivatives = self._n_derivatives(speed)
        return [
            [
                trajectory(
                    u, y[:, o], None if records.speeds is None else records.speeds[r][:, o],
                    n_derivatives, self.sampling_period_, self.speed_time_constant,
                )
                for r, (u, y) in enumerate(zip(records.inputs, records.outputs, strict=True))
            ]
            for o in range(self.n_outputs_)
        ]

    def _orders(self, per_speed: dict) -> tuple:
        """The speed option and the lags, chosen from the estimation data where they are
        ``"auto"``."""
        fixed_output = None if self.output_lags == "auto" else self.output_lags
        fixed_input = None if self.input_lags == "auto" else self.input_lags
        self.orders_ = None
        if fixed_output is not None and fixed_input is not None and len(per_speed) == 1:
            return next(iter(per_speed)), fixed_output, [fixed_input]
        chosen, tables = [], []
        for o in range(self.n_outputs_):
            structures = {}
            for speed, per_output in per_speed.items():
                trajectories = per_output[o]
                if self.validation_fraction is not None:  # the held-out tails stay unseen
                    trajectories = split_tails(trajectories, self.validation_fraction, 0)[0]
                structures[speed] = (partial(self._layout, speed=speed), trajectories)
            # Every speed option holds the same outputs, so any of them gives the band.
            band = output_band(trajectories, self.divergence_margin)
            speed, p, q, table = choose_structure(structures, band, fixed_output, fixed_input,
                                                 resolved_engine(self.engine),
                                                 product_check=self.product_check)
            automatic = [name for name in ("output_lags", "input_lags", "speed")
                         if getattr(self, name) == "auto"]
            warn_if_few_scored(table, o, automatic)
            chosen.append((speed, p, q))
            tables.append(pd.DataFrame(table).assign(output=o))
        self.orders_ = pd.concat(tables, ignore_index=True)
        # One structure serves every output's model: the derived speed if any output asked
        # for it, and the largest lags any output asked for.
        speeds = [speed for speed, _, _ in chosen]
        speed = "derived" if "derived" in speeds else speeds[0]
        options = sorted({max(q[0] for _, _, q in chosen), max(q[-1] for _, _, q in chosen)})
        return speed, max(p for _, p, _ in chosen), options

    def _box_margins(self, layout: SimulationLayout) -> tuple[float, ...]:
        """The singularity check's reach beyond the training range, per regressor: a free run
        may take the output, its derivatives and its lags ``divergence_margin`` ranges past
        what was measured before it counts as diverged, so a model must be bounded there too
        (a term ``u / y`` with the measured ``y`` above zero has a pole once a run goes below
        it); the inputs stay in their measured range."""
        if not self.singularity_check:
            return ()
        margins = np.zeros(layout.n_features)
        margins[layout.state_slots] = self.divergence_margin
        return tuple(margins.tolist())

    def _evolve(self, config, layout, trajectories, prior, baseline, seed):
        data = one_step_data(trajectories, layout)
        seeds = list(prior)
        if baseline is not None:  # prior knowledge: the model linear in the regressors
            seeds.append(baseline)
        with progress_reporter(self.verbose, self.n_runs, config.generations) as report:
            common = dict(seeds=seeds, n_jobs=self.n_jobs, callback_factory=report)
            if self.fitness == "one_step":
                return run_independent(config, data, seed, self.n_runs, **common)
            horizon = self.horizon if self.fitness == "multiple_shooting" else None
            simulation = make_simulation_data(
                trajectories, layout, horizon, divergence_margin=self.divergence_margin,
                one_step_weight=self.one_step_weight,
            )
            return run_with_switch(
                config, data, simulation, seed, self.n_runs,
                switch_generation=self.switch_generation, fitness_name=self.fitness, **common,
            )

    def _keep(self, states, names, config, layout, trajectories, held_out, baseline, prior,
              seed) -> None:
        state = states[best_run(states)]
        front = merged_front(states)
        if front:
            warn_if_poles(states)
        if not front:
            raise ValueError(
                f"No program reached a finite {self.fitness} error in {state.n_generations} "
                "generation(s): every candidate diverged or overflowed. Try more warm-up "
                "(switch_generation), a shorter horizon or a wider divergence_margin."
            )
        if self.refine_by_free_run or held_out is not None:
            choice = choose_model(
                front, trajectories, held_out, layout, max_terms=config.max_terms,
                refine=self.refine_by_free_run, divergence_margin=self.divergence_margin,
                engine=config.engine, random_state=np.random.default_rng(seed),
                selection_rule=self.selection_rule, baseline=baseline, ranking=self.ranking,
                seed_terms=prior,
            )
            program, candidates = choice.program, pd.DataFrame(choice.rows)
            program = without_rounding_intercept(program, one_step_data(trajectories,
                                                                        layout).rows)
        else:
            program, _, intercept, slope = front[select_from_front(front, self.model_selection)]
            program, candidates = scaled_program(simplify(program), intercept, slope), None
        history = history_frame(state)
        history["fitness"] = history.get("fitness", pd.Series(dtype=object))
        history["fitness"] = history["fitness"].fillna(self.fitness)
        self.programs_.append(program)
        self.expressions_.append(program.to_infix(names, EXPRESSION_PRECISION))
        self.histories_.append(history)
        self.feature_names_.append(names)
        self.candidates_.append(candidates)
        if len(self.programs_) == 1:
            self.best_error_ = float(state.best_loss)
            self.n_generations_ = state.n_generations
            self.stop_reason_ = state.stop_reason

    @staticmethod
    def _baseline(config, layout) -> Program | None:
        """For term models, the model linear in the regressors, ranked with the candidates."""
        names = {primitive.name for primitive in config.function_set.primitives}
        if config.max_terms < 2 or not {"add", "mul"} <= names:
            return None
        return linear_program(config.function_set, layout.n_features)
