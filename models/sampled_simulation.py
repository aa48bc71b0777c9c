"""Simulation with a sampled law (models.controllers.sampled): the law is called at the control
instants t_k = k·Δt_c with the measured state x(t_k), the time and the runway preview it may know,
and its output is held constant over [t_k, t_k + Δt_c) as the last `law.n_outputs` exogenous
inputs of the System (for `forced_plant_system`: the force per gear). The runway (the System's
other inputs) is represented as in `simulate`: one cubic through 4 exact samples per output
interval; a held value is a constant cubic, exactly.

Δt_c is a positive multiple m of the output step and at most the duration; the duration need not
be a multiple of Δt_c (the last interval is then shorter). Both integrator paths use the Functions
`simulate` uses: `cvodes` the cvodes pieces, restarting at every control instant (the held input
jumps there) and at the grid points around every runway breakpoint inside an interval; `fixed` the
RK4 block of one control interval (`fixed_integrator` on the interval's TimeGrid, m output
intervals), built and JIT-compiled once per (system, Δt_c, step, jit), bound to NumPy memory once
and called once per interval (a shorter last interval runs the same block, the inputs padded, and
keeps only its own outputs). With a law that outputs a constant this is the continuous simulation
with that constant as an input.

Divergence is checked as in `simulate` (check_divergence on the whole record), and the loop stops
early at a control instant whose state is non-finite or beyond STATE_ABORT, so that a law never
sees an exploded state. No file I/O here; the law must do none either.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from .controllers.sampled import PREVIEWS, RunwayPreview
from .errors import DivergenceError, SolverError
from .plant import N_STATES
from .simulation import (CVODES_STEPS_PER_MS, CVODES_TOLERANCES, DEFAULT_MAX_STEP, INTEGRATORS, STATE_ABORT,
                         SimulationResult, System, TimeGrid, _builds, _mapped_outputs, call_buffered,
                         check_divergence, compiler_available, cvodes_piece, fixed_integrator, grid_inputs,
                         input_cubics, restart_pieces, solver_message, substeps)

RELATIVE_TOLERANCE = 1e-9  # Δt_c must be a whole number of output steps to this (relative)


SAMPLED_BLOCK = 1
"""Output intervals per compiled RK4 block in a sampled run: one, whatever the control interval, so
that laws on different control intervals (the bound's 5 ms, the LQR's and MPC's 10 ms) share one
compiled block of the plant, and the smallest one: on the main job a 1-interval block compiles in
2.8 s against 6.0 s for the 2-interval block a 10-ms interval would pick (block_size)."""


def control_steps(control_dt: float, grid: TimeGrid) -> int:
    """The number m of output steps in a control interval Δt_c (s). Raises ValueError unless
    Δt_c is finite, positive, a multiple of grid.output_dt to 1e-9 relative and ≤ grid.duration."""
    try:
        control_dt = float(control_dt)
    except (TypeError, ValueError):
        raise ValueError(f"the control interval must be a number of seconds, got {control_dt!r}") from None
    if not np.isfinite(control_dt) or control_dt <= 0:
        raise ValueError(f"the control interval must be positive and finite, got {control_dt!r} s")
    ratio = control_dt / grid.output_dt
    m = int(round(ratio))
    if m < 1 or abs(ratio - m) > RELATIVE_TOLERANCE * ratio:
        below, above = max(1, int(np.floor(ratio))), max(1, int(np.ceil(ratio)))
        raise ValueError(f"the control interval {control_dt:.6g} s is not a multiple of the output step "
                         f"{grid.output_dt:.6g} s ({ratio:.6g} steps): take e.g. {below * grid.output_dt:.6g} s"
                         + (f" or {above * grid.output_dt:.6g} s" if above != below else ""))
    if m > grid.n_intervals:
        raise ValueError(f"the control interval {control_dt:.6g} s is longer than the run ({grid.duration:.6g} s)")
    return m


def sampled_integrator(integrator: str) -> str:
    """The path of a sampled run: `auto` is `fixed`; `exact` is refused (ValueError): the law closes
    the loop in Python at every control instant, so the record is no single linear map."""
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    if integrator == "exact":
        raise ValueError("the exact path is not available with a sampled law (the law closes the loop at every "
                         "control instant); use auto, fixed or cvodes")
    return "fixed" if integrator == "auto" else integrator


def interval_grid(grid: TimeGrid, m: int) -> TimeGrid:
    """The TimeGrid of one control interval of m output steps (the key of its fixed-path block)."""
    return TimeGrid(m * grid.output_dt, grid.output_dt)


def _cvodes_pieces(grid: TimeGrid, m: int, breakpoints) -> list[tuple[int, int]]:
    """CVODES runs of the sampled record: restart_pieces with a cut at every control instant too,
    so no piece spans one (the held input jumps there)."""
    instants = np.arange(m, grid.n_intervals, m) * grid.output_dt
    cuts = np.concatenate([np.asarray(breakpoints, dtype=float).ravel(), instants])
    return restart_pieces(grid.n_intervals, cuts, grid.output_dt)


def prepare_sampled(system: System, grid: TimeGrid, control_dt: float, integrator: str = "cvodes",
                    max_step: float = DEFAULT_MAX_STEP, jit: bool = True, breakpoints=None) -> float:
    """Build (fixed path: JIT-compile the one block of a control interval) every Function
    `simulate_sampled` needs for these settings; the seconds it took, 0.0 when all were built
    before in this process (the builders are simulation's caches). Raises ValueError on a bad
    integrator or control interval."""
    integrator = sampled_integrator(integrator)
    m = control_steps(control_dt, grid)
    before, start = _builds(), time.perf_counter()
    if integrator == "fixed":
        fixed_integrator(system, interval_grid(grid, m), max_step, jit, SAMPLED_BLOCK)
    else:
        for length in sorted({length for _, length in _cvodes_pieces(grid, m, _breakpoints(breakpoints))}):
            cvodes_piece(system, grid.output_dt, length)
        _mapped_outputs(system, grid.n_intervals + 1)
    return time.perf_counter() - start if _builds() != before else 0.0


def _breakpoints(breakpoints) -> np.ndarray:
    return np.empty(0) if breakpoints is None else np.asarray(breakpoints, dtype=float).ravel()


class _BoundBlock:
    """The fixed-path Function of one control interval on NumPy memory bound once: write `x` and
    `c` (rows: intervals, columns: the 4·n_inputs coefficients), call, read `x_end` and `y`."""

    def __init__(self, f: ca.Function, system: System, m: int, parameters: np.ndarray):
        self.buffer, self._evaluate = f.buffer()
        self.x = np.zeros(system.n_states)
        self.c = np.zeros((m, 4 * system.n_inputs))  # C order = CasADi's column-major (4·n_inputs × m)
        self.p = np.ascontiguousarray(parameters, dtype=float).copy()
        self.ends = np.zeros(f.nnz_out(0))
        self.y_flat = np.zeros(f.nnz_out(1))
        for i, array in enumerate((self.x, self.c, self.p)):
            if array.size != f.nnz_in(i):
                raise ValueError(f"{f.name()}: input {f.name_in(i)} needs {f.nnz_in(i)} values, got {array.size}")
            self.buffer.set_arg(i, memoryview(array.reshape(-1)))
        self.buffer.set_res(0, memoryview(self.ends))
        self.buffer.set_res(1, memoryview(self.y_flat))
        self.n_states, self.n_outputs, self.m = system.n_states, f.size1_out(1), m

    def __call__(self) -> None:
        self._evaluate()
        if self.buffer.ret() != 0:
            raise RuntimeError(f"evaluation failed (return code {self.buffer.ret()})")

    @property
    def x_end(self) -> np.ndarray:
        return self.ends[-self.n_states:].copy()

    @property
    def y(self) -> np.ndarray:
        return self.y_flat.reshape(self.m, self.n_outputs).T


def _continuation(column: np.ndarray, n_inputs: int) -> np.ndarray:
    """The cubic of the next interval that continues `column` (c0..c3 of each input, stacked):
    same value and rate at its start, so a padded interval's first output is the record's last."""
    c = column.reshape(4, n_inputs)
    return np.concatenate([c.sum(axis=0), c[1] + 2 * c[2] + 3 * c[3], c[2] + 3 * c[3], c[3]])


def simulate_sampled(system: System, law, signal, parameters: np.ndarray, grid: TimeGrid,
                     integrator: str = "cvodes", x0: np.ndarray | None = None, max_step: float = DEFAULT_MAX_STEP,
                     jit: bool = True, breakpoints: np.ndarray | None = None, preview: str | None = None,
                     main_delay: float | None = None) -> SimulationResult:
    """Integrate `system` over `grid` under the sampled `law` (models.controllers.sampled.SampledLaw).

    system: its last law.n_outputs inputs are the law's held outputs (forced_plant_system: the
    force per gear); `signal(t) -> (len(t), n_inputs − law.n_outputs)` gives the others exactly (the
    runway under nose, left, right first). parameters, grid, integrator, x0 (default 0: static
    equilibrium), max_step, jit, breakpoints: as for `simulate`. preview: the runway preview the
    law gets (PREVIEWS; default its own `law.preview`); main_delay (s): the nose-to-main delay
    (a + b)/V that `wheelbase` needs. The law is called at every control instant t_k = k·Δt_c
    (k·m output steps, t_k < duration) as law(t_k, x(t_k), RunwayPreview); `law.start(0, x0,
    parameters)` first if it has one.

    The columns are the inputs (the runway as `ug_*`, the held outputs under the System's input
    names: `force_*` for the forced plant) and the outputs; at a control instant a column shows the
    value just after it (the new held value). `solver` adds to simulate's keys `control_dt` (s),
    `control_steps` (m), `law_calls`, `law_wall_s` (time inside the law, part of `wall_s`),
    `law_call_ms` (the wall time of one call: median, p95, max; ms) and `preview`. Raises ValueError on a bad control interval, preview or law output size,
    DivergenceError on a diverging record (or a law output that is not finite) and SolverError
    when an integrator fails."""
    integrator = sampled_integrator(integrator)
    n_held = int(law.n_outputs)
    if not 1 <= n_held < system.n_inputs:
        raise ValueError(f"the law's {n_held} outputs must be among the {system.n_inputs} inputs of {system.name}, "
                         f"with the runway before them")
    n_exo, n_in, dt, n = system.n_inputs - n_held, system.n_inputs, grid.output_dt, grid.n_intervals
    kind = law.preview if preview is None else preview
    if kind not in PREVIEWS:
        raise ValueError(f"preview must be one of {PREVIEWS}, got {kind!r}")
    if kind == "wheelbase":
        if main_delay is None or not np.isfinite(main_delay) or main_delay <= 0:
            raise ValueError(f"the `wheelbase` preview needs the nose-to-main delay (a + b)/V > 0 s, got {main_delay!r}")
        if n_exo < 3:
            raise ValueError("the `wheelbase` preview needs the runway under nose, left and right as the first inputs")
    m = control_steps(law.control_dt, grid)
    x0 = np.zeros(system.n_states) if x0 is None else np.array(x0, dtype=float).ravel()
    p = np.asarray(parameters, dtype=float)
    breakpoints = _breakpoints(breakpoints)
    build_s = prepare_sampled(system, grid, law.control_dt, integrator, max_step, jit, breakpoints)

    start = time.perf_counter()
    samples = np.asarray(signal(grid.sample_times()), dtype=float)
    if samples.shape != (3 * n + 1, n_exo):
        raise ValueError(f"signal(t) must give {n_exo} columns (the inputs of {system.name} before the law's "
                         f"{n_held}), got shape {samples.shape}")
    exo = input_cubics(grid, lambda _t: samples)
    coeffs = np.zeros((4, n_in, n))  # c0..c3 of every input per interval; the held rows get c0 only
    coeffs[:, :n_exo, :] = exo.reshape(4, n_exo, n)
    if not np.all(np.isfinite(x0)):
        raise DivergenceError("the initial state is not finite", 0.0)
    if not np.all(np.isfinite(exo)):
        bad = int(np.argmax(~np.all(np.isfinite(exo), axis=0)))
        raise DivergenceError(f"the runway input is not finite at t = {bad * dt:.6g} s", bad * dt)
    runway_peak = float(np.max(np.abs(samples[::3, :3]))) if n_exo else 0.0  # at the output times, as simulate

    law_s, calls, call_s = 0.0, 0, []
    if hasattr(law, "start"):
        tic = time.perf_counter()
        law.start(0.0, x0.copy(), p.copy())
        law_s += time.perf_counter() - tic

    y_names = system.output_names
    if integrator == "fixed":
        block = _BoundBlock(fixed_integrator(system, interval_grid(grid, m), max_step, jit, SAMPLED_BLOCK), system, m, p)
        y = np.empty((len(y_names), n + 1))
    else:
        pieces = _cvodes_pieces(grid, m, breakpoints)
        states = np.empty((system.n_states, n + 1))
        states[:, 0] = x0
        local_start = np.arange(m) * dt
        piece = 0

    def stop(done: int, t_bad: float):
        """The record diverged by output sample `done`: name the column if the outputs show it."""
        with np.errstate(all="ignore"):
            w_part = coeffs[0, :, :done]
            if integrator == "fixed":
                y_part = y[:, :done]
            else:
                rate = coeffs[1, :, :done] / dt
                y_part = np.array(_mapped_outputs(system, done)(states[:, :done], w_part, rate, p))
        check_divergence(grid.times[:done], dict(zip(y_names, y_part)), runway_peak)
        raise DivergenceError(f"the run diverged at t = {t_bad:.6g} s: a state exceeded {STATE_ABORT:g}", t_bad)

    x = x0
    for k0 in range(0, n, m):
        length, t_k = min(m, n - k0), k0 * dt
        view = RunwayPreview(kind, t_k, samples[3 * k0].copy(), signal, main_delay, grid.duration)
        tic = time.perf_counter()
        held = law(t_k, x.copy(), view)
        call_s.append(time.perf_counter() - tic)
        law_s += call_s[-1]
        calls += 1
        held = np.asarray(held, dtype=float).ravel()
        if held.size != n_held:
            raise ValueError(f"the sampled law must output {n_held} values, got {held.size} at t = {t_k:.6g} s")
        if not np.all(np.isfinite(held)):
            raise DivergenceError(f"the run diverged at t = {t_k:.6g} s: the sampled law's output is not finite "
                                  f"({held})", t_k)
        coeffs[0, n_exo:, k0:k0 + length] = held[:, None]
        if integrator == "fixed":
            block.x[:] = x
            block.c[:length] = coeffs[:, :, k0:k0 + length].reshape(4 * n_in, length).T
            if length < m:  # the last, shorter interval: pad with the continuation of its last cubic
                block.c[length:] = _continuation(block.c[length - 1], n_in)
            try:
                block()
            except RuntimeError as exc:
                raise SolverError(f"the fixed-path RK4 evaluation failed between t = {t_k:.6g} s and "
                                  f"{(k0 + length) * dt:.6g} s: {solver_message(exc)}") from None
            y[:, k0:k0 + length] = block.y[:, :length]
            if length < m:  # the padded interval's start is the record's end; its state is not needed
                y[:, n] = block.y[:, length]
                break
            x = block.x_end
        else:
            flat = coeffs.reshape(4 * n_in, n)
            while piece < len(pieces) and pieces[piece][0] < k0 + length:
                first, size = pieces[piece]
                controls = np.vstack([local_start[None, :size], flat[:, first:first + size]])
                try:
                    (xf,) = call_buffered(cvodes_piece(system, dt, size), states[:, first], p, controls,
                                          names=("x0", "p", "u"), outputs=("xf",))
                except RuntimeError as exc:
                    with np.errstate(all="ignore"):
                        check_divergence(grid.times[:first + 1], dict(zip(y_names, np.array(
                            _mapped_outputs(system, first + 1)(states[:, :first + 1], coeffs[0, :, :first + 1],
                                                               coeffs[1, :, :first + 1] / dt, p)))), runway_peak)
                    message = solver_message(exc)
                    if "TOO_MUCH_WORK" in message:
                        message += (f" (more than {CVODES_STEPS_PER_MS} steps a millisecond: the right-hand side "
                                    f"switches faster than CVODES can follow; the fixed path takes fixed steps)")
                    raise SolverError(f"CVODES failed between t = {first * dt:.6g} s and {(first + size) * dt:.6g} s: "
                                      f"{message}") from None
                states[:, first + 1:first + size + 1] = xf
                piece += 1
            x = states[:, k0 + length].copy()
        plant = x[:min(system.n_states, N_STATES)]
        if not np.all(np.isfinite(x)) or np.max(np.abs(plant)) > STATE_ABORT:
            stop(k0 + length, (k0 + length) * dt)

    flat = coeffs.reshape(4 * n_in, n)
    w, w_rate = grid_inputs(flat, n_in, dt)
    if integrator == "fixed":
        if (n % m) == 0:
            y[:, n] = np.array(system.outputs(x, w[:, -1], w_rate[:, -1], p)).ravel()
        info = {"integrator": "fixed", "method": "rk4", "step_s": dt / substeps(dt, max_step),
                "jit": bool(jit and compiler_available())}
    else:
        (y,) = call_buffered(_mapped_outputs(system, n + 1), states, w, w_rate, p)
        info = {"integrator": "cvodes", **CVODES_TOLERANCES, "restarts": len(pieces)}
    check_divergence(grid.times, dict(zip(y_names, y)), runway_peak)
    columns = {name: w[i] for i, name in enumerate(system.input_names)}
    columns.update({name: y[i] for i, name in enumerate(y_names)})
    call_ms = 1e3 * np.asarray(call_s) if call_s else np.zeros(1)
    info.update({"control_dt": m * dt, "control_steps": m, "law_calls": calls, "law_wall_s": law_s,
                 "law_call_ms": {"median": float(np.median(call_ms)), "p95": float(np.percentile(call_ms, 95)),
                                 "max": float(np.max(call_ms))},
                 "preview": kind, "wall_s": time.perf_counter() - start, "build_s": build_s})
    return SimulationResult(grid.times, columns, info)


__all__ = ["RELATIVE_TOLERANCE", "control_steps", "interval_grid", "prepare_sampled", "sampled_integrator",
           "simulate_sampled"]
