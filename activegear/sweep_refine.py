"""The edge and the refinement of a grid `sweep` (issue 20): whether the best admissible case lies on
an end of an axis (then the grid does not bracket the optimum); the extension of the axes in log
steps (× or ÷ a factor) while the best sits on an end and the case beyond it is admissible; and the
local NLP from the best point, which is the `optimize_design` kind run on the base study with the
swept aircraft parameters as its decisions (activegear.optimize.nlp through activegear.optimization:
the same NLP, constraints, CVODES re-simulation and record of what holds the optimum).
App logic: no physics here (the verdicts are the cases' own, models.analysis ranks), no file I/O,
and no case is evaluated here: the sweep kind passes the function that runs cases.
"""
from __future__ import annotations

import itertools
import time

from activegear.models.analysis import best_accepted, grid_edge, percent_change

from .schema import StudyError
from .sweep_cases import STATUS_OK, case_overrides

# Sweep metrics the local NLP can minimise, and the name optimize.objectives.METRICS gives each
# (the same quantity: the NLP's a_v on the fixed path against the case's comfort.total.a_v on the
# exact path agree to 1e-9 relative, checked by tests/activegear/test_sweep_refine.py).
LOCAL_METRICS = {"comfort.total.a_v": "a_v"}
OVERRIDES = "aircraft.overrides."
# The NLP keeps the verdict's own limits: no strut beyond its stroke (share ≤ 1) and every tyre in
# contact (−tyre force / static load ≤ 0); the return to equilibrium is judged on the re-simulation.
LOCAL_CONSTRAINTS = {"stroke": 1.0, "tyre_contact": 0.0}


def admissible(row: dict) -> bool:
    """A finished case the verdict accepts (sweep_cases.derived: stable, returns, within the stroke,
    tyres in contact)."""
    return row["status"] == STATUS_OK and bool(row.get("accepted"))


def best_row(rows: list, metric: str) -> dict | None:
    """The admissible row with the lowest `metric` (rejected and failed cases are never a best)."""
    def score(r):
        v = r.get(metric)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
    i = best_accepted([score(r) for r in rows], [admissible(r) for r in rows])
    return None if i is None else rows[i]


