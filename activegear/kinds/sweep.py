"""`sweep`: a base `simulate` study run over a set of cases, each the base with some numeric keys
overridden (`aircraft.overrides.ks2`, `runway.speed`, a gain, …): a grid of explicit values,
linspace or logspace ranges, or a sampled design (Latin hypercube, Sobol) with bounds and a seed.
Every case is validated by the base study's own validation before anything runs; each one's
metrics become one row of sweep.csv; a case that fails to run (RunFailure) is a row with its reason.
Finished cases are kept as they finish (activegear.sweep_cases), so that a rerun into the same
--out computes only the missing ones. Every grid says where its best admissible case lies (an axis
end: the grid does not bracket the optimum); `refine:` extends the axes beyond that end and runs a
local NLP from the best (activegear.sweep_refine). docs/sweep.md is the reference of every key.
"""
from __future__ import annotations

import importlib.util
import math
import time
from pathlib import Path

from .. import report_sweep
from .. import sweep_cases as S
from .. import sweep_refine as R
from ..results import StudyResult
from ..schema import Checker, Choice, Flag, Integer, ListOf, Number, Section, Spec, StudyError, Text, _describe_type, \
    read_yaml, short_repr
from ..study import COMMON_FIELDS, MAX_SIMULATED_SAMPLES
from . import optimize_design
from .kind import Kind

DEFAULT_METRICS = ["rms.bounce_acc", "rms.pitch_acc", "comfort.total.a_v", "peaks.bounce_acc_abs_max",
                   "stability.stroke_used", "peaks.tyre_force_min"]
# the top-level keys of a simulate case's metrics.json a metric path may start with
METRIC_ROOTS = ("windows", "rms", "mean", "peaks", "lift_off", "comfort", "static", "modes", "runway", "gear",
                "stability", "solver", "reproduction", "variability")
MAX_CASES = 2000
# A LocalCluster of more worker processes than this is a typo, not a machine (each is a Python
# process with its own compiled blocks, ~0.3 GB): refused at validation.
MAX_WORKERS = 256
# Log steps beyond an axis end: factor 2 over 20 steps is a factor of 1e6, beyond any physical range.
MAX_EXTENSION_STEPS = 20
MAX_ERROR_LINES = 5  # case validation: at most this many distinct errors are listed
UNSWEPT_ROOTS = ("kind", "name", "description", "activegear_version")


class AnyValue(Spec):
    """Any YAML value (an explicit axis value may be a number, a string or a whole mapping)."""


class OptionalSection(Section):
    """A section that is off when absent (or null): None; given (even as {}), its keys with their
    defaults."""

    def check(self, checker, key, value):
        return None if value is None else super().check(checker, key, value)


class BaseSpec(Spec):
    """The base study: a path to a simulate study file (relative to the sweep file) or a mapping."""

    def check(self, checker, key, value):
        if not isinstance(value, (str, dict)):
            checker.error(key, f"expected the path of a simulate study file or a mapping, got "
                               f"{_describe_type(value)} {short_repr(value)}")
            return None
        return value


