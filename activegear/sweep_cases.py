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
# Dask: how long to wait for the scheduler, how often a lost worker's task is retried, how long a
# sweep waits with no worker alive before it ends (exit 1, finished cases kept), and the poll.
CONNECT_TIMEOUT_S = 10.0
TASK_RETRIES = 2
NO_WORKER_S = 60.0
POLL_S = 1.0
# Beside each stored case: the key it was computed for and the sha256 of the file's bytes, so that a
# case file copied over another's, edited or emptied is found out and recomputed, never read.
DIGEST_FILE = "digest.json"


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


def axis_length(axis: dict) -> int:
    """How many values a grid axis has, by arithmetic on its settings (nothing materialised: a
    linspace of n = 1e9 is counted, not built)."""
    if axis.get("values") is not None:
        return len(axis["values"])
    return int((axis.get("linspace") or axis.get("logspace"))[2])


def design_size(sweep: dict) -> int:
    """How many cases the design makes (without building them): the grid's product, n Latin
    samples, or n·(D + 2) rows of the Saltelli-Sobol design (first-order and total indices)."""
    axes = sweep["axes"]
    if sweep["design"] == "grid":
        return math.prod(axis_length(a) for a in axes)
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


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def read_case(folder: Path, key: str, problems: list | None = None) -> dict | None:
    """A finished case from a store folder (<folder>/<key>/metrics.json or failure.json), or None
    when it is not there or does not match its digest (DIGEST_FILE: the key it was computed for and
    the sha256 of the file): then the case is recomputed, and `problems` (when given) gets one line
    saying why."""
    case = Path(folder) / key
    try:
        digest = json.loads((case / DIGEST_FILE).read_text(encoding="utf-8"))
    except FileNotFoundError:
        if problems is not None and any((case / n).exists() for n in (METRICS_FILE, FAILURE_FILE)):
            problems.append(f"{case}: no {DIGEST_FILE} beside the stored case")
        return None
    except (OSError, ValueError):
        if problems is not None:
            problems.append(f"{case}: {DIGEST_FILE} is not readable JSON")
        return None
    name = digest.get("file") if isinstance(digest, dict) else None
    if name not in (METRICS_FILE, FAILURE_FILE):
        if problems is not None:
            problems.append(f"{case}: {DIGEST_FILE} names no case file")
        return None
    if digest.get("key") != key:
        if problems is not None:
            problems.append(f"{case}: computed for the case {str(digest.get('key'))[:20]!r}, not this one")
        return None
    try:
        raw = (case / name).read_bytes()
    except OSError:
        if problems is not None:
            problems.append(f"{case}: {name} is missing")
        return None
    if _sha256(raw) != digest.get("sha256"):
        if problems is not None:
            problems.append(f"{case}: {name} does not match its digest (changed after it was written)")
        return None
    try:
        data = json.loads(raw.decode("utf-8"))
    except ValueError:
        if problems is not None:
            problems.append(f"{case}: {name} is not JSON")
        return None
    if name == METRICS_FILE:
        return {"status": STATUS_OK, "reason": "", "metrics": data}
    return {"status": STATUS_FAILED, "reason": str(data.get("reason", "")), "metrics": None}


def _write_atomically(target: Path, name: str, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=target)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, target / name)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def copy_case(source: Path | None, folder: Path, key: str) -> bool:
    """Put a stored case's files (its metrics.json or failure.json, then its digest, last) from
    `source` into the store folder `folder`: a hard link where the file system allows one (no bytes
    copied: ≈ 0.1 ms a case against ≈ 2.5 ms for reading and writing both files; every writer here
    replaces a case file whole under a new name, never in place, so the two names never diverge),
    else a byte-for-byte copy. False (nothing put) when there is no source or its files are gone,
    so that the caller writes the case instead."""
    if source is None:
        return False
    source = Path(source)
    digest = source / DIGEST_FILE
    try:
        name = json.loads(digest.read_text(encoding="utf-8"))["file"]
        if name not in (METRICS_FILE, FAILURE_FILE) or not (source / name).is_file():
            return False
    except (OSError, ValueError, KeyError, TypeError):
        return False
    target = Path(folder) / key
    target.mkdir(parents=True, exist_ok=True)
    for file_name in (name, DIGEST_FILE):
        try:
            os.link(source / file_name, target / file_name)
        except FileExistsError:
            (target / file_name).unlink()
            os.link(source / file_name, target / file_name)
        except OSError:  # no hard links here (another file system, FAT, a restricted mount): copy
            try:
                (target / file_name).write_bytes((source / file_name).read_bytes())
            except OSError:
                return False
    return True


