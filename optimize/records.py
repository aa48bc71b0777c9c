"""Typed records of what the optimisations give, each field with its unit, and their composition.

What it is for: the result of a gains or design optimisation (optimization.json of optimize_gains
and optimize_design: the optimum's decisions, what holds it with its multipliers from
optimize.holding, every start's solver record, every candidate's objective and verdict) and the
optimal-control bound's score (optimize.bound.objective_score: J and its terms; the bound beside
the cases of a compare study, metrics.json `scenarios.<s>.optimal_control`) are dataclasses here
(models.records.Record: `to_dict()` gives the plain dict the output files hold, key for key and in
the same order, and `units_of` their units). The functions below compose them from numbers
already computed (the NLP's solves, the CVODES re-simulations, the bound's QP): the data model,
not its presentation, so the app layer (activegear.optimization, activegear.kinds.*) only passes
them on and words them.

Units as in models.records ("1" dimensionless, "" not a quantity). A decision's value and bounds
are in the decision's own unit, which its record carries (`unit`): those fields have the unit
OWN_UNIT. A constraint's value and limit are in the constraint's unit (optimize.holding.
CONSTRAINT_UNITS, read by `constraint_unit`).

What it must not do: compute physics or metrics (they come from optimize.bound, optimize.nlp,
models.*), read or write files, or import the app (activegear.*).
"""
# no `from __future__ import annotations`: the fields' types stay classes, which models.records.units_of
# follows into nested records
from dataclasses import dataclass
from typing import Any

import numpy as np

from activegear.models.parameters import GEARS
from activegear.models.records import DIMENSIONLESS, NOT_A_QUANTITY, Record, quantity

from .holding import BOUND_TOL, CONSTRAINT_TOL, CONSTRAINT_UNITS, OWN_UNIT, Holding, bound_limited
# The bound's objective J: a weighted mean square of accelerations (optimize.bound).
J_UNIT = "(m/s²)²"


def plain(value):
    """`value` with every record inside it (in dicts, lists and tuples too) as its plain dict."""
    if isinstance(value, Record):
        return value.to_dict()
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


class DeepRecord(Record):
    """A record whose fields hold mappings or lists of records (`to_dict` converts them too)."""

    def to_dict(self) -> dict:
        return {name: plain(getattr(self, name)) for name in self.__dataclass_fields__}


def constraint_unit(name: str) -> str | None:
    """The unit of an optimisation constraint's value and limit (None: not one this module knows)."""
    return CONSTRAINT_UNITS.get(name)


# ------------------------------------------------------------------------------------------------
# Gains and design optimisation (optimization.json; activegear.optimization)

@dataclass
class LimitReasons(Record):
    lower: str | None = quantity(NOT_A_QUANTITY, "the study's reason the lower bound is a physical limit")
    upper: str | None = quantity(NOT_A_QUANTITY, "the study's reason the upper bound is a physical limit")


@dataclass
class OptimumDecision(Record):
    """One decision of the optimum (optimization.json `decisions.<name>`)."""

    value: float = quantity(OWN_UNIT, "the optimum")
    start: float = quantity(OWN_UNIT, "the start the optimum was found from")
    lower: float = quantity(OWN_UNIT, "lower bound")
    upper: float = quantity(OWN_UNIT, "upper bound")
    unit: str = quantity(NOT_A_QUANTITY, "the decision's unit")
    sets: list = quantity(NOT_A_QUANTITY, "the law or aircraft parameters the decision sets")
    limit_reasons: LimitReasons = quantity(NOT_A_QUANTITY)


@dataclass
class ConstraintValue(Record):
    """A constraint on the CVODES re-simulation (maximum over every sample and runway) ≤ its limit."""

    value: float = quantity(OWN_UNIT, "the constraint's value, in its unit (constraint_unit)")
    limit: float = quantity(OWN_UNIT, "its limit, same unit")


@dataclass
class CandidateVerdict(Record):
    accepted: bool = quantity(NOT_A_QUANTITY, "stable by the verdict and within every constraint")
    reasons: list = quantity(NOT_A_QUANTITY, "why not (verdict reasons, then violated constraints)")


@dataclass
class ObjectiveDefinition(Record):
    weights: dict = quantity(DIMENSIONLESS, "metric: weight")
    runways: str = quantity(NOT_A_QUANTITY, "how the runways are combined")