AXIS = Section(fields={
    "key": Text(doc="dotted key of the base study (e.g. aircraft.overrides.ks2, runway.speed)"),
    "values": ListOf(None, item=AnyValue(), doc="explicit values (grid design)"),
    "linspace": ListOf(None, item=Number(), doc="[lo, hi, n]: n values evenly spaced (grid design)"),
    "logspace": ListOf(None, item=Number(), doc="[lo, hi, n]: n values evenly spaced in log, lo > 0 (grid design)"),
    "bounds": ListOf(None, item=Number(), doc="[lo, hi]: the range of a sampled design (latin, sobol)"),
    "labels": ListOf(None, item=Text(), doc="names of explicit values in sweep.csv and figures"),
})
FIELDS = {
    "base": BaseSpec(doc="the base study: a simulate study file's path, or its content as a mapping"),
    "sweep": Section(fields={
        "axes": ListOf(item=AXIS, min_length=1),
        "design": Choice("grid", options=S.DESIGNS),
        "n": Integer(None, ge=1, doc="latin: samples; sobol: base samples N (a power of 2), N·(D + 2) cases"),
        "seed": Integer(1, ge=0, doc="seed of a sampled design"),
        "tie": ListOf([], item=ListOf(item=Text(), min_length=2),
                      doc="[[axis key, tied key, ...]]: tied keys take the axis key's value"),
        "metrics": ListOf(DEFAULT_METRICS, item=Text(), min_length=1,
                          doc="dotted paths into each case's metrics.json (mappings give one column per leaf)"),
        "max_cases": Integer(MAX_CASES, ge=1, doc="more cases than this is refused (raise it with --set)"),
        "executor": Choice("local", options=S.EXECUTORS),
        "address": Text(None, doc="dask: the scheduler's address (tcp://host:8786); default a LocalCluster"),
        "workers": Integer(None, ge=1, le=MAX_WORKERS, doc="dask LocalCluster: worker processes; default the jobs (--jobs)"),
        "worker_timeout": Number(S.NO_WORKER_S, gt=0, le=86400.0, unit="s",
                                 doc="dask: with no worker alive this long, the sweep ends (exit 1; finished cases kept)"),
        "chunk": Integer(None, ge=1, doc="cases per task; default about four tasks per worker, at most 50"),
    }),
    "refine": OptionalSection(None, doc="grid only: find the edge (docs/sweep.md §1.4); absent: off", fields={
        "metric": Text("comfort.total.a_v", doc="the scalar metric minimised (one of sweep.metrics)"),
        "extend": Section(fields={
            "max_steps": Integer(4, ge=0, le=MAX_EXTENSION_STEPS, doc="at most this many log steps beyond an axis end (0: no extension)"),
            "factor": Number(2.0, gt=1, doc="each step: the end value ÷ factor (low end) or × factor (high end)"),
        }),
        "local": Flag(True, doc="then a local NLP from the best case (axes of aircraft.overrides only)"),
        "max_iter": Integer(60, ge=1, doc="the local NLP's IPOPT iterations"),
    }),
}


def _defaults() -> dict:
    checker = Checker("<defaults>")
    out = {}
    for name in ("aircraft", "runway", "simulation", "windows", "settling", "variability"):
        spec = COMMON_FIELDS[name]
        out[name] = spec.check(checker, name, spec.default if not isinstance(spec, Section) else {})
    return out


def _check_axes(sweep: dict, checker: Checker) -> bool:
    ok = True
    design = sweep["design"]
    keys = []
    for i, axis in enumerate(sweep["axes"]):
        at = f"sweep.axes[{i}]"
        if axis is None or axis.get("key") is None:
            ok = False
            continue
        key = axis["key"]
        parts = key.split(".")
        if any(not p for p in parts) or parts[0] in UNSWEPT_ROOTS:
            checker.error(f"{at}.key", f"must be a dotted key of the base study other than "
                                       f"{', '.join(UNSWEPT_ROOTS)}, got {short_repr(key)}")
            ok = False
        if key in keys:
            checker.error(f"{at}.key", f"{key} is swept twice (axes {keys.index(key)} and {i})")
            ok = False
        keys.append(key)
        given = [f for f in ("values", "linspace", "logspace", "bounds") if axis.get(f) is not None]
        allowed = ("values", "linspace", "logspace") if design == "grid" else ("bounds",)
        if len(given) != 1 or given[0] not in allowed:
            checker.error(at, f"{key}: give exactly one of {', '.join(allowed)} for design {design} "
                              f"(got {', '.join(given) or 'none'})")
            ok = False
            continue
        form = given[0]
        value = axis[form]
        if form == "values":
            if not value:
                checker.error(f"{at}.values", f"{key}: empty (no values to sweep)")
                ok = False
            elif len({S.label(v) for v in value}) != len(value):
                checker.error(f"{at}.values", f"{key}: a value is repeated ({short_repr(value)})")
                ok = False
            if axis.get("labels") is not None and len(axis["labels"]) != len(value):
                checker.error(f"{at}.labels", f"{key}: {len(axis['labels'])} labels for {len(value)} values")
                ok = False
            continue
        if axis.get("labels") is not None:
            checker.error(f"{at}.labels", f"{key}: labels name explicit values only")
            ok = False
        if any(v is None for v in value):
            ok = False
            continue
        if form in ("linspace", "logspace"):
            if len(value) != 3:
                checker.error(f"{at}.{form}", f"{key}: expected [lo, hi, n], got {short_repr(value)}")
                ok = False
                continue
            lo, hi, n = value
            if n != int(n) or n < 1:
                checker.error(f"{at}.{form}", f"{key}: n must be a whole number >= 1 (an empty range has no "
                                              f"cases), got {n:g}")
                ok = False
            elif lo > hi:
                checker.error(f"{at}.{form}", f"{key}: lower {lo:g} > upper {hi:g}")
                ok = False
            elif lo == hi and n > 1:
                checker.error(f"{at}.{form}", f"{key}: lower = upper = {lo:g} with n = {n:g} gives {n:g} "
                                              "identical cases (an empty range)")
                ok = False
            elif form == "logspace" and lo <= 0:
                checker.error(f"{at}.logspace", f"{key}: lower must be > 0 for a log range, got {lo:g}")
                ok = False
        else:
            if len(value) != 2:
                checker.error(f"{at}.bounds", f"{key}: expected [lo, hi], got {short_repr(value)}")
                ok = False
            elif value[0] > value[1]:
                checker.error(f"{at}.bounds", f"{key}: lower {value[0]:g} > upper {value[1]:g}")
                ok = False
            elif value[0] == value[1]:
                checker.error(f"{at}.bounds", f"{key}: lower = upper = {value[0]:g} (an empty range)")
                ok = False
    if design != "grid":
        if sweep["n"] is None:
            checker.error("sweep.n", f"design {design} needs n (its number of samples)")
            ok = False
        elif design == "sobol" and sweep["n"] & (sweep["n"] - 1):
            checker.error("sweep.n", f"the Sobol design needs a power of 2, got {sweep['n']}")
            ok = False
        if importlib.util.find_spec("SALib") is None:
            checker.error("sweep.design", f"{design} needs SALib (pip install 'activegear[sensitivity]')")
            ok = False
    elif sweep["n"] is not None:
        checker.error("sweep.n", "has no effect on a grid design (its cases are the product of the axes)")
        ok = False
    for g, group in enumerate(sweep["tie"] or []):
        if group is None or any(k is None for k in group):
            ok = False
            continue
        if group[0] not in keys:
            checker.error(f"sweep.tie[{g}]", f"its first key {group[0]} must be an axis key "
                                             f"(axes: {', '.join(k for k in keys if k)})")
            ok = False
        for k in group[1:]:
            if k in keys:
                checker.error(f"sweep.tie[{g}]", f"{k} is an axis itself; a tied key follows an axis")
                ok = False
    return ok


