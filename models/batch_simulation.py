"""Batched evaluation of many cases that share one System and one runway and differ only in its
parameter vector (aircraft overrides, gains): the same Functions `models.simulation.simulate` uses,
`map`-ed over the cases with CasADi's thread parallelisation, so that one call advances every case.
The exact path is models.exact.record_outputs_batch (its block mapped, each case its own map M); the fixed
path maps the JIT-compiled RK4 chunk (models.simulation.fixed_chunk). Nothing is rebuilt per case:
the mapped Functions are cached per (Function, cases, threads).

What it is for: the sweep benchmark (benchmarks/bench_sweep.py) and any caller that needs the records
of many parameter vectors at once; each record equals `simulate`'s (tests/activegear/test_sweep.py).
What it is not: it computes no metrics and checks no divergence (simulate does both); no file I/O.
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from activegear.models.exact import record_outputs_batch
from activegear.models.simulation import DEFAULT_MAX_STEP, fixed_chunk, grid_inputs, input_cubics, resolve_integrator


@lru_cache(maxsize=32)
def mapped(function: ca.Function, n: int, threads: int, shared: tuple) -> ca.Function:
    """`function` mapped over n cases on `threads` threads, the inputs `shared` (indices) not mapped."""
    if threads > 1:
        return function.map(f"{function.name()}_x{n}_t{threads}", "thread", n, list(shared), [],
                            {"max_num_threads": threads})
    return function.map(f"{function.name()}_x{n}", "serial", n, list(shared), [])


def _bind(f: ca.Function):
    """A FunctionBuffer of f with NumPy arrays bound to every input and output (column-major)."""
    buffer, evaluate = f.buffer()
    args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
    res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
    for i, a in enumerate(args):
        buffer.set_arg(i, memoryview(a))
    for i, r in enumerate(res):
        buffer.set_res(i, memoryview(r))
    return buffer, evaluate, args, res


def simulate_batch(system, signal, parameters: np.ndarray, grid, integrator: str = "auto", x0: np.ndarray | None = None,
                   max_step: float = DEFAULT_MAX_STEP, jit: bool = True, threads: int = 2) -> np.ndarray:
    """Outputs (cases × n_outputs × N+1) of `system` on `grid` under the inputs `signal` (shared by
    every case) for each row of `parameters` (cases × n_parameters), from the rows of `x0` (cases ×
    n_states; default rest). `integrator`: exact or fixed (auto: as simulate chooses)."""
    p = np.atleast_2d(np.asarray(parameters, dtype=float))
    n_cases = p.shape[0]
    x0 = np.zeros((n_cases, system.n_states)) if x0 is None else np.atleast_2d(np.asarray(x0, dtype=float))
    path = resolve_integrator(system, integrator)
    coeffs = input_cubics(grid, signal)
    if path == "exact":
        return _exact(system, coeffs, p, grid, x0, threads)
    if path == "fixed":
        return _fixed(system, coeffs, p, grid, x0, max_step, jit, threads)
    raise ValueError(f"simulate_batch runs the exact and fixed paths, not {path!r}")


def _exact(system, coeffs, p, grid, x0, threads) -> np.ndarray:
    return record_outputs_batch(system, coeffs, p, grid.output_dt, x0, threads=threads)


def _fixed(system, coeffs, p, grid, x0, max_step, jit, threads) -> np.ndarray:
    chunk, m, n_block = fixed_chunk(system, grid, max_step, jit)
    n_cases, n = p.shape[0], grid.n_intervals
    f = mapped(chunk, n_cases, threads, (1,))
    buffer, evaluate, args, res = _bind(f)
    n_chunks = -(-n // m)
    padded = np.zeros((coeffs.shape[0], n_chunks * m))
    padded[:, :n] = coeffs
    args[0][:] = x0.ravel()
    args[2][:] = p.ravel()
    n_x, n_y = system.n_states, len(system.output_names)
    ends_per = m // n_block
    y = np.empty((n_cases, n_y, n_chunks * m))
    last = np.empty((n_cases, n_x))
    for k in range(n_chunks):
        args[1][:] = padded[:, k * m:(k + 1) * m].ravel(order="F")
        evaluate()
        if buffer.ret() != 0:
            raise RuntimeError(f"{f.name()}: evaluation failed (return code {buffer.ret()})")
        ends = res[0].reshape(n_cases, ends_per, n_x)
        y[:, :, k * m:(k + 1) * m] = res[1].reshape(n_cases, m, n_y).transpose(0, 2, 1)
        if (k + 1) * m >= n:  # the state at the record's end: the block end at interval n
            last[:] = ends[:, (n - k * m) // n_block - 1]
        args[0][:] = ends[:, -1].ravel()
    w, w_rate = grid_inputs(coeffs, system.n_inputs, grid.output_dt)
    out = np.empty((n_cases, n_y, n + 1))
    out[:, :, :n] = y[:, :, :n]
    for i in range(n_cases):
        out[i, :, n] = np.array(system.outputs(last[i], w[:, -1], w_rate[:, -1], p[i])).ravel()
    return out


__all__ = ["simulate_batch"]