def numeric_keys(axes: list, rows: list) -> list:
    """The axes whose values are all numbers (not labelled): the ones with ends."""
    def numeric(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    return [a["key"] for a in axes if not a.get("labels") and all(numeric(r[a["key"]]) for r in rows)]


def edge_record(rows: list, keys: list, metric: str) -> dict | None:
    """The best admissible row of `rows` and, per numeric axis `keys`, where it lies among the rows'
    values of that axis: on_edge "low", "high" or None (inside, or the axis has one value);
    `brackets`: no axis end holds it. None if no row is admissible."""
    best = best_row(rows, metric)
    if best is None:
        return None
    on_edge = {k: grid_edge([r[k] for r in rows], best[k]) for k in keys}
    return {"case": best["case"], "stage": best.get("stage", "grid"), "parameters": {k: best[k] for k in keys},
            "metric": metric, "value": float(best[metric]), "on_edge": on_edge,
            "brackets": not any(on_edge.values()), "rejected_neighbours": rejected_neighbours(rows, keys, best),
            "ranges": {k: [min(r[k] for r in rows), max(r[k] for r in rows)] for k in keys}}


def rejected_neighbours(rows: list, keys: list, best: dict) -> dict:
    """Per axis and side ("low", "high"), the neighbouring case of `best` along that axis (the other
    axes at its values) when it is not admissible: {axis: {side: {case, value, verdict}}}. A best
    inside the grid next to a rejected case may sit on the admissible region's edge."""
    out = {}
    for k in keys:
        line = [r for r in rows if all(r[j] == best[j] for j in keys if j != k)]
        values = sorted({float(r[k]) for r in line})
        i = values.index(float(best[k]))
        for side, j in (("low", i - 1), ("high", i + 1)):
            if 0 <= j < len(values):
                r = next(r for r in line if float(r[k]) == values[j])
                if not admissible(r):
                    out.setdefault(k, {})[side] = {"case": r["case"], "value": values[j],
                                                   "verdict": r.get("verdict") or r.get("reason") or ""}
    return out


# ----------------------------------------------------------------------------------------------
# Extension

def extend(rows: list, keys: list, metric: str, factor: float, max_steps: int, evaluate) -> tuple[list, dict]:
    """Extend the grid beyond the end its best admissible case lies on, one log step (end ÷ factor
    at a low end, × factor at a high end) per axis per step, keeping the grid rectangular (every new
    value with every value of the other axes). `evaluate(parameters list, stage)` runs cases and
    returns (rows, {index in the list: validation error}). An axis stops when the best is inside it,
    when the case one step beyond the best (the other axes at the best's values) is inadmissible
    (its verdict named) or invalid (the base study's message), or after `max_steps`.
    Returns (the new rows, the record)."""
    added, frozen, steps = [], {}, []
    every = list(rows)
    for step in range(1, max_steps + 1):
        best = best_row(every, metric)
        if best is None:
            break
        sides = {k: grid_edge([r[k] for r in every], best[k]) for k in keys}
        moving = {k: s for k, s in sides.items() if s and k not in frozen}
        if not moving:
            break
        values = {k: sorted({float(r[k]) for r in every}) for k in keys}
        new = {k: values[k][0] / factor if s == "low" else values[k][-1] * factor for k, s in moving.items()}
        grids = {k: values[k] + ([new[k]] if k in new else []) for k in keys}
        seen = {tuple(float(r[k]) for k in keys) for r in every}
        combos = [dict(zip(keys, c)) for c in itertools.product(*(grids[k] for k in keys)) if c not in seen]
        made, invalid = evaluate(combos, f"extension {step}")
        for k, value in new.items():
            probe = {**{j: float(best[j]) for j in keys}, k: value}
            at = combos.index(probe)
            found = [r for r in made if all(float(r[j]) == probe[j] for j in keys)]
            if at in invalid:
                frozen[k] = {"reason": "invalid", "at": value, "detail": invalid[at], "step": step}
            elif not found or not admissible(found[0]):
                row = found[0] if found else None
                detail = (row["verdict"] or row["reason"]) if row else "not evaluated"
                frozen[k] = {"reason": "inadmissible", "at": value, "detail": detail, "step": step,
                             "case": row["case"] if row else None}
        steps.append({"step": step, "added": {k: new[k] for k in new}, "sides": moving, "cases": len(made),
                      "invalid": len(invalid)})
        added += made
        every += made
    final = edge_record(every, keys, metric)
    stopped = {}
    for k in keys:  # a frozen axis stopped for its reason, even if the best moved off its end since
        if k in frozen:
            stopped[k] = frozen[k]
        elif final is None:
            stopped[k] = {"reason": "no admissible case"}
        elif not final["on_edge"][k]:
            stopped[k] = {"reason": "interior"}
        else:
            stopped[k] = {"reason": "max_steps", "steps": max_steps}
    return added, {"factor": factor, "max_steps": max_steps, "steps": steps, "stopped": stopped, "best": final}


# ----------------------------------------------------------------------------------------------
# The local NLP

def design_decisions(keys: list, tie: list, design_names: dict) -> tuple[dict, str | None]:
    """{axis key: optimize_design's decision name} of axes `keys` (each `aircraft.overrides.<symbol>`,
    its tied keys too), or ({}, why not)."""
    out = {}
    for key in keys:
        group = [key] + [t for g in tie if g and g[0] == key for t in g[1:]]
        if not all(k.startswith(OVERRIDES) for k in group):
            return {}, (f"{key}: the local NLP varies aircraft parameters only (axes and tied keys "
                        f"{OVERRIDES}<symbol>), got {', '.join(k for k in group if not k.startswith(OVERRIDES))}")
        symbols = {k[len(OVERRIDES):] for k in group}
        names = [n for n, members in design_names.items() if set(members) == symbols]
        if not names:
            return {}, (f"{key}: no strut-design decision sets exactly {', '.join(sorted(symbols))} "
                        "(tie a gear's left and right, e.g. ks2 with ks3)")
        out[key] = names[0]
    return out, None


def local_study(base: dict, decisions: dict, bounds: dict, start: dict, tie: list, metric: str,
                max_iter: int) -> tuple[dict, dict]:
    """The optimize_design study of the local NLP: the base study, its decisions (axis key → name)
    within `bounds` (axis key → [lower, upper]), objective the NLP's name of `metric`, the verdict's
    constraints; its 'study' start is `start` (axis key → value), given as overrides. Returns (the
    study mapping, its overrides)."""
    data = {k: v for k, v in base.items() if k not in ("kind", "name", "description")}
    data.update({"kind": "optimize_design", "name": f"{base.get('name') or 'base'}_refine",
                 "description": "local NLP from the sweep's best admissible case",
                 "optimize": {"objective": {LOCAL_METRICS[metric]: 1.0},
                              "bounds": {decisions[k]: [float(b[0]), float(b[1])] for k, b in bounds.items()},
                              "constraints": dict(LOCAL_CONSTRAINTS), "starts": ["study"], "max_iter": max_iter}})
    return data, case_overrides({k: float(v) for k, v in start.items()}, tie)


def local_nlp(load, base: dict, base_dir: str, rows: list, keys: list, tie: list, metric: str, decisions: dict,
              factor: float, max_iter: int, run_design, progress) -> dict:
    """From the best admissible row of `rows`, the local NLP (`run_design(study, progress)`: the
    optimize_design kind's run). Its box on each axis is the finished cases' range widened by one
    more log step (÷ and × `factor`), so that the constraints, not the grid, bound it; where the
    NLP's study refuses that box on an axis (a stiffness whose static load bottoms the strut), that
    axis falls back to the finished cases' range, then to the admissible cases'. Returns its record:
    decisions with bounds, start and optimum, objective (NLP and CVODES), status, what holds it
    (optimize.holding records) and whether a bound limits it."""
    began = time.perf_counter()
    best = best_row(rows, metric)
    if best is None:
        return {"status": "not run", "reason": "no admissible case to start from"}
    start = {k: float(best[k]) for k in keys}
    finished = [r for r in rows if r["status"] == STATUS_OK]
    accepted = [r for r in rows if admissible(r)]

    def span(subset, k):
        return [min(float(r[k]) for r in subset), max(float(r[k]) for r in subset)]
    options = {k: [[span(finished, k)[0] / factor, span(finished, k)[1] * factor], span(finished, k),
                   span(accepted, k)] for k in keys}
    choice = {k: 0 for k in keys}
    study, refused = None, []
    while True:
        box = {k: options[k][choice[k]] for k in keys}
        data, overrides = local_study(base, decisions, box, start, tie, metric, max_iter)
        try:
            study = load(data, overrides=overrides, base_dir=base_dir)
            break
        except StudyError as exc:
            refused.append({"bounds": box, "errors": [line.split(": ", 1)[-1] for line in exc.lines]})
            named = [k for k in keys if any(f"optimize.bounds.{decisions[k]}" in line for line in exc.lines)]
            movable = [k for k in (named or keys) if choice[k] < len(options[k]) - 1]
            if not movable:
                return {"status": "not run", "reason": "the NLP's study is refused: "
                        + " | ".join("; ".join(r["errors"]) for r in refused), "refused_boxes": refused}
            for k in movable:
                choice[k] += 1
    result = run_design(study, progress)
    doc = result.documents["optimization.json"]
    run = next(iter(doc["solver"]["starts"]), {})
    record = {"start_case": best["case"], "start": start, "bounds": box,
              "box": {k: ("widened", "finished", "admissible")[choice[k]] for k in keys}, "refused_boxes": refused,
              "decisions": dict(decisions), "objective": LOCAL_METRICS[metric], "metric": metric,
              "start_objective": doc["objective"].get("study"), "nlp_objective": doc["nlp_objective"],
              "resimulated_objective": doc["resimulated_objective"], "nlp_relative_gap": doc["nlp_relative_gap"],
              "status": run.get("status", doc["solver"]["status"]), "success": bool(run.get("success")),
              "accepted": doc["parameters"] is not None, "reasons": run.get("reasons", []),
              "iterations": run.get("iterations", 0), "holding": doc["holding"], "bound_limited": doc["bound_limited"],
              "constraints": doc["constraints"], "build_s": doc["solver"]["build_s"],
              "wall_s": time.perf_counter() - began}
    record["optimum"] = None if doc["parameters"] is None else {k: float(doc["parameters"][decisions[k]]) for k in keys}
    return record


def moved(start_row: dict, end_row: dict, keys: list, metric: str, base_value) -> dict:
    """How far the refined optimum `end_row` lies from the grid's best `start_row`: per axis the
    values and their ratio, the metric at both and its % change, and both against the base case."""
    return {"axes": {k: {"from": float(start_row[k]), "to": float(end_row[k]),
                         "ratio": float(end_row[k]) / float(start_row[k]) if float(start_row[k]) else None}
                     for k in keys},
            "metric": metric, "from": start_row.get(metric), "to": end_row.get(metric),
            "change_pct": percent_change(end_row.get(metric), start_row.get(metric)),
            "from_vs_base_pct": percent_change(start_row.get(metric), base_value),
            "to_vs_base_pct": percent_change(end_row.get(metric), base_value)}


__all__ = ["LOCAL_METRICS", "admissible", "best_row", "design_decisions", "edge_record", "extend", "local_nlp",
           "moved", "numeric_keys"]