def write_case(folder: Path, key: str, outcome: dict) -> None:
    """Write one finished case into a store folder, atomically (a temporary name, then rename: a
    reader never sees half a file, an interrupt leaves the case missing rather than damaged), then
    its digest (DIGEST_FILE), last: a case without a matching digest is not read."""
    target = Path(folder) / key
    target.mkdir(parents=True, exist_ok=True)
    if outcome["status"] == STATUS_OK:
        name, data = METRICS_FILE, outcome["metrics"]
    else:
        name, data = FAILURE_FILE, {"key": key, "status": STATUS_FAILED, "reason": outcome["reason"]}
    # one line, not indented: the indenting encoder is pure Python (1.8 ms a case against 0.9 ms for
    # the C one), and a case file is read by programs (sweep.csv is the table people read)
    text = json.dumps(_jsonable(data)) + "\n"
    _write_atomically(target, name, text)
    _write_atomically(target, DIGEST_FILE, json.dumps({"key": key, "file": name,
                                                       "sha256": _sha256(text.encode("utf-8"))}) + "\n")


# ----------------------------------------------------------------------------------------------
# Evaluating cases

def evaluate_case(load, base: dict, base_dir: str, overrides: dict) -> dict:
    """One case: the base study with `overrides`, loaded (validated: `load` is
    activegear.loader.load_study, passed in since the loader imports the kinds) and run by the simulate kind,
    exactly as `activegear run` of that study would. A RunFailure (a diverging state, a solver
    failure) is a failed case with its reason, not an error of the sweep. Module-level, so that a
    worker process (local pool or Dask) calls it; the Functions it builds stay in that process's
    caches (models.simulation, the laws' Systems) for the next case."""
    return evaluate_cases(load, base, base_dir, [overrides])[0]


def evaluate_cases(load, base: dict, base_dir: str, overrides: list) -> list[dict]:
    """`evaluate_case` of each overrides, in order: each case loaded (validated) and simulated on its
    own, and the metrics of those that can share a batch computed together (kinds.simulate.run_metrics:
    one NumPy pass per column for all of them, each case's numbers those of its own run)."""
    from activegear.models.errors import RunFailure

    from .kinds import simulate
    from .progress import Progress

    studies = [load(base, overrides=o, base_dir=base_dir) for o in overrides]
    out = []
    for metrics in simulate.run_metrics(studies, Progress(quiet=True)):
        if isinstance(metrics, RunFailure):
            out.append({"status": STATUS_FAILED, "reason": " ".join(str(metrics).split()), "metrics": None})
        else:
            out.append({"status": STATUS_OK, "reason": "", "metrics": metrics})
    return out


def evaluate_chunk(context, chunk: list) -> list:
    """A task of activegear.parallel.ordered_map: the cases of `chunk` ([(key, overrides)]) evaluated
    together (`evaluate_cases`), each then written to the store folder (context[3], when not None)."""
    load, base, base_dir, store = context
    out = evaluate_cases(load, base, base_dir, [overrides for _, overrides in chunk])
    if store is not None:
        for (key, _), outcome in zip(chunk, out):
            write_case(store, key, outcome)
    return out