@dataclass
class OptimizationSolver(DeepRecord):
    status: str = quantity(NOT_A_QUANTITY, "the best start's IPOPT status, or 'no accepted start'")
    iterations: int = quantity(DIMENSIONLESS)
    wall_s: float = quantity("s", "wall time of the whole optimisation")
    build_s: float = quantity("s", "wall time of building the NLP")
    starts: list = quantity(NOT_A_QUANTITY, "every start's record (start_record)")
    hessian: str = quantity(NOT_A_QUANTITY)
    transcription: str = quantity(NOT_A_QUANTITY)
    smooth: bool = quantity(NOT_A_QUANTITY, "solved on the law's smooth twin")


@dataclass
class OptimizationResult(DeepRecord):
    """optimization.json of optimize_gains / optimize_design without the kind's own first key
    (`gains`, `parameters`) and the optimum's `stability` added after (docs/study_format.md §7.6b)."""

    decisions: dict | None = quantity(NOT_A_QUANTITY, "{decision: OptimumDecision}; None: no accepted start")
    holding: list | None = quantity(NOT_A_QUANTITY, "optimize.holding.Holding of the optimum's active bounds "
                                                    "and constraints")
    bound_limited: bool | None = quantity(NOT_A_QUANTITY, "some bound is limiting")
    holding_tolerances: dict = quantity(NOT_A_QUANTITY, "how active and flat were decided")
    objective: dict = quantity("the study's objective's unit", "candidate: objective (None: not run)")
    objective_definition: ObjectiveDefinition = quantity(NOT_A_QUANTITY)
    per_runway: dict = quantity(NOT_A_QUANTITY, "candidate: [{runway, metric: value}]")
    runways: list = quantity(NOT_A_QUANTITY, "the runways' labels")
    nlp_objective: float | None = quantity("the study's objective's unit", "the NLP's optimum (fixed-step path)")
    resimulated_objective: float | None = quantity("the study's objective's unit", "the same on CVODES")
    nlp_relative_gap: float | None = quantity(DIMENSIONLESS, "resimulated / NLP − 1")
    constraints: dict = quantity(NOT_A_QUANTITY, "{constraint: ConstraintValue} on the optimum's re-simulation")
    candidate_stability: dict = quantity(NOT_A_QUANTITY, "{candidate: CandidateVerdict}")
    solver: OptimizationSolver = quantity(NOT_A_QUANTITY)

    @classmethod
    def from_dict(cls, data: dict) -> "OptimizationResult":
        """From optimization.json's content: the decisions, constraints and verdicts as their records
        too (the holding items and the starts stay the plain dicts report_holding words)."""
        record = super().from_dict(data)
        if record.decisions is not None:
            record.decisions = {n: OptimumDecision.from_dict(d) for n, d in record.decisions.items()}
        record.constraints = {n: ConstraintValue.from_dict(c) for n, c in record.constraints.items()}
        record.candidate_stability = {n: CandidateVerdict.from_dict(v) for n, v in record.candidate_stability.items()}
        return record


# What optimization.json says about how "active" and "flat" were decided (optimize.holding).
HOLDING_TOLERANCES = {
    "bound": f"within {BOUND_TOL:g} of the decision's scale (in z = value / scale)",
    "constraint": {**CONSTRAINT_TOL},
    "flat": "multiplier in z is at most IPOPT's stationarity tolerance (tol, or acceptable_tol when solved to the "
            "acceptable level) over its obj_scaling_factor",
    "where": "the NLP's solution (fixed-step path, smooth twin where the study solves on it)",
}

START_KEYS = ("start", "start_values", "values", "objective", "resimulated_objective", "constraints", "status",
              "success", "iterations", "wall_s", "accepted", "reasons", "rounds", "history")


def holding_records(items) -> list | None:
    """optimization.json's `holding`: one plain record per active bound or constraint
    (optimize.holding.Holding); None where the start has no solution."""
    return None if items is None else [h.to_dict() if isinstance(h, Holding) else dict(h) for h in items]


def start_record(run: dict) -> dict:
    """A start as optimization.json lists it (no arrays): the keys of START_KEYS it has, then what
    holds its point."""
    out = {k: run[k] for k in START_KEYS if k in run}
    if "holding" in run:
        out["holding"] = holding_records(run["holding"])
        out["bound_limited"] = bound_limited(run["holding"])
    return out


