"""Independent runs on every core: seeds of a random runway, the curves of a servo-gain sweep.

`jobs()` is the number of worker processes a run may use: `set_jobs(n)` (the CLI's `--jobs`,
`activegear.run(..., jobs=n)`), else `ACTIVEGEAR_JOBS`, else the cores this process may run on.
`ordered_map(task, context, items)` runs `task(context, item)` for each item and returns the results
in the order of `items` — in this process when one job is allowed or there is one item, else in a
pool of worker processes. Each task is a whole, deterministic computation, so the results are the
same numbers as a serial run (a test checks they are bit-identical).

Workers are forked where the platform can (Linux): they start with everything this process has
built and JIT-compiled, and `context` (scenario, gear models: large objects holding CasADi
Functions) reaches them without being pickled; elsewhere they are spawned and receive `context`
once each. A worker runs BLAS on one thread (`hold_one_blas_thread`). A worker ignores SIGINT: the interrupt is the parent's to handle, and leaving the pool
stops the workers. No physics here and no file I/O.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Iterable

from activegear.models.errors import RunFailure

_JOBS: int | None = None
_CONTEXT = None  # the worker's context, set by _start_worker


class JobsError(ValueError):
    """An invalid number of jobs (from --jobs or ACTIVEGEAR_JOBS)."""


def available_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def parse_jobs(value, source: str) -> int:
    """A positive whole number of jobs, or JobsError naming `source` (e.g. '--jobs')."""
    try:
        jobs = int(str(value).strip())
    except ValueError:
        raise JobsError(f"{source}: expected a whole number of jobs ≥ 1, got {value!r}") from None
    if jobs < 1:
        raise JobsError(f"{source}: expected a whole number of jobs ≥ 1, got {jobs}")
    return jobs


def set_jobs(jobs: int | None) -> None:
    """Fix the number of worker processes for the runs that follow (None: back to the default)."""
    global _JOBS
    _JOBS = None if jobs is None else parse_jobs(jobs, "jobs")


def jobs() -> int:
    if _JOBS is not None:
        return _JOBS
    env = os.environ.get("ACTIVEGEAR_JOBS")
    if env not in (None, ""):
        return parse_jobs(env, "ACTIVEGEAR_JOBS")
    return available_cores()


class WorkerLost(RunFailure):
    """A worker process ended abruptly (killed, out of memory) while it ran a task: exit 1 with one
    line, not an "internal error"; what finished is kept where the kind keeps it (a sweep's store)."""


def _start_worker(context) -> None:
    global _CONTEXT
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    hold_one_blas_thread()
    _CONTEXT = context


# Whether this process holds BLAS to one thread now: for good (a worker, `hold_one_blas_thread`) or
# for a call under way (`one_blas_thread`). threadpoolctl finds the loaded libraries anew at each
# limit (≈ 2.7 ms: a sweep worker loads a study per case), so a limit already held is not set again.
_ONE_THREAD = False


def _limit():
    """Hold BLAS and OpenMP pools to one thread (threadpoolctl) and return the limit. A limit holds
    for the libraries loaded when it is set: SciPy's own OpenBLAS (scipy-openblas, not NumPy's) is
    loaded with scipy.linalg, which a run imports on first use, so it is imported here first.
    Without it the first run in a process did its matrix exponentials on two threads and later
    ones on one: the optimal-control bound differed by 1e-9 between them."""
    import scipy.linalg  # noqa: F401  (loads SciPy's BLAS, so that the limit covers it)
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1)


def hold_one_blas_thread() -> None:
    """Hold this process's BLAS to one thread for good (a worker process): the parallelism is the
    worker processes, one per core, and a BLAS pool per worker on top of them oversubscribes the
    cores. Measured on a 100-case sweep with the machine's other core busy: 19.1 s with OpenBLAS's
    default threads, 8.4 s with one. The environment variables would come too late: NumPy has
    loaded OpenBLAS before a forked worker starts."""
    global _ONE_THREAD
    _limit()
    _ONE_THREAD = True


@contextmanager
def one_blas_thread():
    """`with one_blas_thread():` BLAS on one thread for the block, the caller's threads restored
    after it (the command, loading a study, a run: the matrices are small, the parallelism is the
    worker processes, and a threaded BLAS sum rounds by its threads, so the numbers would depend
    on the caller). Nothing is done when this process holds one thread already."""
    global _ONE_THREAD
    if _ONE_THREAD:
        yield
        return
    limits = _limit()
    _ONE_THREAD = True
    try:
        yield
    finally:
        _ONE_THREAD = False
        limits.restore_original_limits()


def _run_task(task: Callable, item):
    return task(_CONTEXT, item)


def _method() -> str:
    return "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"


def ordered_map(task: Callable, context, items: Iterable, on_result: Callable | None = None) -> list:
    """[task(context, item) for item in items], on up to jobs() processes; `task` must be a
    module-level function. `on_result(i)` is called as each result arrives (for progress)."""
    items = list(items)
    n = min(jobs(), len(items))
    if n <= 1:
        out = []
        for i, item in enumerate(items):
            out.append(task(context, item))
            if on_result:
                on_result(i)
        return out
    results = [None] * len(items)
    pool = ProcessPoolExecutor(n, mp_context=multiprocessing.get_context(_method()), initializer=_start_worker,
                               initargs=(context,))
    try:
        futures = {pool.submit(_run_task, task, item): i for i, item in enumerate(items)}
        done = 0
        for future in as_completed(futures):
            i = futures[future]
            try:
                results[i] = future.result()  # a task's exception is raised here, in the parent
            except BrokenProcessPool:
                raise WorkerLost(f"a worker process ended abruptly (killed, or out of memory) after {done} of "
                                 f"{len(items)} tasks had finished; rerun (fewer --jobs if memory ran out)") from None
            done += 1
            if on_result:
                on_result(i)
    except BaseException:  # a task failed, or an interrupt: stop the others rather than wait for them
        workers = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in workers:
            process.terminate()
        raise
    pool.shutdown(wait=True)
    return results