def dask_chunk(load, base: dict, base_dir: str, chunk: list) -> list:
    """A Dask task: the cases of `chunk` evaluated in the worker (nothing written there: the client
    writes each chunk's cases as it arrives, so the workers need not share its file system). The
    worker holds BLAS to one thread for good, as a local pool's workers do (its nanny starts it
    with OPENBLAS_NUM_THREADS=1 already; this also covers SciPy's own BLAS, and spares each case's
    load the cost of setting a limit)."""
    from .parallel import hold_one_blas_thread

    hold_one_blas_thread()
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


def dask_address_ok(address: str) -> bool:
    """Whether `address` has the form of a scheduler address: tcp://host:port, tls://host:port or
    host:port (port 1–65535); checked at validation, before anything connects."""
    import re

    found = re.fullmatch(r"(?:(?:tcp|tls)://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9._-]+):(\d{1,5})", str(address).strip())
    return bool(found) and 1 <= int(found.group(2)) <= 65535


def _no_workers_failure(address, seconds: float, done: int, total: int):
    from activegear.models.errors import RunFailure

    return RunFailure(f"no Dask worker alive at {address} for {seconds:g} s (sweep.worker_timeout) with {total - done} "
                      f"of {total} task(s) left; the finished cases are kept: rerun to resume")


def _quiet_resource_tracker() -> None:
    """Start multiprocessing's resource tracker with its stderr on /dev/null, before a LocalCluster
    starts it with ours: on Ctrl-C its worker processes' semaphores are unregistered twice and the
    tracker printed a KeyError traceback for each (12–24 of them) under the one line `interrupted`.
    It only warns about leaked semaphores at exit, nothing a user acts on. A tracker already running
    is left as it is."""
    try:
        from multiprocessing import resource_tracker
    except ImportError:  # not on every platform
        return
    if getattr(resource_tracker._resource_tracker, "_fd", None) is not None:
        return
    devnull, saved = os.open(os.devnull, os.O_WRONLY), os.dup(2)
    try:
        os.dup2(devnull, 2)
        resource_tracker.ensure_running()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def run_dask(load, base: dict, base_dir: str, pending: list, store, chunk: int | None, address: str | None,
             on_case, workers: int | None = None, worker_timeout: float = NO_WORKER_S) -> tuple[dict, dict]:
    """_run_dask (below), with one thing added: on Ctrl-C, at any point of the cluster's life,
    tornado logs distributed's own cancel callback failing (a NameError inside
    distributed.utils.sync, raised on the client's event-loop thread while the interrupt unwinds
    ours) with its traceback. The interrupt is ours and is reported in one line: a filter on
    tornado's logger drops exactly that record (`_SyncCancelFilter`), and everything else it logs
    still shows. The filter is removed when the sweep ends normally."""
    import logging

    logger, flt = logging.getLogger("tornado.application"), _SyncCancelFilter()
    logger.addFilter(flt)
    try:
        result = _run_dask(load, base, base_dir, pending, store, chunk, address, on_case, workers, worker_timeout)
    except KeyboardInterrupt:
        raise  # the filter stays: the loop thread may log the failed cancel after we unwind
    except BaseException:
        logger.removeFilter(flt)
        raise
    logger.removeFilter(flt)
    return result


class _SyncCancelFilter:
    """Drops tornado's "Exception in callback functools.partial(<function sync.<locals>.cancel …>)"
    records (see run_dask), nothing else."""

    def filter(self, record) -> bool:
        return "sync.<locals>.cancel" not in str(record.getMessage())