def optimization_result(decisions: tuple, outcome: dict, evaluated: dict, weights: dict, runway_labels: list,
                        smooth: bool, wall_s: float) -> OptimizationResult:
    """The record of one multi-start optimisation: `decisions` (optimize.nlp.Decision), `outcome`
    {"problem", "runs", "best"} (every start's solve and re-simulation; best None when no start was
    accepted), `evaluated` {candidate: re-simulation record with objective, per_runway, stable,
    reasons, accepted/violated}, the objective's `weights` {metric: weight}, the runways' labels,
    whether the NLP ran on the smooth twin, and the wall time (s)."""
    best, problem = outcome["best"], outcome["problem"]
    decided = None
    if best is not None:
        decided = {d.name: OptimumDecision(best["values"][d.name], best["start_values"][d.name], d.lower, d.upper,
                                           d.unit, list(d.parameters), LimitReasons(d.lower_reason, d.upper_reason))
                   for d in decisions}
    gap = None
    if best is not None and best["resimulated_objective"]:
        gap = best["resimulated_objective"] / best["objective"] - 1.0
    objective = {"optimized": None, "zn_paper": None, "zn_model": None, "passive": None}
    objective.update({name: e["objective"] for name, e in evaluated.items()})
    items = holding_records(best["holding"]) if best is not None and "holding" in best else None
    constraints = {}
    if best:
        constraints = {n: ConstraintValue(c["value"], c["limit"]) for n, c in best["check"]["constraints"].items()}
    return OptimizationResult(
        decisions=decided,
        holding=items,
        bound_limited=None if items is None else bound_limited(items),
        holding_tolerances=HOLDING_TOLERANCES,
        objective=objective,
        objective_definition=ObjectiveDefinition({m: float(w) for m, w in weights.items()}, "mean over runways"),
        per_runway={name: e["per_runway"] for name, e in evaluated.items()},
        runways=list(runway_labels),
        nlp_objective=best["objective"] if best else None,
        resimulated_objective=best["resimulated_objective"] if best else None,
        nlp_relative_gap=gap,
        constraints=constraints,
        candidate_stability={name: CandidateVerdict(bool(e.get("accepted", e["stable"])),
                                                    e["reasons"] + e.get("violated", [])) for name, e in evaluated.items()},
        solver=OptimizationSolver(best["status"] if best else "no accepted start", best["iterations"] if best else 0,
                                  wall_s, problem.build_s, [start_record(r) for r in outcome["runs"]],
                                  "limited-memory (L-BFGS)", "single shooting, fixed-step RK4", bool(smooth)),
    )


# ------------------------------------------------------------------------------------------------
# The optimal-control bound's score (optimize.bound.objective_score)

@dataclass
class ObjectiveTerms(Record):
    """The terms of the bound's objective J, each a weighted mean square over the record."""

    bounce: float = quantity(J_UNIT, "w_z (k_z a_wz)², Wk")
    pitch: float = quantity(J_UNIT, "w_pitch (k a_w,pitch)², We")
    roll: float = quantity(J_UNIT, "w_roll (k a_w,roll)², We")
    strut: float = quantity(J_UNIT, "w_s Σ mean s² over the gears")
    force: float = quantity(J_UNIT, "w_F Σ mean (F/F_max)² over the gears")


@dataclass
class BoundScore(Record):
    """One record scored by the bound's objective (optimize.bound.objective_terms' dict)."""

    total: float = quantity(J_UNIT, "J, the sum of the terms")
    terms: ObjectiveTerms = quantity(J_UNIT)
    unit: str = quantity(NOT_A_QUANTITY, "J's unit")




# ------------------------------------------------------------------------------------------------
# The bound beside a compare study's cases (metrics.json `scenarios.<s>.optimal_control`)

@dataclass
class BoundSolverSummary(Record):
    name: str = quantity(NOT_A_QUANTITY, "the QP solver")
    status: str = quantity(NOT_A_QUANTITY)
    success: bool = quantity(NOT_A_QUANTITY)
    iterations: int = quantity(DIMENSIONLESS)
    wall_s: float = quantity("s")


