"""The identifier's reported model: Pareto candidates refined by output error, ranked by free run.

After evolution, the lowest-loss programs of the merged Pareto front (and, for term models, the
model linear in the regressors, so that an evolved model is reported only where it beats it)
are each made into a whole model (scaling folded in, simplified; for term models, terms that do
not earn their place pruned by :func:`~skgp_ehsi.gp.terms.prune_terms` and subtrees by
:func:`~skgp_ehsi.gp.pruning.prune_subtrees`, both on the one-step error), refined by their
free-run error over the estimation records
(:func:`~skgp_ehsi.gp.output_error.refine_by_simulation`), and ranked by free-run error: on
the held-out tail of every record when ``validation_fraction`` is set
(the evolution and the refinement never see it; the winner is then refined once more on the
whole records), otherwise on the records themselves, or with ``ranking="blocked_cv"`` by a
2-fold blocked cross-validation inside them (:func:`_blocked_cv_score`). The rule is the
lowest error, or the one-standard-error rule (:func:`~skgp_ehsi.gp.holdout.select_order`:
the smallest candidate whose error is within one standard error of the best, the standard
error from contiguous blocks of the ranking samples). A candidate must also stay inside the
divergence band in free run on a longer input made of the estimation inputs' blocks in
shuffled order (three times each record's length), and, where the records say the plant is
stable (the model linear in the regressors, fitted by one-step least squares, has every pole
of its linearisation at the records' mean output and input inside the unit circle), have no
pole of its own there outside the circle (an integrator's pole on it stays allowed).
Free-run refinement on a lightly damped record can move a pole across the circle where the
estimation input happens to keep that mode small, and the stress input does not always
excite it, so on such records the refinement of a candidate without a pole outside rejects
the steps that would put one there. The test needs the linear baseline, so it applies to term
models (``max_terms`` > 1, a function set with ``add`` and ``mul``), and it covers the
ranked candidates' refinement, not the fold models of ``ranking="blocked_cv"`` or of the
structure check. A candidate that fails either test is ranked after every candidate that
does not.

Prior knowledge is offered at this stage too: for term models, a refined candidate that lacks
a term of the seed programs (compared by structure, constants aside) is ranked a second time
with those terms added, its weights refitted by one-step least squares and all its constants
refined by free run. Evolution weighs terms one step ahead with their constants as they are,
where a Coulomb friction ``tanh(10 * speed)`` earns little until free run has refined its
gain; the one-standard-error rule keeps the smaller form unless the larger one is better by
more than one standard error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._common.results import scaled_program
from ..dynamics.linearization import linearize
from ..gp.evaluate import evaluate
from ..gp.fitness import linear_scaling
from ..gp.holdout import HeldOutScore, held_out_score, select_order
from ..gp.output_error import refine_by_simulation, simulation_sse
from ..gp.parallel import basis_evaluator
from ..gp.program import Program
from ..gp.pruning import prune_subtrees
from ..gp.simplify import simplify
from ..gp.simulation import (
    SimulationLayout,
    Trajectory,
    make_simulation_data,
    one_step_data,
    output_band,
    simulate,
)
from ..gp.terms import prune_terms, term_bases, weigh_terms
from .orders import halves

__all__ = ["RANKINGS", "SELECTION_RULES", "Choice", "blocked_cv_folds", "choose_model",
           "preferred_structure", "split_tails", "structure_score"]

#: How the ranked candidates are compared (``GPSystemIdentifier(selection_rule=...)``).
SELECTION_RULES = ("lowest_error", "one_standard_error")
#: What the candidates' free-run errors are measured on (``GPSystemIdentifier(ranking=...)``):
#: the estimation records themselves, or a 2-fold blocked cross-validation inside them.
RANKINGS = ("in_sample", "blocked_cv")

#: How many of the front's lowest-loss programs are refined and ranked.
N_CANDIDATES = 5
#: A pole counts as outside the unit circle beyond this: an integrator of the increment form
#: (no term in the output) has its pole on the circle up to rounding.
POLE_TOLERANCE = 1e-9
#: The stress input: each record's input cut into this many blocks, shuffled, three times over.
N_STRESS_BLOCKS, STRESS_REPEATS = 10, 3


@dataclass(frozen=True)
class Choice:
    """The reported program and the table of candidates it was chosen from."""

    program: Program
    rows: list[dict]


def split_tails(trajectories: Sequence[Trajectory], fraction: float, max_lag: int):
    """``(heads, tails)``: each record cut before its last ``fraction`` of samples; a tail
    starts ``max_lag + 1`` samples early, so its free run starts from measured states."""
    heads, tails = [], []
    for r, t in enumerate(trajectories):
        n_tail = round(fraction * t.n_samples)
        cut = t.n_samples - n_tail
        if n_tail < 1 or cut < max_lag + 2:
            raise ValueError(
                f"validation_fraction={fraction:g} leaves record {r} ({t.n_samples} samples) "
                f"{cut} samples to fit and {n_tail} to validate; with {max_lag} lag(s) each "
                f"part needs at least {max_lag + 2}."
            )
        heads.append(t.take(slice(0, cut)))
        tails.append(t.take(slice(cut - max_lag - 1, t.n_samples)))
    return heads, tails


def choose_model(
    front: Sequence[tuple[Program, float, float, float]],
    fitted: Sequence[Trajectory],
    held_out: Sequence[Trajectory] | None,
    layout: SimulationLayout,
    *,
    max_terms: int,
    refine: bool,
    divergence_margin: float,
    engine: str,
    random_state: np.random.Generator,
    selection_rule: str,
    baseline: Program | None = None,
    ranking: str = "in_sample",
    seed_terms: Sequence[Program] = (),
) -> Choice:
    """The candidate chosen by ``selection_rule`` (see the module docstring).

    ``baseline`` (for term models, the model linear in the regressors) joins the front's
    candidates with ``front_index`` -1, so that a nonlinear model is reported only where it
    wins the ranking. ``ranking="blocked_cv"`` (without ``held_out``) ranks each candidate by
    :func:`_blocked_cv_score` instead of its free run on the records it was refined on.
    ``seed_terms`` (for term models, the prior-knowledge programs) are offered to every
    candidate that lacks one of their terms: it is ranked a second time with them added.
    """
    if selection_rule not in SELECTION_RULES:
        raise ValueError(f"selection_rule must be one of {SELECTION_RULES}, "
                         f"got {selection_rule!r}.")
    if ranking not in RANKINGS:
        raise ValueError(f"ranking must be one of {RANKINGS}, got {ranking!r}.")
    cross_validate = ranking == "blocked_cv" and not held_out
    folds = blocked_cv_folds(fitted, layout.max_lag) if cross_validate else None
    everything = list(fitted) + list(held_out or ())
    band = output_band(everything, divergence_margin)
    stress = _stress_runs(everything, layout, band, random_state)
    fit_runs = make_simulation_data(fitted, layout, None, band=band)
    test_runs = make_simulation_data(held_out, layout, None, band=band) if held_out else None
    one_step = one_step_data(fitted, layout)
    # Pruning budgets are shares of what the model explains: for the next output, the
    # increment over the current one (row 0), not the output's spread.
    reference = (one_step.y - one_step.rows[0]
                 if not (layout.increment or layout.continuous) else None)
    bases = basis_evaluator(one_step.rows, engine)
    rest = _resting_point(fitted)
    stable_plant = baseline is not None and _least_squares_is_stable(baseline, layout, bases,
                                                                     one_step, rest)

    def keeps_poles(program):  # the refinement's step test, where the plant is stable
        return _pole_bound(program, layout, rest) if stable_plant else None
    order = np.argsort([entry[1] for entry in front], kind="stable")[:N_CANDIDATES]
    candidates = [(index, *front[index]) for index in order.tolist()]
    if baseline is not None:
        candidates.append((-1, baseline, np.nan, 0.0, 1.0))
    rows, programs, scores = [], [], []

    def rank(program, index, loss, seed_terms_added):
        """Refine ``program``, score it and add its row; returns the refined program."""
        before = simulation_sse(program, fit_runs, engine)
        unrefined = program
        if refine:
            program, after = refine_by_simulation(program, fit_runs, engine=engine,
                                                  admissible=keeps_poles(program))
        else:
            after = before
        held = simulation_sse(program, test_runs, engine) if test_runs else np.nan
        radius = _pole_radius(program, layout, rest)
        stable = (simulate(program, 0.0, 1.0, stress, engine=engine) is not None
                  and not (stable_plant and _outside_the_circle(radius)))
        if folds is None:
            score = _free_run_score(program, test_runs or fit_runs, engine)
        else:
            score = _blocked_cv_score(unrefined, folds, layout, band, max_terms, refine,
                                      engine)
        rows.append({"front_index": index, "size": program.size, "fitness_loss": loss,
                     "free_run_sse": before, "refined_sse": after, "held_out_sse": held,
                     "ranked_rms": score.rms, "ranked_rms_limit": score.rms_limit,
                     "pole_radius": radius, "stable": stable,
                     "seed_terms_added": seed_terms_added})
        programs.append(program)
        scores.append(score)
        return program

    for index, raw, loss, intercept, slope in candidates:
        program = _whole_model(raw, intercept, slope, max_terms, bases, one_step, reference)
        refined = rank(program, index, loss, seed_terms_added=False)
        if max_terms > 1 and refine:
            seeded = _with_seed_terms(refined, seed_terms, bases, one_step)
            if seeded is not None:
                rank(seeded, index, loss, seed_terms_added=True)
    stable = np.array([row["stable"] for row in rows])
    if selection_rule == "one_standard_error":
        # Among the stable candidates if there are any: stability is never traded for size.
        pool = np.flatnonzero(stable).tolist() or list(range(len(rows)))
        best = pool[select_order([(scores[i], rows[i]["size"]) for i in pool])[0]]
    else:
        key = ("held_out_sse" if test_runs else "refined_sse") if folds is None else "ranked_rms"
        ranks = np.array([row[key] for row in rows], dtype=float)
        ranks = np.where(np.isnan(ranks), np.inf, ranks)
        # Lexicographic: stable before unstable, then the error.
        best = int(np.lexsort((ranks, ~stable))[0])
    chosen = programs[best]
    if test_runs and refine:
        whole = make_simulation_data(_joined(fitted, held_out, layout.max_lag), layout, None,
                                     band=band)
        chosen, _ = refine_by_simulation(chosen, whole, engine=engine,
                                         admissible=keeps_poles(chosen))
    for k, row in enumerate(rows):
        row["chosen"] = k == best
    return Choice(chosen, rows)


def _whole_model(raw: Program, intercept: float, slope: float, max_terms: int, bases,
                 one_step, reference: np.ndarray | None = None) -> Program:
    """A front program as a whole model, before its refinement: scaled and simplified; for
    term models one flat weighted sum pruned on the one-step error."""
    if max_terms <= 1:
        return scaled_program(simplify(raw), intercept, slope)
    # Every sum split and re-weighted: one flat weighted sum of the evolved terms, however
    # deep crossover nested them (the refinement replaces the scaling the fitness found).
    program = prune_terms(simplify(raw), None, bases, one_step.y, one_step.sample_weight,
                          reference=reference)
    pruned = prune_subtrees(program, one_step.rows, one_step.y, one_step.sample_weight,
                            linear_scaling=True)
    if pruned is program:
        return program
    # Scaled as it was scored, then the weights refitted.
    scaling = linear_scaling(evaluate(pruned, one_step.rows), one_step.y,
                             one_step.sample_weight)
    return prune_terms(scaled_program(pruned, *scaling), None, bases, one_step.y,
                       one_step.sample_weight, reference=reference)


def _with_seed_terms(program: Program, seed_terms: Sequence[Program], bases,
                     one_step) -> Program | None:
    """``program`` with the terms of ``seed_terms`` it lacks (compared by structure, constants
    aside) added and every weight refitted by one-step least squares; None if it lacks none
    or the sum is not a valid weighted model.

    Evolution weighs terms one step ahead with their constants as they are, and a term of
    prior knowledge such as a Coulomb friction ``tanh(10 * speed)`` earns little there until
    its constant is refined by free run: so each candidate is also ranked with it.
    """
    if not seed_terms:
        return None
    have = {program.codes[s:e].tobytes() for s, e in term_bases(program, None)}
    missing = []
    for seed in seed_terms:
        for s, e in term_bases(seed, None):
            key = seed.codes[s:e].tobytes()
            if key not in have:
                have.add(key)
                missing.append((seed.codes[s:e], seed.constants[s:e]))
    if not missing:
        return None
    codes = [np.full(len(missing), program.function_set.code("add"), dtype=np.int32),
             program.codes, *(term_codes for term_codes, _ in missing)]
    constants = [np.zeros(len(missing)), program.constants,
                 *(term_constants for _, term_constants in missing)]
    summed = Program(np.concatenate(codes), np.concatenate(constants), program.function_set,
                     validate=False)
    weighted = weigh_terms(summed, summed.size, bases, one_step.y, one_step.sample_weight)
    return None if weighted is None else weighted[0]


def structure_score(programs: Sequence[Program], per_output: Sequence[Sequence[Trajectory]],
                    layout: SimulationLayout, *, divergence_margin: float, max_terms: int,
                    refine: bool, engine: str) -> HeldOutScore:
    """How well a structure (a layout) generalises: the 2-fold blocked cross-validation of
    each output's chosen program (:func:`_blocked_cv_score`, on the halves of its estimation
    records), pooled over the outputs (the RMS of their RMS errors, and all their blocks for
    the standard error). A record too short for two halves scores ``inf``."""
    scores = []
    for program, trajectories in zip(programs, per_output, strict=True):
        folds = halves(trajectories, layout.max_lag)
        band = output_band(trajectories, divergence_margin)
        scores.append(held_out_score(np.array([np.inf])) if folds is None else
                      _blocked_cv_score(program, folds, layout, band, max_terms, refine, engine))
    rms = float(np.sqrt(np.mean([score.rms**2 for score in scores])))
    if not np.isfinite(rms):
        return held_out_score(np.array([np.inf]))
    return HeldOutScore(rms, np.concatenate([score.block_mse for score in scores]))


def preferred_structure(scored: Sequence[tuple[HeldOutScore, int]], selection_rule: str) -> int:
    """Index of the structure kept among ``(score, n_regressors)``, by the rule the
    candidates are chosen by: the smallest within one standard error of the best
    (``"one_standard_error"``), or the lowest error (the first at a tie)."""
    if selection_rule == "one_standard_error":
        return select_order(list(scored))[0]
    return min(range(len(scored)), key=lambda k: (scored[k][0].rms, k))


def blocked_cv_folds(records: Sequence[Trajectory], max_lag: int) -> tuple[list, list]:
    """The halves of every record that ``ranking="blocked_cv"`` fits and simulates."""
    folds = halves(records, max_lag)
    if folds is None:
        raise ValueError(
            f"ranking='blocked_cv' needs every record to hold at least {2 * (max_lag + 2)} "
            f"samples (two halves of {max_lag + 2} for {max_lag} lag(s)); use "
            "ranking='in_sample'.")
    return folds


def _free_run_score(program: Program, runs, engine: str) -> HeldOutScore:
    """:func:`~skgp_ehsi.gp.holdout.held_out_score` of the program's free-run errors, record
    after record in time order (a diverged run scores ``inf``)."""
    result = simulate(program, 0.0, 1.0, runs, stop_on_divergence=False, engine=engine)
    outputs = result[0]
    errors = [(outputs[:, s] - runs.target[:, s])[runs.active[:, s]]
              for s in range(runs.n_segments)]
    return held_out_score(np.concatenate(errors))


def _blocked_cv_score(program: Program, folds, layout: SimulationLayout, band,
                      max_terms: int, refine: bool, engine: str) -> HeldOutScore:
    """The free-run errors of a 2-fold blocked cross-validation: the candidate's weights
    refitted by one-step least squares (term models) and its constants refined by free run
    (with ``refine``) on one half of every record, then simulated on the other half from its
    measured start; both ways. The structure is what is validated: the inner constants start
    from the values the whole records gave them (and keep them without ``refine``)."""
    per_fold = []
    for fit_part, test_part in (folds[::-1], folds):  # the first halves' errors come first
        candidate = program
        if max_terms > 1:
            one_step = one_step_data(fit_part, layout)
            weighed = weigh_terms(program, None, basis_evaluator(one_step.rows, engine),
                                  one_step.y, one_step.sample_weight)
            if weighed is None:
                return held_out_score(np.array([np.inf]))
            candidate = weighed[0]
        if refine:
            candidate, _ = refine_by_simulation(
                candidate, make_simulation_data(fit_part, layout, None, band=band),
                engine=engine)
        runs = make_simulation_data(test_part, layout, None, band=band)
        result = simulate(candidate, 0.0, 1.0, runs, stop_on_divergence=False, engine=engine)
        per_fold.append([(result[0][:, k] - runs.target[:, k])[runs.active[:, k]]
                         for k in range(runs.n_segments)])  # one free run per record
    # Record after record, each in time order, so that the standard error's contiguous blocks
    # are stretches of one record.
    return held_out_score(np.concatenate([e for pair in zip(*per_fold, strict=True)
                                          for e in pair]))


def _resting_point(records: Sequence[Trajectory]) -> tuple[float, np.ndarray]:
    """The records' mean output and mean inputs: where the poles are compared."""
    output = np.concatenate([t.y for t in records])
    inputs = np.concatenate([t.inputs for t in records], axis=1)
    return float(np.mean(output)), np.mean(inputs, axis=1)


