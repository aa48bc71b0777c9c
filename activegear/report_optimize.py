"""report.md and figures of the optimisation kinds (optimize_gains, optimize_design): the objective
of every candidate re-simulated with CVODES beside its stability verdict, the optimum's decisions
against their starts, what holds the optimum (activegear.report_holding: a point with a limiting
bound is called "bound-limited", never an optimum), every start, the constraints on the
re-simulation, the convergence plot and the overlaid time histories. Reads the in-memory result
only; no physics."""
from __future__ import annotations

from pathlib import Path


from activegear.optimize.records import OptimizationResult

from .report import _save, image, record_section, simulate_figures, stability_section, subplots, table
from .report_holding import point_word, section as holding_section


def _fmt(value, digits: int = 5) -> str:
    return "–" if value is None else f"{value:.{digits}g}"


def write(out: Path, study: dict, candidates: dict, metrics: dict, optimization: dict, what: str) -> None:
    """`candidates`: {name: CaseResult} of the first runway, re-simulated with CVODES; `what`: one
    sentence on what was optimised; `optimization` optimization.json's content (read as
    optimize.records.OptimizationResult)."""
    result = OptimizationResult.from_dict(optimization)
    fig, ax = subplots(figsize=(8, 3.4))
    for name, case in candidates.items():
        ax.plot(case.t, case["bounce_acc"], lw=0.9, label=name)
    ax.set(xlabel="time (s)", ylabel="bounce acc. (m/s²)", title="Bounce acceleration per candidate (CVODES)")
    ax.legend(fontsize=8)
    overlay = _save(fig, out / "figures" / "candidates_bounce_acc.png")
    fig, ax = subplots(figsize=(6, 3.2))
    for start in result.solver.starts:
        history = start.get("history", {}).get("objective") or []
        if history:
            ax.semilogy(range(len(history)), history, marker=".", lw=0.9, label=start["start"])
    ax.set(xlabel="IPOPT iteration", ylabel="objective (NLP)", title="Convergence per start")
    ax.legend(fontsize=8)
    convergence = _save(fig, out / "figures" / "convergence.png")
    objective, verdicts = result.objective, result.candidate_stability
    holding = result.holding
    point = point_word(holding)  # "optimum", or "bound-limited point": a bound-limited point is no optimum
    weights = result.objective_definition.weights
    rows = []
    for name, value in objective.items():
        v = verdicts.get(name)
        state = "–" if v is None else ("accepted" if v.accepted else "**rejected**: " + "; ".join(v.reasons))
        rows.append([name, _fmt(value), state])
    definition = " + ".join(f"{w:g}·{m}" for m, w in weights.items() if w)
    parts = [f"# {study['name']}", "", study.get("description") or "", "", what, "",
             f"Objective: {definition} (optimize.objectives; ISO 2631 weightings as filter states), the mean over "
             f"{len(result.runways)} runway(s): {', '.join(result.runways)}. Every value below is "
             "a CVODES re-simulation with the hard limits.", "",
             "## Objective of every candidate", "", table(["candidate", "objective", "verdict"], rows), "",
             "A rejected candidate's number is not a result: its loop is unstable, latches, drifts, over-strokes or "
             "breaks a constraint (docs/model.md §11, §14).", "",
             f"NLP objective at the {point}: {_fmt(result.nlp_objective)}; CVODES re-simulation: "
             f"{_fmt(result.resimulated_objective)}"
             + (f" ({100 * result.nlp_relative_gap:+.3f} %)." if result.nlp_relative_gap is not None else "."), ""]
    best = result.decisions
    if best:
        rows = [[name, _fmt(d.value), _fmt(d.start), f"[{d.lower:g}, {d.upper:g}]", ", ".join(d.sets)]
                for name, d in best.items()]
        parts += [f"## {point[0].upper() + point[1:]}", "",
                  table(["decision", point, "its start", "bounds", "sets"], rows), ""]
    if holding is not None:
        parts += holding_section(holding, table, result.holding_tolerances,
                                 (result.holding_tolerances or {}).get("where", "the NLP's solution"))
    rows = [[s["start"], s["status"], s["iterations"], _fmt(s.get("objective")), _fmt(s.get("resimulated_objective")),
             f"{s['wall_s']:.1f}", "yes" if s.get("accepted") else "no: " + "; ".join(s.get("reasons", []))]
            for s in result.solver.starts]
    parts += ["## Starts", "", table(["start", "IPOPT status", "iterations", "NLP objective", "CVODES objective",
                                      "wall (s)", "accepted"], rows), ""]
    rows = [[name, _fmt(c.value), _fmt(c.limit), "yes" if c.value <= c.limit else "**no**"]
            for name, c in result.constraints.items()]
    parts += [f"## Constraints on the CVODES re-simulation of the {point}", "",
              table(["constraint", "value", "limit", "satisfied"], rows), "",
              "value ≤ limit is satisfied. The NLP held each as one log-sum-exp aggregate over every sample, which "
              "bounds the maximum from above (optimize.objectives).", ""]
    parts += record_section(metrics)
    parts += stability_section({"optimized": metrics.get("stability")})
    parts += image("candidates", overlay)
    parts += image("convergence", convergence)
    final = candidates.get("optimized")
    if final is not None:
        for title, rel in simulate_figures(out, final, study.get("windows"), None).items():
            parts += image(title, rel, f"### {title}")
    (out / "report.md").write_text("\n".join(parts))


def write_result(out: Path, result, what: str) -> None:
    """An optimisation kind's `write`: its report from the in-memory StudyResult (the cases without
    a folder are the candidates' CVODES records)."""
    candidates = {name: case for name, case in result.cases.items() if case.folder is None}
    write(out, result.study, candidates, result.metrics, result.documents["optimization.json"], what)