@dataclass
class BoundComparison(DeepRecord):
    """The optimal-control bound on one scenario of a compare study, every case (and every
    controller run beside the bound only) scored by the bound's own objective."""

    scenario: str = quantity(NOT_A_QUANTITY)
    objective: dict = quantity(J_UNIT, "case: J; 'bound': the bound's re-simulation's J")
    unit: str = quantity(NOT_A_QUANTITY, "J's unit")
    comfort_comparison: dict = quantity(NOT_A_QUANTITY, "optimize.bound.comfort_comparison (its own `units`)")
    weights: dict = quantity(NOT_A_QUANTITY, "the objective's weights (optimal_control.weights)")
    control_interval: float = quantity("s", "the force is held over each")
    force_limit: dict = quantity("N", "gear: |F| limit")
    reference_case: str = quantity(NOT_A_QUANTITY)
    share_of_bound_reached: dict = quantity(DIMENSIONLESS, "case: (J_ref − J) / (J_ref − J_bound); None: no gap")
    qp_objective: float = quantity(J_UNIT, "the QP's optimum")
    solver: BoundSolverSummary = quantity(NOT_A_QUANTITY)
    resimulation: str = quantity(NOT_A_QUANTITY, "the integrator of the bound's re-simulation")
    wall_s: float = quantity("s")
    bound_not_above: bool = quantity(NOT_A_QUANTITY, "no case's J is below the bound's (1e-9 relative)")
    constraints: dict = quantity(NOT_A_QUANTITY, "optimize.bound.constraint_report on the re-simulation")
    controllers: dict = quantity(NOT_A_QUANTITY, "the controllers beside the bound: their metrics")
    exact_objective: dict = quantity(NOT_A_QUANTITY, "every record by the exact J (optimize.exact_cost)")


# A J this much below the bound's (relative) is round-off, not a controller beating the bound.
BOUND_ROUNDOFF = 1e-9


def share_of_bound(scores: dict, reference: str, bound_total: float) -> dict:
    """{case: the share of the bound's improvement over the reference case's J each case reaches,
    (J_ref − J) / (J_ref − J_bound)}; None for all when the bound is not below the reference."""
    base = scores[reference]
    return {name: ((base - j) / (base - bound_total) if base > bound_total else None) for name, j in scores.items()}


def bound_comparison(scenario: str, scores: dict, bound: BoundScore, comfort_comparison: dict, section: dict,
                     force_limit, reference: str, solution, resimulation: str, wall_s: float, constraints: dict,
                     controllers: dict, exact: dict) -> BoundComparison:
    """The record of the bound beside a compare study's cases: `scores` {case: J} (the cases, then
    the controllers beside the bound), the bound's re-simulation's BoundScore, the comfort
    comparison already built (optimize.bound.comfort_comparison), the `optimal_control` section
    (weights, control_interval), force limits (N per gear), the reference case, the QP's solution
    (optimize.bound.BoundSolution), the re-simulation's integrator, the wall time (s), the
    constraint report, the controllers' metrics and the exact objective's record."""
    return BoundComparison(
        scenario=scenario, objective={**scores, "bound": bound.total}, unit=J_UNIT,
        comfort_comparison=comfort_comparison, weights=dict(section["weights"]),
        control_interval=section["control_interval"], force_limit=dict(zip(GEARS, map(float, force_limit))),
        reference_case=reference, share_of_bound_reached=share_of_bound(scores, reference, bound.total),
        qp_objective=solution.objective,
        solver=BoundSolverSummary(*(solution.solver[k] for k in ("name", "status", "success", "iterations", "wall_s"))),
        resimulation=resimulation, wall_s=wall_s,
        bound_not_above=all(j >= bound.total * (1 - BOUND_ROUNDOFF) for j in scores.values()),
        constraints=constraints, controllers=controllers, exact_objective=exact)


# ------------------------------------------------------------------------------------------------
# The optimal_control kind (optimization.json; its metrics.json `optimization`)

OBJECTIVE_DEFINITION = ("w_z (k_z a_wz)² + w_pitch (k a_w,pitch)² + w_roll (k a_w,roll)² + w_s Σ mean s² "
                        "+ w_F Σ mean (F/F_max)² over the record (optimize/bound.py)")
AGREEMENT_MEANING = "the QP's optimal cost against the same forces re-simulated with CVODES"
# |F| this close to its limit (relative) counts as at the limit.
AT_LIMIT = 1e-6


@dataclass
class ForceHistorySummary(Record):
    """The bound's optimum, a force history per gear, summarised (whole in timeseries.csv force_*)."""

    control_interval_s: float = quantity("s", "the force is held over each")
    intervals: int = quantity(DIMENSIONLESS, "control intervals")
    force_abs_max: dict = quantity("N", "gear: largest |F|")
    force_limit: dict = quantity("N", "gear: |F| limit")
    at_limit_fraction: dict = quantity(DIMENSIONLESS, "gear: fraction of the intervals at the limit")