def _check_metrics(sweep: dict, checker: Checker) -> None:
    for i, path in enumerate(sweep["metrics"] or []):
        if path is None:
            continue
        root = path.split(".")[0]
        if root not in METRIC_ROOTS:
            checker.error(f"sweep.metrics[{i}]", f"{short_repr(path)} is not a path into a case's metrics.json "
                                                 f"(its top-level keys: {', '.join(METRIC_ROOTS)})")


def _load_base(data: dict, checker: Checker, load_study):
    """The base study's content (a mapping) and the folder its files are looked for in."""
    base = data["base"]
    if isinstance(base, str):
        path = Path(base) if Path(base).is_absolute() else Path(checker.base_dir) / base
        inner = Checker(str(path))
        try:
            raw = read_yaml(path, inner)
        except StudyError as exc:
            for line in exc.lines:
                checker.error("base", line)
            return None, None
        folder = path.parent
    else:
        raw, folder = dict(base), Path(checker.base_dir)
    if raw.get("kind") != "simulate":
        checker.error("base.kind", f"the base of a sweep must be a simulate study, got {short_repr(raw.get('kind'))}")
        return None, None
    try:
        study = load_study(raw, base_dir=folder)
    except StudyError as exc:
        for line in exc.lines:  # an inline base's lines name the loader's source for a mapping first: dropped
            checker.error("base", line.split(": ", 1)[-1] if isinstance(base, dict) else line)
        return None, None
    return raw, (folder, study)


