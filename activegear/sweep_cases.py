"""The cases of a `sweep` study and how they are run: axes (explicit values, linspace, logspace, or a
sampled design by SALib's Latin-hypercube and Sobol samplers) turned into per-case overrides of the
base study; each case's key (a hash of its resolved study, so that a changed base study never reuses
a result); the store of finished cases (one JSON file per case, written as it finishes, so that a
rerun skips them); and the executors that evaluate chunks of cases (the local process pool of
activegear.parallel, or a dask.distributed cluster). Every case is the `simulate` kind run on the
base study with its overrides: no physics here, and nothing but the case store is written.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from .formats import _jsonable

DESIGNS = ("grid", "latin", "sobol")
EXECUTORS = ("local", "dask")
STATUS_OK, STATUS_FAILED = "ok", "failed"
METRICS_FILE, FAILURE_FILE = "metrics.json", "failure.json"


# ----------------------------------------------------------------------------------------------
# Axes and designs

def axis_values(axis: dict) -> list:
    """The values of a grid axis (validated: exactly one of values, linspace, logspace)."""
    if axis.get("values") is not None:
        return list(axis["values"])
    if axis.get("linspace") is not None:
        lo, hi, n = axis["linspace"]
        return [float(v) for v in np.linspace(lo, hi, int(n))]
    lo, hi, n = axis["logspace"]
    return [float(v) for v in np.geomspace(lo, hi, int(n))]


def design_size(sweep: dict) -> int:
    """How many cases the design makes (without building them): the grid's product, n Latin
    samples, or n·(D + 2) rows of the Saltelli-Sobol design (first-order and total indices)."""
    axes = sweep["axes"]
    if sweep["design"] == "grid":
        return math.prod(len(axis_values(a)) for a in axes)
    if sweep["design"] == "latin":
        return int(sweep["n"])
    return int(sweep["n"]) * (len(axes) + 2)


def sampled_points(sweep: dict) -> np.ndarray:
    """(cases × axes) of the sampled design, from SALib's samplers with the sweep's seed."""
    from activegear.optimize.sensitivity import global_sample, salib_problem  # SALib: checked at validation

    problem = salib_problem([a["key"] for a in sweep["axes"]], [a["bounds"] for a in sweep["axes"]])
    return np.asarray(global_sample(sweep["design"], problem, int(sweep["n"]), int(sweep["seed"])), float)


def case_parameters(sweep: dict) -> list[dict]:
    """Per case, {axis key: value} in the axes' order (the grid's last axis varies fastest)."""
    keys = [a["key"] for a in sweep["axes"]]
    if sweep["design"] == "grid":
        grids = [axis_values(a) for a in sweep["axes"]]
        out = [{}]
        for key, values in zip(keys, grids):
            out = [{**row, key: v} for row in out for v in values]
        return out
    return [dict(zip(keys, map(float, row))) for row in sampled_points(sweep)]


def case_overrides(parameters: dict, tie: list) -> dict:
    """The dotted overrides of one case: its axis values, and every key tied to an axis key set to
    the same value (tie: [[axis key, tied key, ...], ...])."""
    out = dict(parameters)
    for group in tie:
        for key in group[1:]:
            out[key] = parameters[group[0]]
    return out


def label(value) -> str:
    """A value as a CSV cell / plot label (mappings as compact JSON)."""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (dict, list)):
        return json.dumps(_jsonable(value), sort_keys=True, separators=(",", ":"))
    return str(value)


# ----------------------------------------------------------------------------------------------
# Case keys and the store of finished cases

def case_key(resolved: dict) -> str:
    """The key of a case: sha256 of its resolved study (every default filled in, the activegear
    version included) as canonical JSON; 20 hex digits. Two cases with the same key are the same
    simulation; a changed base study, or another version, changes every key."""
    text = json.dumps(_jsonable(resolved), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def read_case(folder: Path, key: str) -> dict | None:
    """A finished case from a store folder (<folder>/<key>/metrics.json or failure.json), or None."""
    for name, status in ((METRICS_FILE, STATUS_OK), (FAILURE_FILE, STATUS_FAILED)):
        path = Path(folder) / key / name
        try:
            with open(path, encoding="utf-8") as f:
                data = json.load(f)
        except (OSError, ValueError):
            continue
        if status == STATUS_OK:
            return {"status": STATUS_OK, "reason": "", "metrics": data}
        if isinstance(data, dict) and data.get("key") == key:
            return {"status": STATUS_FAILED, "reason": str(data.get("reason", "")), "metrics": None}
    return None


def write_case(folder: Path, key: str, outcome: dict) -> None:
    """Write one finished case into a store folder, atomically (a temporary name, then rename: a
    reader never sees half a file, an interrupt leaves the case missing rather than damaged)."""
    target = Path(folder) / key
    target.mkdir(parents=True, exist_ok=True)
    if outcome["status"] == STATUS_OK:
        name, data = METRICS_FILE, outcome["metrics"]
    else:
        name, data = FAILURE_FILE, {"key": key, "status": STATUS_FAILED, "reason": outcome["reason"]}
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=target)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(json.dumps(_jsonable(data), indent=2) + "\n")
        os.replace(tmp, target / name)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


# ----------------------------------------------------------------------------------------------
# Evaluating cases

def evaluate_case(load, base: dict, base_dir: str, overrides: dict) -> dict:
    """One case: the base study with `overrides`, loaded (validated: `load` is
    activegear.loader.load_study, passed in since the loader imports the kinds) and run by the simulate kind,
    exactly as `activegear run` of that study would. A RunFailure (a diverging state, a solver
    failure) is a failed case with its reason, not an error of the sweep. Module-level, so that a
    worker process (local pool or Dask) calls it; the Functions it builds stay in that process's
    caches (models.simulation, the laws' Systems) for the next case."""
    from activegear.models.errors import RunFailure

    from .kinds import simulate
    from .progress import Progress

    study = load(base, overrides=overrides, base_dir=base_dir)
    try:
        result = simulate.run(study, Progress(quiet=True))
    except RunFailure as exc:
        return {"status": STATUS_FAILED, "reason": " ".join(str(exc).split()), "metrics": None}
    return {"status": STATUS_OK, "reason": "", "metrics": result.metrics}


def evaluate_chunk(context, chunk: list) -> list:
    """A task of activegear.parallel.ordered_map: the cases of `chunk` ([(key, overrides)]) one after
    another, each written to the store folder (context[2], when not None) as it finishes."""
    load, base, base_dir, store = context
    out = []
    for key, overrides in chunk:
        outcome = evaluate_case(load, base, base_dir, overrides)
        if store is not None:
            write_case(store, key, outcome)
        out.append(outcome)
    return out


def dask_chunk(load, base: dict, base_dir: str, chunk: list) -> list:
    """A Dask task: the cases of `chunk` evaluated in the worker (nothing written there: the client
    writes each chunk's cases as it arrives, so the workers need not share its file system)."""
    return evaluate_chunk((load, base, base_dir, None), chunk)


def chunks_of(items: list, size: int) -> list[list]:
    return [items[i:i + size] for i in range(0, len(items), size)]


def default_chunk(n_cases: int, workers: int) -> int:
    """Cases per task: about four tasks per worker (load balance), at most 50 cases (a finished
    chunk is a unit of progress)."""
    return max(1, min(50, math.ceil(n_cases / max(1, 4 * workers))))


def run_local(load, base: dict, base_dir: str, pending: list, store, chunk: int | None, on_case) -> dict:
    """Evaluate `pending` ([(key, overrides)]) on the local process pool (activegear.parallel: its
    jobs, forked workers that keep what they built). Returns {key: outcome}."""
    from .parallel import jobs, ordered_map

    size = chunk or default_chunk(len(pending), jobs())
    parts = chunks_of(pending, size)
    results = ordered_map(evaluate_chunk, (load, base, base_dir, store), parts,
                          (lambda i: on_case(len(parts[i]))) if on_case else None)
    return {key: outcome for part, outs in zip(parts, results) for (key, _), outcome in zip(part, outs)}


def run_dask(load, base: dict, base_dir: str, pending: list, store, chunk: int | None, address: str | None,
             on_case, workers: int | None = None) -> tuple[dict, dict]:
    """Evaluate `pending` on a dask.distributed cluster: the scheduler at `address`, or a LocalCluster
    of `workers` single-threaded worker processes (default: activegear.parallel.jobs()). Chunks are
    submitted with Client.map and collected with as_completed; each chunk's cases are written to the
    store as the chunk arrives. Returns ({key: outcome}, a record of the cluster used)."""
    from distributed import Client, LocalCluster, as_completed

    from .parallel import jobs

    began = time.perf_counter()
    cluster = None
    if address:
        client = Client(address, timeout="30s")
    else:
        cluster = LocalCluster(n_workers=workers or jobs(), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
        client = Client(cluster)
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        size = chunk or default_chunk(len(pending), n_workers)
        parts = chunks_of(pending, size)
        started = time.perf_counter()
        futures = client.map(dask_chunk, [load] * len(parts), [base] * len(parts), [base_dir] * len(parts), parts,
                             pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        out = {}
        for future in as_completed(futures):
            i = index[future.key]
            for (key, _), outcome in zip(parts[i], future.result()):
                if store is not None:
                    write_case(store, key, outcome)
                out[key] = outcome
            if on_case:
                on_case(len(parts[i]))
        record = {"executor": "dask", "address": address or "LocalCluster", "workers": n_workers, "chunk": size,
                  "tasks": len(parts), "startup_wall_s": started - began, "wall_s": time.perf_counter() - started}
        return out, record
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ----------------------------------------------------------------------------------------------
# Rows

def metric_value(metrics: dict | None, path: str):
    """The value at a dotted path of a case's metrics.json (None where it has none)."""
    node = metrics
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def flatten(prefix: str, value) -> dict:
    """{dotted path: scalar} of a metric value (a mapping, e.g. per gear, becomes one column per leaf)."""
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(flatten(f"{prefix}.{k}", v))
        return out
    if isinstance(value, (list, tuple)):
        return {prefix: json.dumps(_jsonable(value))}
    return {prefix: value}


def derived(metrics: dict | None) -> dict:
    """Columns every row gets: the largest share of a strut's stroke used (stability.stroke_used,
    1 = the stroke limit) and the largest drop of a tyre's force below its static load, as a
    fraction of it (1 = the tyre unloads fully: lift-off)."""
    if not metrics:
        return {"stroke_used_max": None, "tyre_unloading_max": None}
    used = metric_value(metrics, "stability.stroke_used") or {}
    static = metric_value(metrics, "static.tyre_load") or {}
    minimum = metric_value(metrics, "peaks.tyre_force_min") or {}
    drops = [1.0 - minimum[g] / static[g] for g in static if g in minimum and static[g]]
    return {"stroke_used_max": max(used.values()) if used else None,
            "tyre_unloading_max": max(drops) if drops else None}


def row(index: int, key: str, parameters: dict, outcome: dict, metric_paths: list) -> dict:
    """One line of sweep.csv: case number, key, the axis values, status and reason, the chosen
    metrics (each mapping flattened to its leaves) and the derived columns."""
    out = {"case": index, "key": key}
    out.update({k: v for k, v in parameters.items()})
    out["status"], out["reason"] = outcome["status"], outcome["reason"]
    metrics = outcome["metrics"]
    for path in metric_paths:
        out.update(flatten(path, metric_value(metrics, path)))
    out.update(derived(metrics))
    return out


__all__ = ["DESIGNS", "EXECUTORS", "axis_values", "case_key", "case_overrides", "case_parameters", "design_size",
           "evaluate_case", "read_case", "row", "run_dask", "run_local", "write_case"]