@dataclass
class Agreement(Record):
    qp_vs_resimulated_relative: float = quantity(DIMENSIONLESS, "|J_QP − J_resimulated| / J_resimulated")
    meaning: str = quantity(NOT_A_QUANTITY)


@dataclass
class BoundNotAbove(Record):
    holds: bool = quantity(NOT_A_QUANTITY, "no controller's J is below the bound's")
    controllers_below_bound: dict = quantity(J_UNIT, "controller: J, those below the bound")


@dataclass
class OptimalControlResult(DeepRecord):
    """optimization.json of the optimal_control kind (../shared/spec/CONTRACT.md)."""

    gains: None = quantity(NOT_A_QUANTITY, "None: the optimum is a force history, not gains")
    force_history: ForceHistorySummary = quantity(NOT_A_QUANTITY)
    objective: dict = quantity(J_UNIT, "name, unit, definition, weights, then case: J, optimized, terms")
    comfort_comparison: dict = quantity(NOT_A_QUANTITY, "optimize.bound.comfort_comparison (its own `units`)")
    resimulated_objective: float = quantity(J_UNIT, "the bound's forces re-simulated with CVODES, scored")
    qp_objective: float = quantity(J_UNIT, "the QP's optimum")
    predicted_objective: float = quantity(J_UNIT, "the QP's prediction of the same forces")
    agreement: Agreement = quantity(NOT_A_QUANTITY)
    bound_not_above: BoundNotAbove = quantity(NOT_A_QUANTITY)
    exact_objective: dict = quantity(NOT_A_QUANTITY, "every record by the exact J (optimize.exact_cost)")
    constraints: dict = quantity(NOT_A_QUANTITY, "optimize.bound.constraint_report on the re-simulation")
    violations: dict = quantity(NOT_A_QUANTITY, "constraint: how far beyond its limit, in its unit")
    stability: dict = quantity(NOT_A_QUANTITY, "the bound's verdict (models.stability), abridged")
    controller_stability: dict = quantity(NOT_A_QUANTITY, "controller: its verdict, abridged")
    solver: dict = quantity(NOT_A_QUANTITY, "the QP solver's record")
    scenario: dict = quantity(NOT_A_QUANTITY, "the runway as described")

    def summary(self) -> dict:
        """The part the kind's metrics.json carries as `optimization`."""
        return {k: plain(getattr(self, k)) for k in ("objective", "comfort_comparison", "resimulated_objective", "solver")}


def force_history_summary(forces, force_limit, control_interval: float, intervals: int) -> ForceHistorySummary:
    """The bound's force history (N, one column per gear, one row per control interval) summarised."""
    forces = np.asarray(forces)
    return ForceHistorySummary(
        control_interval, int(intervals),
        {g: float(np.max(np.abs(forces[:, i]))) for i, g in enumerate(GEARS)},
        dict(zip(GEARS, map(float, force_limit))),
        {g: float(np.mean(np.abs(forces[:, i]) >= force_limit[i] * (1 - AT_LIMIT))) for i, g in enumerate(GEARS)})


def optimal_control_result(section: dict, qp, solution, objective: dict, terms: dict, comparison: dict,
                           resimulated: float, predicted: float, exact: dict, constraints: dict, stability: dict,
                           verdicts: dict, scenario: dict, force_limit) -> OptimalControlResult:
    """The optimal_control kind's record: the `bound` section, the QP (optimize.bound.BoundQP) and its
    solution, `objective` {controller: J, ..., "bound": J} and `terms` {name: terms} of every record
    (the bound's re-simulation last), the comfort comparison, the re-simulated and predicted J,
    the exact objective's record, the constraint report, the bound's and the controllers' abridged
    verdicts, the runway's description and the force limits (N per gear)."""
    s = solution.solver
    above = {name: value for name, value in objective.items() if name != "bound" and value < resimulated}
    return OptimalControlResult(
        gains=None,
        force_history=force_history_summary(solution.forces, force_limit, section["control_interval"], qp.n_intervals),
        objective={"name": "comfort_quadratic", "unit": J_UNIT, "definition": OBJECTIVE_DEFINITION,
                   "weights": dict(section["weights"]), **objective, "optimized": objective["bound"],
                   "zn_model": objective.get("zn_model"), "terms": terms},
        comfort_comparison=comparison,
        resimulated_objective=resimulated,
        qp_objective=solution.objective,
        predicted_objective=predicted,
        agreement=Agreement(abs(solution.objective - resimulated) / resimulated, AGREEMENT_MEANING),
        bound_not_above=BoundNotAbove(not above, above),
        exact_objective=exact,
        constraints=constraints,
        violations={k: c["violation"] for k, c in constraints.items() if c["violation"] > 0},
        stability=stability,
        controller_stability=verdicts,
        solver={**{k: s[k] for k in ("name", "status", "iterations", "wall_s")}, "success": s["success"],
                "details": s, "starts": [{"start": "qp", **s}]},
        scenario=scenario)