def prepare(data: dict, parameters, checker) -> dict:
    load_study = checker.loader  # activegear.loader.load_study, set by it (a kind does not import it)
    defaults = _defaults()
    for name, default in defaults.items():
        if data.get(name) != default:
            checker.error(name, f"belongs in the base study: a sweep runs the base study's own {name} "
                                f"(set it there, or sweep it as an axis: key {name}.…)")
    sweep = data["sweep"]
    if data["base"] is None or sweep is None or sweep.get("axes") is None:
        return {}
    raw, loaded = _load_base(data, checker, load_study)
    axes_ok = _check_axes(sweep, checker)
    _check_metrics(sweep, checker)
    if sweep["executor"] == "dask" and importlib.util.find_spec("distributed") is None:
        checker.error("sweep.executor", "dask needs dask.distributed (pip install 'activegear[dask]')")
    if sweep["address"] is not None and not S.dask_address_ok(sweep["address"]):
        checker.error("sweep.address", f"{short_repr(sweep['address'])} is not a scheduler address (allowed: "
                                       "tcp://host:port, tls://host:port, or host:port)")
    if sweep["executor"] == "local" and (sweep["address"] is not None or sweep["workers"] is not None):
        checker.error("sweep.address" if sweep["address"] is not None else "sweep.workers",
                      "acts only with executor: dask")
    if raw is None or not axes_ok:
        return {}
    folder, base_study = loaded
    refine = _check_refine(data, raw, folder, checker, load_study)
    n_cases = S.design_size(sweep)
    if n_cases > sweep["max_cases"]:
        checker.error("sweep.max_cases", f"the sweep has {n_cases} cases, more than max_cases {sweep['max_cases']}; "
                                         f"confirm with --set sweep.max_cases={n_cases}")
        return {}
    samples = (base_study.grid.n_intervals + 1.0) * (1 + base_study.data["variability"]["seeds"])
    if refine:  # the most the extension can add: every axis extended at every step
        n_cases = math.prod(S.axis_length(a) + data["refine"]["extend"]["max_steps"] for a in sweep["axes"])
    if n_cases * samples > MAX_SIMULATED_SAMPLES:
        checker.error("sweep.axes", f"{n_cases} cases of {samples:.3g} output samples each is "
                                    f"{n_cases * samples:.3g} in all; the limit is {MAX_SIMULATED_SAMPLES:.3g} "
                                    f"(fewer cases, or a shorter base study)")
        return {}
    cases, errors, failing = [], {}, 0
    keys = [a["key"] for a in sweep["axes"]]
    for index, params in enumerate(S.case_parameters(sweep)):
        overrides = S.case_overrides(params, sweep["tie"] or [])
        try:
            case = load_study(raw, overrides=overrides, base_dir=folder)
        except StudyError as exc:
            failing += 1
            for line in exc.lines:
                rest = line.split(": ", 1)[1] if ": " in line else line
                where = _axis_of(rest, keys, sweep["tie"] or [])
                values = ", ".join(f"{k} = {S.label(v)}" for k, v in params.items())
                errors.setdefault(rest, (where, f"case {index} ({values}) fails the base study's validation: {rest}"))
            continue
        cases.append({"index": index, "parameters": params, "overrides": overrides, "key": S.case_key(case.data)})
    for where, message in list(errors.values())[:MAX_ERROR_LINES]:
        checker.error(where, message)
    if len(errors) > MAX_ERROR_LINES:
        checker.error("sweep.axes", f"… {failing} case(s) fail the base study's validation in all "
                                    f"({len(errors)} distinct errors)")
    if errors:
        return {}
    data["base"] = raw  # study.yaml holds the base it ran, so that it can be run again as it is
    return {"sweep": {"load": load_study, "base": raw, "base_dir": str(folder), "cases": cases,
                      "base_key": S.case_key(base_study.data), "base_name": base_study.name,
                      "refine": refine or None}}