def _run_dask(load, base: dict, base_dir: str, pending: list, store, chunk: int | None, address: str | None,
              on_case, workers: int | None = None, worker_timeout: float = NO_WORKER_S) -> tuple[dict, dict]:
    """Evaluate `pending` on a dask.distributed cluster: the scheduler at `address`, or a LocalCluster
    of `workers` single-threaded worker processes (default: activegear.parallel.jobs()). Chunks are
    submitted with Client.map (each retried up to TASK_RETRIES times when its worker is lost) and
    collected as they finish; each chunk's cases are written to the store as the chunk arrives.
    Faults end the sweep with a RunFailure (exit 1, the finished cases kept for resume), never a
    wait without end: a scheduler not reached within CONNECT_TIMEOUT_S, no worker alive for
    `worker_timeout` s, a task whose workers kept dying. Returns ({key: outcome}, a record of the
    cluster used)."""
    from distributed import Client, KilledWorker, LocalCluster, wait

    from activegear.models.errors import RunFailure

    from .parallel import jobs

    began = time.perf_counter()
    cluster = None
    if address:
        try:
            client = Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError) as exc:
            raise RunFailure(f"cannot reach the Dask scheduler at {address} within {CONNECT_TIMEOUT_S:g} s "
                             f"({type(exc).__name__}); check sweep.address") from None
    else:
        _quiet_resource_tracker()
        # silence_logs=CRITICAL (50): on an interrupt the scheduler may close before a worker's next
        # heartbeat, which distributed logs at ERROR with a traceback (seen once in CI, under load);
        # a task's own failure still reaches us through its future, and a lost worker through WorkerLost
        cluster = LocalCluster(n_workers=workers or jobs(), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=50)
        client = Client(cluster)
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        size = chunk or default_chunk(len(pending), n_workers)
        parts = chunks_of(pending, size)
        started = time.perf_counter()
        futures = client.map(dask_chunk, [load] * len(parts), [base] * len(parts), [base_dir] * len(parts), parts,
                             pure=False, retries=TASK_RETRIES)
        index = {f.key: i for i, f in enumerate(futures)}
        out, left, alone_since = {}, set(futures), None
        while left:
            try:
                done, not_done = wait(list(left), timeout=POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:  # distributed's wait raises when nothing finished within the poll
                done, not_done = set(), left
            left = set(not_done)
            for future in done:
                i = index[future.key]
                try:
                    outcomes = future.result()
                except KilledWorker:
                    raise RunFailure(f"a task's Dask workers kept dying ({TASK_RETRIES} retries, then the scheduler's "
                                     "own limit): the finished cases are kept: rerun to resume") from None
                for (key, _), outcome in zip(parts[i], outcomes):
                    if store is not None:
                        write_case(store, key, outcome)
                    out[key] = outcome
                if on_case:
                    on_case(len(parts[i]))
            if done or not left:
                alone_since = None
                continue
            if client.nthreads():  # a worker is alive: keep waiting for it
                alone_since = None
            elif alone_since is None:
                alone_since = time.perf_counter()
            elif time.perf_counter() - alone_since > worker_timeout:
                raise _no_workers_failure(address or "LocalCluster", worker_timeout, len(futures) - len(left),
                                          len(futures))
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
    from .changes import lookup

    return lookup(metrics, path, None)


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
    """Columns every row gets (models.records.admissibility): the largest share of a strut's stroke
    used, the largest tyre unloading, whether the case is admissible and, if not, why. A case
    without a verdict (failed) is not accepted: a rejected or failed case is never a best."""
    from activegear.models.records import admissibility

    return admissibility(metrics)


def row(index: int, key: str, parameters: dict, outcome: dict, metric_paths: list) -> dict:
    """One line of sweep.csv: case number, key, the axis values, status and reason, the chosen
    metrics (each mapping flattened to its leaves) and the derived columns — `row_record`'s
    `to_dict()`."""
    return row_record(index, key, parameters, outcome, metric_paths).to_dict()


def row_record(index: int, key: str, parameters: dict, outcome: dict, metric_paths: list) -> "SweepRow":  # noqa: F821
    """The typed row (models.records.SweepRow: `units()` names each column's unit)."""
    from activegear.models.records import SweepRow

    metrics = outcome["metrics"]
    values = {}
    for path in metric_paths:
        values.update(flatten(path, metric_value(metrics, path)))
    return SweepRow(case=index, key=key, parameters=dict(parameters), status=outcome["status"],
                    reason=outcome["reason"], metrics=values, **derived(metrics))


__all__ = ["DESIGNS", "EXECUTORS", "axis_values", "case_key", "case_overrides", "case_parameters", "design_size",
           "copy_case", "evaluate_case", "read_case", "row", "row_record", "run_dask", "run_local", "write_case"]