# ------------------------------------------------------------------------------------------------
# The optimize_pid kind (optimization.json; its metrics.json `optimization`)

PID_HOLDING_WHERE = ("the NLP's solution (fixed-step path); the derivative is of what IPOPT minimised, the mean "
                     "square bounce acceleration plus the end penalty, (m/s²)²")
PID_CONSTRAINT_MEANINGS = {
    "tyre_contact": "minus the smallest total tyre force (N): satisfied while every tyre carries load",
    "valve_stroke": "largest |l| / l_max, to 1e-9 (integration error): held by the model's saturation",
}


@dataclass
class MeasuredConstraint(Record):
    """A constraint measured on a re-simulation (value ≤ limit is satisfied), with what it means."""

    value: float = quantity(OWN_UNIT, "in the unit its meaning states")
    limit: float = quantity(OWN_UNIT, "same unit")
    meaning: str = quantity(NOT_A_QUANTITY)


@dataclass
class PidOptimizationResult(DeepRecord):
    """optimization.json of optimize_pid without the optimum's `stability` (added after)."""

    gains: dict | None = quantity(NOT_A_QUANTITY, "{nose, main: {kp, ki, kd}} (optimize.pid.gains_table); None: "
                                                  "no stable optimum")
    upper_bounds: dict = quantity(NOT_A_QUANTITY, "gain: upper bound, in the gain's unit")
    rejected_starts: list = quantity(NOT_A_QUANTITY, "[{start, reasons}] of the starts the verdict rejected")
    objective: dict = quantity("m/s²", "name, unit, then candidate: RMS bounce acceleration (None: not run)")
    candidate_stability: dict = quantity(NOT_A_QUANTITY, "candidate: {stable, reasons}")
    resimulated_objective: float | None = quantity("m/s²", "the optimum's on CVODES")
    nlp_objective: float | None = quantity("m/s²", "the NLP's RMS at the optimum")
    constraints: dict = quantity(NOT_A_QUANTITY, "{constraint: MeasuredConstraint} on the final re-simulation")
    holding: list | None = quantity(NOT_A_QUANTITY, "optimize.holding.Holding of the optimum")
    bound_limited: bool | None = quantity(NOT_A_QUANTITY)
    holding_tolerances: dict = quantity(NOT_A_QUANTITY)
    solver: dict = quantity(NOT_A_QUANTITY, "status, iterations, wall_s (s), starts")
    scenario: dict = quantity(NOT_A_QUANTITY, "the runway as described")


def pid_optimization_result(best: dict | None, runs: list, gain_order, upper, evaluated: dict, verdicts: dict,
                            constraints: dict, gains_table, wall_s: float, scenario: dict) -> PidOptimizationResult:
    """The optimize_pid record: the best start's run (None: no stable optimum) among `runs` (each
    start's solve with its abridged verdict), the gains' names and upper bounds, `evaluated`
    {candidate: RMS bounce acceleration (m/s²) or None}, the candidates' verdicts, the measured
    constraints {name: (value, limit)}, optimize.pid.gains_table, the wall time (s) and the runway."""
    return PidOptimizationResult(
        gains=gains_table(best["gains"]) if best else None,
        upper_bounds=dict(zip(gain_order, map(float, upper))),
        rejected_starts=[{"start": r["start"], "reasons": r["stability"]["reasons"]} for r in runs
                         if not r["stability"]["stable"]],
        objective={"name": "rms_bounce_acc", "unit": "m/s²", **evaluated},
        candidate_stability=verdicts,
        resimulated_objective=evaluated["optimized"],
        nlp_objective=best["objective_rms"] if best else None,
        constraints={n: MeasuredConstraint(value, limit, PID_CONSTRAINT_MEANINGS[n])
                     for n, (value, limit) in constraints.items()},
        holding=holding_records(best["holding"]) if best else None,
        bound_limited=bound_limited(best["holding"]) if best else None,
        holding_tolerances={**HOLDING_TOLERANCES, "where": PID_HOLDING_WHERE},
        solver={"status": best["status"] if best else "no start", "iterations": best["iterations"] if best else 0,
                "wall_s": wall_s,
                "starts": [{k: (gains_table(v) if k == "gains" else holding_records(v) if k == "holding" else v)
                            for k, v in r.items()} for r in runs]},
        scenario=scenario)