def _check_refine(data: dict, raw: dict, folder, checker, load_study) -> dict | None:
    """The `refine:` section's cross-field checks (each error on its key); {"decisions": {axis key:
    optimize_design decision}} when it is on and valid, else None."""
    refine, sweep = data.get("refine"), data["sweep"]
    if refine is None:
        return None
    ok = True
    if sweep["design"] != "grid":
        checker.error("refine", f"refines a grid design only (its axes have ends), got design {sweep['design']}")
        return None
    metric = refine["metric"]
    if metric is not None and metric not in (sweep["metrics"] or []):
        checker.error("refine.metric", f"{short_repr(metric)} must be one of sweep.metrics "
                                       f"({', '.join(m for m in sweep['metrics'] or [] if m)})")
        ok = False
    keys = []
    for i, axis in enumerate(sweep["axes"]):
        values = S.axis_values(axis)
        if axis.get("labels") or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            checker.error(f"sweep.axes[{i}]", f"{axis['key']}: refine needs numeric axes (an axis with ends), "
                                              "got explicit non-numeric or labelled values")
            ok = False
        elif min(values) <= 0:
            checker.error(f"sweep.axes[{i}]", f"{axis['key']}: refine extends in log steps and needs values > 0, "
                                              f"got {min(values):g}")
            ok = False
        keys.append(axis["key"])
    decisions = {}
    if ok and refine["local"]:
        if metric not in R.LOCAL_METRICS:
            checker.error("refine.metric", f"the local NLP minimises {', '.join(R.LOCAL_METRICS)} "
                                           f"(got {short_repr(metric)}); or set refine.local: false")
            return None
        decisions, why = R.design_decisions(keys, sweep["tie"] or [], optimize_design.design_names())
        if why:
            checker.error("refine.local", why + "; or set refine.local: false")
            return None
        # the NLP's study over the grid's own box, validated now (the run's box is the extended grid's)
        grid_box = {a["key"]: [min(S.axis_values(a)), max(S.axis_values(a))] for a in sweep["axes"]}
        study, overrides = R.local_study(raw, decisions, grid_box, {k: b[0] for k, b in grid_box.items()},
                                         sweep["tie"] or [], metric, refine["max_iter"])
        try:
            load_study(study, overrides=overrides, base_dir=folder)
        except StudyError as exc:
            for line in exc.lines[:MAX_ERROR_LINES]:
                checker.error("refine.local", "the local NLP over the grid's box is refused: "
                                              + line.split(": ", 1)[-1])
            return None
    return {"decisions": decisions, "keys": keys} if ok else None


def _axis_of(message: str, keys: list, tie: list) -> str:
    """The axis a case's error belongs to: the one whose key (or a key tied to it) starts it."""
    for i, key in enumerate(keys):
        tied = [g[1:] for g in tie if g and g[0] == key]
        for k in [key] + [t for group in tied for t in group]:
            if message.startswith(k + ":") or message.startswith(k + "."):
                return f"sweep.axes[{i}]"
    return "sweep.axes"


def own_runways(data: dict) -> bool:
    """A sweep runs on its base study's runway, not on a top-level one."""
    return True