def _pole_radius(program: Program, layout: SimulationLayout, rest) -> float:
    """The largest pole modulus of ``program``'s linearisation at rest at ``rest`` (output,
    inputs); NaN, unknown, where it has none (a custom primitive without a derivative, or a
    value not finite there): the pole tests then leave the program to the stress input."""
    output, inputs = rest
    names = [f"x{i}" for i in range(layout.n_features)]
    try:
        poles = linearize(program, layout, inputs, output, names).poles
    except ValueError:
        return np.nan
    return float(np.max(np.abs(poles)))


def _outside_the_circle(radius: float) -> bool:
    """A pole outside the unit circle beyond rounding (False for an unknown radius)."""
    return bool(radius > 1.0 + POLE_TOLERANCE)


def _pole_bound(program: Program, layout: SimulationLayout, rest):
    """For the refinement of ``program``: a test that a refined program has no pole outside
    the unit circle at ``rest``, or None if ``program`` itself has one or its poles are
    unknown (refinement may then move them anywhere; the ranking puts a program with a pole
    outside after the stable candidates)."""
    radius = _pole_radius(program, layout, rest)
    if np.isnan(radius) or _outside_the_circle(radius):
        return None
    return lambda refined: not _outside_the_circle(_pole_radius(refined, layout, rest))