# ------------------------------------------------------------------------------------------------
# The exact objective beside the sampled J (optimize.exact_cost; `exact_objective` of both kinds)

EXACT_DEFINITION = ("J = (∫₀ᵀ cost dt + tail) / T: the continuous cost (analogue Wk/We filters of the true "
                    "accelerations, strut and force terms) integrated exactly over every held output interval, "
                    "the tail the free response's cost after the record (a Lyapunov equation); "
                    "optimize/exact_cost.py")


@dataclass
class ExactBound(Record):
    """The bound solved again for the exact J."""

    J: float = quantity(J_UNIT, "the exact J with its tail")
    J_record: float = quantity(J_UNIT, "J over the record alone")
    tail_share: float = quantity(DIMENSIONLESS, "the tail's share of J")
    status: Any = quantity(NOT_A_QUANTITY, "the QP solver's status")
    success: bool = quantity(NOT_A_QUANTITY)


@dataclass
class ExactCase(Record):
    """One record scored by the exact J."""

    J: float = quantity(J_UNIT, "the exact J with its tail")
    J_record: float = quantity(J_UNIT, "J over the record alone")
    tail_share: float = quantity(DIMENSIONLESS, "the tail's share of J")
    J_sampled: float = quantity(J_UNIT, "the sampled J (optimize.bound.objective_terms)")


@dataclass
class ExactObjective(DeepRecord):
    definition: str = quantity(NOT_A_QUANTITY)
    unit: str = quantity(NOT_A_QUANTITY, "J's unit")
    bound: ExactBound = quantity(NOT_A_QUANTITY)
    cases: dict = quantity(NOT_A_QUANTITY, "record: ExactCase")
    bound_not_above: bool = quantity(NOT_A_QUANTITY, "no record's exact J is below the exact bound's (1e-9 relative)")

    @classmethod
    def from_dict(cls, data: dict) -> "ExactObjective":
        record = super().from_dict(data)
        record.cases = {n: ExactCase.from_dict(c) for n, c in record.cases.items()}
        return record


def exact_objective(solution, scored: dict) -> ExactObjective:
    """The exact objective's record: the exact QP's `solution` (optimize.bound.BoundSolution, its
    `detail` J_record and tail_share) and `scored` {record: (optimize.exact_cost.score_record's
    dict, its sampled J)}."""
    detail = solution.detail
    cases = {name: ExactCase(s["J"], s["J_record"], s["tail_share"], j_sampled) for name, (s, j_sampled) in scored.items()}
    return ExactObjective(
        EXACT_DEFINITION, J_UNIT,
        ExactBound(solution.objective, detail["J_record"], detail["tail_share"], solution.solver["status"],
                   solution.solver["success"]),
        cases, all(c.J >= solution.objective * (1 - BOUND_ROUNDOFF) for c in cases.values()))


__all__ = ["EXACT_DEFINITION", "ExactBound", "ExactCase", "ExactObjective", "exact_objective", "MeasuredConstraint", "PidOptimizationResult", "pid_optimization_result", "Agreement", "BoundNotAbove", "ForceHistorySummary", "OptimalControlResult", "force_history_summary",
           "optimal_control_result", "BOUND_ROUNDOFF", "BoundComparison", "BoundScore", "BoundSolverSummary", "CandidateVerdict", "ConstraintValue", "HOLDING_TOLERANCES", "J_UNIT", "LimitReasons",
           "ObjectiveDefinition", "ObjectiveTerms", "OptimizationResult", "OptimizationSolver", "OptimumDecision",
           "OWN_UNIT", "constraint_unit", "holding_records", "bound_comparison", "optimization_result", "plain", "share_of_bound",
           "start_record"]