def run(study, progress, resume: dict | None = None) -> StudyResult:
    """Run every case not found finished in the store (`resume`: {"journal": folder written as cases
    finish, "previous": an earlier run's folder whose cases/ are reused}; the runner passes it as
    study.built["resume"]; without one every case runs and nothing is written)."""
    built = study.built["sweep"]
    sweep = study.data["sweep"]
    resume = resume if resume is not None else study.built.get("resume") or {}
    journal, previous = resume.get("journal"), resume.get("previous")
    began = time.perf_counter()

    mismatched: list = []  # stored cases that did not match their digest: recomputed, and said so
    # where each case's files already stand, verified (read back with their digest) or written by
    # this run: `write` copies them rather than serialise the metrics again (≈ 8 ms a case)
    sources: dict = {}

    def stored(key: str):
        for folder in (journal, None if previous is None else Path(previous) / "cases"):
            if folder is not None:
                found = S.read_case(folder, key, mismatched)
                if found is not None:
                    sources[key] = Path(folder) / key
                    return found
        return None

    base_outcome = stored(built["base_key"])
    base_reused = base_outcome is not None
    if base_outcome is None:
        base_outcome = S.evaluate_case(built["load"], built["base"], built["base_dir"], {})
    if base_outcome["status"] != S.STATUS_OK:
        from activegear.models.errors import RunFailure

        raise RunFailure(f"the base study (the reference point of the sweep) failed: {base_outcome['reason']}")
    for i, path in enumerate(sweep["metrics"]):
        if S.metric_value(base_outcome["metrics"], path) is None:
            # bad input (exit 2): checked before anything is kept, so no journal is left beside --out
            raise StudyError([f"{study.path}: sweep.metrics[{i}]: {path!r} is not in the base case's metrics.json"])
    if journal is not None and not base_reused:
        S.write_case(journal, built["base_key"], base_outcome)
        sources[built["base_key"]] = Path(journal) / built["base_key"]
    progress.stage(f"base case {'reused' if base_reused else 'simulated'} ({built['base_name']})")

    outcomes, pending, queued = {}, [], set()
    for case in built["cases"]:
        found = outcomes.get(case["key"]) or stored(case["key"])
        if found is not None:
            outcomes[case["key"]] = found
        elif case["key"] not in queued:
            queued.add(case["key"])
            pending.append((case["key"], case["overrides"]))
    reused = len(outcomes)
    if reused:
        progress.stage(f"{reused} of {len(built['cases'])} case(s) found finished in the output folder")
    if mismatched:
        progress.stage(f"{len(mismatched)} stored case(s) did not match their digest and are recomputed "
                       f"(first: {mismatched[0]})")
    record = {"executor": sweep["executor"]}

    def compute(pending: list, title: str) -> dict:
        """Evaluate `pending` [(key, overrides)] on the sweep's executor (the same machinery for the
        grid, its extension and the refined point: each worker keeps the Functions it built)."""
        if not pending:
            return {}
        bar = progress.counter(len(pending), f"{title} ({sweep['executor']})")
        on_case = lambda n: [bar() for _ in range(n)]  # noqa: E731
        if sweep["executor"] == "dask":
            done, used = S.run_dask(built["load"], built["base"], built["base_dir"], pending, journal, sweep["chunk"],
                                    sweep["address"], on_case, sweep["workers"], sweep["worker_timeout"])
            record.update(used)
            return done
        from ..parallel import jobs

        record.update({"jobs": max(record.get("jobs", 0), min(jobs(), len(pending)))})
        return S.run_local(built["load"], built["base"], built["base_dir"], pending, journal, sweep["chunk"], on_case)

    def computed(done: dict) -> dict:
        """`done`, with each case's journal copy noted as its source (the executors write every
        finished case into the journal when there is one)."""
        if journal is not None:
            sources.update({key: Path(journal) / key for key in done})
        return done

    started = time.perf_counter()
    done = computed(compute(pending, "sweep cases"))
    wall = time.perf_counter() - started
    outcomes.update(done)
    names = {a["key"]: {S.label(v): n for v, n in zip(a["values"], a["labels"])}
             for a in sweep["axes"] if a["labels"]}  # a labelled axis's rows hold its labels
    rows = [S.row(c["index"], c["key"],
                  {k: names[k][S.label(v)] if k in names else v for k, v in c["parameters"].items()},
                  outcomes[c["key"]], sweep["metrics"]) for c in built["cases"]]
    base_row = S.row(-1, built["base_key"], {}, base_outcome, sweep["metrics"])
    failed = [r for r in rows if r["status"] != S.STATUS_OK]
    metric = report_sweep.comfort_column(rows + [base_row], sweep["metrics"]) if study.data.get("refine") is None \
        else study.data["refine"]["metric"]
    edge = R.edge_record(rows, R.numeric_keys(sweep["axes"], rows), metric) if sweep["design"] == "grid" else None
    summary = {"design": sweep["design"], "axes": [a["key"] for a in sweep["axes"]], "tie": sweep["tie"],
               "metrics": sweep["metrics"], "cases": len(rows), "ok": len(rows) - len(failed), "failed": len(failed),
               "rejected": sum(1 for r in rows if r["status"] == S.STATUS_OK and not r["accepted"]),
               "reused": reused, "computed": len(pending), "base_reused": base_reused,
               "wall_s": wall, "total_wall_s": time.perf_counter() - began, "execution": record,
               "failures": [{"case": r["case"], "reason": r["reason"]} for r in failed[:20]],
               "best": edge, "refine": None,
               # stored cases found changed (not their digest, or computed for another case): recomputed
               "store_mismatches": {"count": len(mismatched), "first": mismatched[:20]}}
    progress.stage(f"{len(pending)} case(s) simulated in {wall:.2f} s, {reused} reused, {len(failed)} failed")
    extra = []
    if built.get("refine") and any(r["status"] == S.STATUS_OK for r in rows):
        extra, summary["refine"] = _refine(study, built, rows, base_row, outcomes, stored, compute, progress)
    summary["total_wall_s"] = time.perf_counter() - began
    metrics = {**base_outcome["metrics"], "study": study.name, "kind": "sweep", "base_case": base_row,
               "sweep": summary}
    code = 0 if len(failed) < len(rows) else 1
    if code:
        progress.always("error: every case of the sweep failed (sweep.csv lists their reasons)")
    keys = dict.fromkeys([c["key"] for c in built["cases"]] + [r["key"] for r in extra])
    context = {"rows": rows, "extra_rows": extra, "base_row": base_row, "outcomes": {k: outcomes[k] for k in keys},
               "base_key": built["base_key"], "base_outcome": base_outcome, "axes": sweep["axes"],
               "design": sweep["design"], "metric": metric, "sources": sources}
    return StudyResult(study.data, "sweep", code, metrics, {}, write, context=context)