def _least_squares_is_stable(baseline: Program, layout: SimulationLayout, bases, one_step,
                             rest) -> bool:
    """Do the records say the plant is stable: has the model linear in the regressors, by
    one-step least squares, every pole inside the unit circle at ``rest``? No margin below 1:
    a near-integrator whose least-squares pole lands just inside switches the rule on, which
    still allows its models a pole on the circle."""
    weighed = weigh_terms(baseline, layout.n_features, bases, one_step.y,
                          one_step.sample_weight)
    return weighed is not None and _pole_radius(weighed[0], layout, rest) < 1.0


def _stress_runs(records: Sequence[Trajectory], layout: SimulationLayout, band, rng):
    """Free runs on the records' inputs shuffled by blocks, from each record's first state."""
    runs = []
    for t in records:
        blocks = np.array_split(np.arange(t.n_samples), min(N_STRESS_BLOCKS, t.n_samples))
        order = np.concatenate([
            np.concatenate([blocks[k] for k in rng.permutation(len(blocks))])
            for _ in range(STRESS_REPEATS)
        ])
        order[: layout.max_lag + 1] = np.arange(layout.max_lag + 1)  # the measured start
        runs.append(t.take(order))
    return make_simulation_data(runs, layout, None, band=band)


def _joined(heads, tails, max_lag: int) -> list[Trajectory]:
    """The records again, from their heads and tails (which overlap by ``max_lag + 1``)."""
    overlap = max_lag + 1
    return [
        Trajectory(np.concatenate([h.y, t.y[overlap:]]),
                   np.concatenate([h.derivatives, t.derivatives[:, overlap:]], axis=1),
                   np.concatenate([h.inputs, t.inputs[:, overlap:]], axis=1))
        for h, t in zip(heads, tails, strict=True)
    ]