def _refine(study, built: dict, rows: list, base_row: dict, outcomes: dict, stored, compute, progress) -> tuple:
    """The extension and the local NLP of `refine:` (activegear.sweep_refine); the new cases run on
    the sweep's executor and are kept in the case store like the grid's. Returns (their rows, the
    summary's `refine` record)."""
    sweep, settings = study.data["sweep"], study.data["refine"]
    tie, metric, keys = sweep["tie"] or [], settings["metric"], built["refine"]["keys"]
    began = time.perf_counter()
    counter = [len(rows)]

    def evaluate(combos: list, stage: str) -> tuple[list, dict]:
        cases, invalid = [], {}
        for i, params in enumerate(combos):
            overrides = S.case_overrides(params, tie)
            try:
                case = built["load"](built["base"], overrides=overrides, base_dir=built["base_dir"])
            except StudyError as exc:
                invalid[i] = "; ".join(line.split(": ", 1)[-1] for line in exc.lines)
                continue
            cases.append((params, overrides, S.case_key(case.data)))
        pending = []
        for _, overrides, key in cases:
            found = outcomes.get(key) or stored(key)
            if found is not None:
                outcomes[key] = found
            elif all(key != k for k, _ in pending):
                pending.append((key, overrides))
        outcomes.update(compute(pending, stage))
        made = []
        for params, _, key in cases:
            row = S.row(counter[0], key, params, outcomes[key], sweep["metrics"])
            row["stage"] = stage
            counter[0] += 1
            made.append(row)
        return made, invalid

    for r in rows:
        r["stage"] = "grid"
    extend = settings["extend"]
    added, extension = R.extend(rows, keys, metric, extend["factor"], extend["max_steps"], evaluate)
    progress.stage(f"extension: {len(extension['steps'])} step(s), {len(added)} case(s); "
                   + "; ".join(f"{k}: {v['reason']}" for k, v in extension["stopped"].items()))
    every = rows + added
    record = {"metric": metric, "extension": extension, "extension_cases": len(added), "local": None,
              "refined": None, "moved": None}
    extra = list(added)
    if settings["local"]:
        local = R.local_nlp(built["load"], built["base"], built["base_dir"], every, keys, tie, metric,
                            built["refine"]["decisions"], extend["factor"], settings["max_iter"], optimize_design.run,
                            progress)
        record["local"] = local
        if local.get("optimum"):
            made, invalid = evaluate([local["optimum"]], "refined")
            if made:
                refined = made[0]
                extra += made
                record["refined"] = {"case": refined["case"], "parameters": local["optimum"],
                                     "value": refined.get(metric), "accepted": R.admissible(refined),
                                     "verdict": refined["verdict"] or refined["reason"]}
                grid_best = R.best_row(rows, metric)
                record["moved"] = {"from_grid_best": R.moved(grid_best, refined, keys, metric, base_row.get(metric)),
                                   "from_extended_best": R.moved(R.best_row(every, metric), refined, keys, metric,
                                                                 base_row.get(metric))}
            else:
                record["refined"] = {"parameters": local["optimum"], "invalid": list(invalid.values())}
        progress.stage(f"local NLP: {local['status']}"
                       + (f", {metric} {local['resimulated_objective']:.5g}" if local.get("resimulated_objective")
                          else ""))
    record["wall_s"] = time.perf_counter() - began
    return extra, record


def write(out: Path, result: StudyResult) -> None:
    """sweep.csv, cases/<key>/metrics.json (or failure.json) of every case and the base, report.md
    and figures/ (activegear.report_sweep)."""
    ctx = result.context
    sources = ctx.get("sources") or {}
    for key, outcome in {**ctx["outcomes"], ctx["base_key"]: ctx["base_outcome"]}.items():
        if not S.copy_case(sources.get(key), out / "cases", key):
            S.write_case(out / "cases", key, outcome)
    report_sweep.write_sweep_csv(out / "sweep.csv", ctx["rows"] + ctx.get("extra_rows", []),
                                 [a["key"] for a in ctx["axes"]])
    report_sweep.write_sweep_report(out, result)


KIND = Kind("sweep", FIELDS, prepare, run, "a base simulate study over a grid or sampled design of its keys",
            own_runways=own_runways)
