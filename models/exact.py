"""The exact path: the discrete map of a System that is affine in its state and inputs, over one
output interval with the cubic input of `simulation.input_cubics`, from one matrix exponential.

What. For ẋ = A x + B_w w + B_ẇ ẇ + f₀ and y = C x + D w + D_ẇ ẇ + y₀ (A … y₀ the System's own
Jacobians and constant terms at numeric parameters p, read off with CasADi), and over the output
interval [t_k, t_k + Δt] the input w(s) = c₀ + c₁ s + c₂ s² + c₃ s³ (s = (t − t_k)/Δt, ẇ = w'(s)/Δt),
the state at the interval's end is x_{k+1} = A_d x_k + Σ_j E_j c_j + e₀, exactly. The cubic is the
state of a chain of integrators, u = (w, w', w'', w''') in s, u' = N u (N the shift), so

    d/ds [x; u; 1] = [[Δt A, Δt B_w, B_ẇ, 0, 0, Δt f₀], [0, N, 0], [0, 0, 0]] [x; u; 1],

and one expm of this (n + 4m + 1)-square matrix (models.discretise.balanced_expm, SciPy's) gives A_d (top left) and
Γ (top right); u(0) = (c₀, c₁, 2c₂, 6c₃), so E_j = j!·Γ_j and e₀ is Γ's last column. The outputs at
the interval starts are y_k = C x_k + D c₀ + D_ẇ c₁/Δt + y₀ (and the final sample from the last
cubic re-expanded at s = 1), from the same step: [x_{k+1}; y_k] = M [x_k; c_k; 1] with
M = [[A_d, E, e₀], [C, F, y₀]], so the record is one recursion and nothing else.

What not. A System whose Jacobians w.r.t. x, w or ẇ depend on x, w or ẇ (a PID with the quadratic
servo, a force or valve limit, any saturation) has no such map: `affine_terms` refuses it with a
ValueError naming the System. No step control, no tolerance: the only errors are the expm's and the
recursion's round-off (docs/model.md §8.8 gives the measured error against CVODES). Takes duck-typed
Systems (name, ode, outputs, n_states, n_inputs, n_parameters) and arrays: it does not import
models.simulation (which dispatches to it), so there is no import cycle. No file I/O of its own: the
compiled block lives in models.compiled's cache folder, which only that module touches.

Caches. The symbolic affinity check and the Jacobian Function: once per System. The map M: once per
(System, output_dt, p) in a small LRU (`map_builds` counts the builds), so repeated runs with the
same parameters never rebuild it; the recursion's block Function: once per System size and
structural pattern of its step matrix (the symbolic sparsity, never the numbers' zeros), compiled C
(`compiled_block`, from models.compiled's disk cache: one compile, ≈ 1 s, serves every parameter
vector and every later process) where a C compiler is found, else interpreted (`block_function`).
`record_outputs_batch`: the recursion for K parameter vectors in one call of the mapped block.
"""
from __future__ import annotations

from functools import lru_cache
from math import factorial

import casadi as ca
import numpy as np

from .compiled import compiled
from .discretise import balanced_expm

METHOD = "discrete map (matrix exponential of the augmented system)"
# Maps kept (System, output_dt, p): a few, so that a sweep over p does not hold them all.
MAP_CACHE_SIZE = 16
# Output intervals per block of the recursion: one MX Function of BLOCK steps (`block_function`; M
# an input, so nothing is compiled and nothing depends on p): per block one product E·C for every
# input term and one C·X + F·C for the outputs, per step one n × n matrix-vector product; called
# block after block through one FunctionBuffer bound to NumPy memory (`run_recursion`).
# Measured, the recursion alone (outputs included), 10⁴ steps, n = 12, n_y = 24, best of 15, on the
# 2-core machine while other work shared it (absolute times ≈ 5–10× an idle machine's; the ratios
# held): a plain C loop of the same map (gcc -O3 -march=native, ctypes) 8.5–9.4 ms; this block,
# BLOCK 100–400: 14 ms (BLOCK 25–50: 16–17 ms, 10: 25 ms); the same block with per-step
# [x; c] products: 19–21 ms; `mapaccum` of the block over the record: the same speed but a build
# that grows with the record (1.6 s for 100 blocks of 200, 17 s for 1000), so the blocks are called
# from Python (≈ 50 calls); an SX block with M symbolic, JIT-compiled: 21–22 ms after 18–50 s of
# compilation; interpreted SX: 77–340 ms; a NumPy loop x = A_d x + g_k: 70–155 ms. M as an input
# with its own nonzero pattern (`structural_pattern`: the output rows are sparse) instead of dense: 25 %
# faster again, 1.0–1.3× the C loop (which does the dense 900 multiply-adds a step). A strided
# variant (A^q for every q-th state, the rest by block products: 20× fewer MX nodes) was no faster:
# the arithmetic, not the virtual machine, is the cost.
# Compiled (issue 22 item 6, `compiled_block`): the same BLOCK of steps as BLOCK calls of one SX
# step Function (x, c_k, M's nonzeros) -> (x_{k+1}, y_k), M symbolic with the structural pattern,
# code-generated and compiled through models.compiled (its disk cache: keyed by the generated source,
# so by sizes and pattern, never by numbers). Measured on the same machine, same process: the
# recursion alone 3.2–3.4 ms against the C loop's 6.2 ms (the step skips M's structural zeros: 408
# of 900 entries are nonzero) and the interpreted block's 9.2 ms; compiling it 1.0 s (gcc -O3
# -march=native; 99 kB of C). Rejected: `mapaccum(BLOCK)` of the same step, which needs M repeated
# BLOCK times (repmat): 5.2 ms. The compiled block's size: 50 steps 4.9 ms (≈ 12 µs a call from
# Python), 200 steps 3.1 ms, 1000 steps 3.0 ms (after 7.7 s of compiling, and 11 000 padded
# columns): 200 serves both.
BLOCK = 200
# Flags of the compiled block: compiled on the machine that runs it (models.compiled keys by CPU).
COMPILE_FLAGS = ("-O3", "-march=native")


def _sx_callable(f: ca.Function) -> ca.Function:
    """An SX-evaluable version of f (an MX Function is expanded)."""
    return f.expand() if f.is_a("MXFunction") else f


@lru_cache(maxsize=None)
def _affine_check(system) -> tuple[str, ca.Function | None]:
    """("", Function p -> (A, B_w, B_ẇ, f₀, C, D, D_ẇ, y₀)) for an affine System, else
    (what is not affine, None)."""
    x = ca.SX.sym("x", system.n_states)
    w = ca.SX.sym("w", system.n_inputs)
    w_rate = ca.SX.sym("w_rate", system.n_inputs)
    p = ca.SX.sym("p", system.n_parameters)
    xdot = _sx_callable(system.ode)(x, w, w_rate, p)
    y = _sx_callable(system.outputs)(x, w, w_rate, p)
    variables = (("x", x), ("w", w), ("ẇ", w_rate))
    jacobians = {}
    for what, expr in (("ode", xdot), ("outputs", y)):
        for name, v in variables:
            jac = ca.jacobian(expr, v)
            dependent = [n for n, u in variables if ca.depends_on(jac, u)]
            if dependent:
                return (f"the {what}' Jacobian with respect to {name} depends on {', '.join(dependent)}", None)
            jacobians[what, name] = jac
    symbols = ca.vertcat(x, w, w_rate)
    constants = [ca.substitute(e, symbols, ca.SX.zeros(symbols.numel())) for e in (xdot, y)]
    outputs = [jacobians["ode", "x"], jacobians["ode", "w"], jacobians["ode", "ẇ"], constants[0],
               jacobians["outputs", "x"], jacobians["outputs", "w"], jacobians["outputs", "ẇ"], constants[1]]
    return "", ca.Function(f"{system.name}_affine_terms", [p], outputs, ["p"],
                           ["A", "B_w", "B_wdot", "f0", "C", "D", "D_wdot", "y0"])


def is_affine(system) -> bool:
    """Whether the System's ode and outputs are affine in (x, w, ẇ) (their Jacobians w.r.t. x, w, ẇ
    do not depend on x, w, ẇ): whether the exact path applies."""
    return _affine_check(system)[1] is not None


def require_affine(system) -> ca.Function:
    """The Function p -> affine terms of the System; ValueError naming the System if it is not affine."""
    reason, terms = _affine_check(system)
    if terms is None:
        raise ValueError(f"System {system.name!r} is not linear in its state and inputs ({reason}): the exact "
                         f"path needs a linear loop; use the fixed or cvodes integrator")
    return terms


def affine_terms(system, parameters) -> dict:
    """{A, B_w, B_wdot, f0, C, D, D_wdot, y0} at numeric parameters (arrays; f0, y0 vectors).
    Raises ValueError naming the System when it is not affine."""
    terms = require_affine(system)
    values = terms(np.asarray(parameters, dtype=float))
    out = {name: np.array(v) for name, v in zip(terms.name_out(), values)}
    out["f0"], out["y0"] = out["f0"].ravel(), out["y0"].ravel()
    return out


def step_generator(terms: dict, output_dt: float) -> np.ndarray:
    """The (n + 4m + 1)-square matrix whose exponential is the step over output_dt (s) (module
    docstring): d/ds [x; u; 1] = Z [x; u; 1] over s ∈ [0, 1]."""
    a, bw, bwd, f0 = terms["A"], terms["B_w"], terms["B_wdot"], terms["f0"]
    n, m = a.shape[0], bw.shape[1]
    size = n + 4 * m + 1
    z = np.zeros((size, size))
    z[:n, :n] = output_dt * a
    z[:n, n:n + m] = output_dt * bw  # w = u₀
    z[:n, n + m:n + 2 * m] = bwd  # ẇ·Δt = u₁ = w'(s), so Δt·B_ẇ·ẇ = B_ẇ u₁
    z[:n, -1] = output_dt * f0
    for i in range(3):  # u_i' = u_{i+1}: the chain of integrators of the cubic
        z[n + i * m:n + (i + 1) * m, n + (i + 1) * m:n + (i + 2) * m] = np.eye(m)
    return z


def discrete_matrices(terms: dict, output_dt: float) -> dict:
    """A_d (n × n), E (n × 4m: E_0 … E_3 side by side, acting on c₀ … c₃), e0 (n) of
    x_{k+1} = A_d x_k + E c_k + e₀ over one output interval of output_dt (s), from one expm."""
    n, m = terms["A"].shape[0], terms["B_w"].shape[1]
    e = balanced_expm(step_generator(terms, output_dt))
    gamma = e[:n, n:n + 4 * m]
    scale = np.repeat([float(factorial(j)) for j in range(4)], m)  # u(0) = (c₀, c₁, 2c₂, 6c₃)
    return {"A_d": e[:n, :n], "E": gamma * scale[None, :], "e0": e[:n, -1]}


def step_matrix(terms: dict, output_dt: float) -> np.ndarray:
    """M (n + n_y) × (n + 4m + 1) of [x_{k+1}; y_k] = M [x_k; c_k; 1]."""
    d = discrete_matrices(terms, output_dt)
    n, m = terms["A"].shape[0], terms["B_w"].shape[1]
    n_y = terms["C"].shape[0]
    f = np.zeros((n_y, 4 * m))
    f[:, :m] = terms["D"]
    f[:, m:2 * m] = terms["D_wdot"] / output_dt  # ẇ_k = c₁/Δt at s = 0
    top = np.hstack([d["A_d"], d["E"], d["e0"][:, None]])
    bottom = np.hstack([terms["C"], f, terms["y0"][:, None]])
    return np.vstack([top, bottom])


@lru_cache(maxsize=MAP_CACHE_SIZE)
def _cached_map(system, output_dt: float, key: bytes) -> np.ndarray:
    step = step_matrix(affine_terms(system, np.frombuffer(key, dtype=float)), output_dt)
    step.setflags(write=False)
    return step


def discrete_map(system, output_dt: float, parameters) -> np.ndarray:
    """The step matrix M of `system` at these parameters over output_dt (s), from the LRU cache of
    (System, output_dt, p): built once per distinct p."""
    p = np.ascontiguousarray(np.asarray(parameters, dtype=float).ravel())
    return _cached_map(system, float(output_dt), p.tobytes())


def map_builds() -> int:
    """How many discrete maps have been built in this process (the LRU's misses)."""
    return _cached_map.cache_info().misses


@lru_cache(maxsize=None)
def structural_pattern(system) -> bytes:
    """The structural nonzero pattern of the System's step matrix M (column-major bits): the key of
    its block Function. From the sparsity of the symbolic affine terms (A … y₀ as CasADi builds
    them, whatever the parameters' values), and for the exponential's blocks the reachability of the
    augmented matrix's graph (e^Z has no nonzero where no path of Z leads), so it is the same for
    every parameter vector and every output interval: a sweep over any number builds one block.
    An entry that is numerically zero at some p but not structurally is simply multiplied by zero."""
    terms = require_affine(system)
    shape = {name: (terms.size1_out(i), terms.size2_out(i)) for i, name in enumerate(terms.name_out())}
    nonzero = {}
    for i, name in enumerate(terms.name_out()):
        rows, cols = terms.sparsity_out(i).get_triplet()
        bits = np.zeros(shape[name], dtype=bool)
        bits[rows, cols] = True
        nonzero[name] = bits
    n, m = shape["A"][0], shape["B_w"][1]
    n_y = shape["C"][0]
    size = n + 4 * m + 1
    z = np.zeros((size, size), dtype=bool)  # the pattern of discrete_matrices' augmented matrix
    z[:n, :n] = nonzero["A"]
    z[:n, n:n + m] = nonzero["B_w"]
    z[:n, n + m:n + 2 * m] = nonzero["B_wdot"]
    z[:n, -1] = nonzero["f0"].ravel()
    for i in range(3):
        z[n + i * m:n + (i + 1) * m, n + (i + 1) * m:n + (i + 2) * m] = np.eye(m, dtype=bool)
    reach = z | np.eye(size, dtype=bool)
    while True:  # transitive closure by squaring: paths of length ≤ 2^k
        wider = reach | ((reach.astype(np.int64) @ reach.astype(np.int64)) > 0)
        if (wider == reach).all():
            break
        reach = wider
    pattern = np.zeros((n + n_y, n + 4 * m + 1), dtype=bool)
    pattern[:n, :n + 4 * m] = reach[:n, :n + 4 * m]
    pattern[:n, -1] = reach[:n, -1]
    pattern[n:, :n] = nonzero["C"]
    pattern[n:, n:n + m] = nonzero["D"]
    pattern[n:, n + m:n + 2 * m] = nonzero["D_wdot"]
    pattern[n:, -1] = nonzero["y0"].ravel()
    return np.packbits(pattern.ravel(order="F")).tobytes()


@lru_cache(maxsize=64)
def block_function(n: int, n_c: int, n_y: int, steps: int = BLOCK, pattern: bytes | None = None) -> ca.Function:
    """`steps` steps of [x_{k+1}; y_k] = M [x_k; c_k; 1]: (x0, c[n_c × steps], M) -> (x at the
    end, y[n_y × steps]). The input terms of the whole block are one product, the outputs another.
    M is an input with the nonzero `pattern` of `structural_pattern` (None: dense): the products
    skip its zeros (the output rows are sparse: 75 of 600 entries for the passive aircraft)."""
    sparsity = _sparsity((n + n_y, n + n_c), pattern)
    x0 = ca.MX.sym("x", n)
    c = ca.MX.sym("c", n_c, steps)
    m = ca.MX.sym("M", sparsity)
    a = m[:n, :n]
    driven = ca.horzsplit(ca.densify(ca.mtimes(m[:n, n:], c)))  # E c_k + e₀ of every step, in one product
    x, states = x0, []
    for j in range(steps):
        states.append(x)
        x = ca.densify(ca.mtimes(a, x) + driven[j])
    y = ca.densify(ca.mtimes(m[n:, :n], ca.horzcat(*states)) + ca.mtimes(m[n:, n:], c))
    return ca.Function(f"exact_block_{n}_{n_c}_{n_y}_{steps}", [x0, c, m], [x, y], ["x0", "c", "M"], ["xf", "y"])


def _sparsity(shape: tuple, pattern: bytes | None) -> ca.Sparsity:
    """The Sparsity of M from `structural_pattern`'s column-major bits (None: dense)."""
    if pattern is None:
        return ca.Sparsity.dense(*shape)
    bits = np.unpackbits(np.frombuffer(pattern, dtype=np.uint8), count=shape[0] * shape[1])
    cols, rows = np.divmod(np.flatnonzero(bits), shape[0])  # column-major bits
    return ca.Sparsity.triplet(shape[0], shape[1], rows.tolist(), cols.tolist())


@lru_cache(maxsize=64)
def step_function(n: int, n_c: int, n_y: int, pattern: bytes | None = None) -> ca.Function:
    """One step, SX: (x, c_k, M) -> (x_{k+1}, y_k) of [x_{k+1}; y_k] = M [x_k; c_k; 1], M symbolic
    with the nonzero `pattern` (its structural zeros are skipped, its numbers are an input)."""
    x = ca.SX.sym("x", n)
    c = ca.SX.sym("c", n_c)
    m = ca.SX.sym("M", _sparsity((n + n_y, n + n_c), pattern))
    z = ca.densify(ca.mtimes(m, ca.vertcat(x, c)))
    return ca.Function(f"exact_step_{n}_{n_c}_{n_y}", [x, c, m], [z[:n], z[n:]], ["x", "c", "M"], ["xn", "y"])


@lru_cache(maxsize=64)
def compiled_block(n: int, n_c: int, n_y: int, steps: int = BLOCK, pattern: bytes | None = None) -> ca.Function | None:
    """`block_function`'s block (same inputs, outputs and sparsity) as compiled code: `steps` calls
    of `step_function` in one MX Function, code-generated (the step once, the calls as a list) and
    compiled through models.compiled, whose disk cache keys it by that source: by the sizes and
    the pattern, so one build serves every parameter vector and every process. None when there is
    no C compiler or compiling failed (models.compiled records the note): the caller runs the
    interpreted block."""
    step = step_function(n, n_c, n_y, pattern)
    x0 = ca.MX.sym("x", n)
    c = ca.MX.sym("c", n_c, steps)
    m = ca.MX.sym("M", step.sparsity_in(2))
    x, outputs = x0, []
    for c_k in ca.horzsplit(c):
        x, y_k = step(x, c_k, m)
        outputs.append(y_k)
    block = ca.Function(f"exact_cblock_{n}_{n_c}_{n_y}_{steps}", [x0, c, m], [x, ca.horzcat(*outputs)],
                        ["x0", "c", "M"], ["xf", "y"])
    built = compiled(block, flags=COMPILE_FLAGS)
    return None if built is block else built


def recursion_for(system, compile: bool = True) -> ca.Function:
    """The block Function of the recursion for this System: its sizes and the structural pattern of
    its step matrix (`structural_pattern`), so one block serves every parameter vector. Compiled
    (`compiled_block`) unless `compile` is False or there is no C compiler; else interpreted
    (`block_function`). Both take (x0, c[n_c × BLOCK], M's nonzeros) -> (xf, y)."""
    sizes = (system.n_states, 4 * system.n_inputs + 1, len(system.output_names), BLOCK, structural_pattern(system))
    block = compiled_block(*sizes) if compile else None
    return block if block is not None else block_function(*sizes)


def run_recursion(block: ca.Function, step: np.ndarray, inputs: np.ndarray, x0) -> np.ndarray:
    """y (n_y × columns) of the recursion from x0 over the input columns (a whole number of the
    block's steps: `step_inputs`), block after block through one FunctionBuffer bound to NumPy
    memory: each call reads its slice of the inputs and writes its slice of the outputs in place."""
    n, n_c, steps, n_y = block.size1_in(0), block.size1_in(1), block.size2_in(1), block.size1_out(1)
    n_cols = inputs.shape[1]
    if inputs.shape[0] != n_c or n_cols % steps:
        raise ValueError(f"{block.name()}: inputs of shape {inputs.shape}, need {n_c} rows and a multiple of {steps} "
                         f"columns")
    flat_c = np.asarray(inputs, dtype=float).ravel(order="F")  # column-major: a block's columns are contiguous
    y = np.empty(n_y * n_cols)
    x = np.array(x0, dtype=float).ravel()
    x_end = np.empty(n)
    rows, cols = block.sparsity_in(2).get_triplet()
    m = np.ascontiguousarray(np.asarray(step, dtype=float)[rows, cols])  # M's nonzeros in the block's order
    _drive(block, x, x_end, m, flat_c, steps * n_c, [y[b * steps * n_y:(b + 1) * steps * n_y]
                                                      for b in range(n_cols // steps)])
    return y.reshape(n_cols, n_y).T


def _drive(f: ca.Function, x: np.ndarray, x_end: np.ndarray, m: np.ndarray, flat_c: np.ndarray, width: int,
           outputs: list) -> None:
    """Call the block (or its map) `f` once per entry of `outputs` (flat arrays it writes in place),
    through one FunctionBuffer bound to NumPy memory: call b reads flat_c[b·width:(b+1)·width],
    starts from x and leaves its end state there (x_end, then copied)."""
    buffer, evaluate = f.buffer()
    buffer.set_arg(0, memoryview(x))
    buffer.set_arg(2, memoryview(m))
    buffer.set_res(0, memoryview(x_end))
    for b, out in enumerate(outputs):
        buffer.set_arg(1, memoryview(flat_c[b * width:(b + 1) * width]))
        buffer.set_res(1, memoryview(out))
        evaluate()
        if buffer.ret() != 0:
            raise RuntimeError(f"{f.name()}: evaluation failed (return code {buffer.ret()})")
        x[:] = x_end


def record_outputs(system, coeffs: np.ndarray, parameters, output_dt: float, x0, compile: bool = True) -> np.ndarray:
    """The outputs y (n_y × N+1) at t_0 … t_N of `system` from x0 under the per-interval cubics
    `coeffs` (4·n_inputs × N, simulation.input_cubics), by the discrete map at these parameters.
    `compile`: the compiled block where a C compiler is found (`recursion_for`), else interpreted."""
    step = discrete_map(system, output_dt, parameters)
    n = np.shape(coeffs)[1]
    return run_recursion(recursion_for(system, compile), step, step_inputs(coeffs, system.n_inputs), x0)[:, :n + 1]


@lru_cache(maxsize=16)
def _mapped_block(block: ca.Function, cases: int, threads: int = 1) -> ca.Function:
    """`block` over `cases` step matrices in one call: CasADi's map (serial, or on `threads` threads),
    the input columns shared (not repeated); the compiled block is called `cases` times from
    CasADi, nothing is compiled anew."""
    if threads > 1:
        return block.map(f"{block.name()}_x{cases}_t{threads}", "thread", cases, [1], [],
                         {"max_num_threads": threads})
    return block.map(f"{block.name()}_x{cases}", "serial", cases, [1], [])


def record_outputs_batch(system, coeffs: np.ndarray, parameter_matrix, output_dt: float, x0s=None,
                         compile: bool = True, threads: int = 1) -> np.ndarray:
    """The outputs (K × n_y × N+1) of `record_outputs` for each row of `parameter_matrix` (K ×
    n_parameters, K step matrices of the one structural pattern) under the same cubics `coeffs`,
    from the rows of `x0s` (K × n_states; default rest): one call of the mapped block per BLOCK of
    steps for every case. Equal to K calls of `record_outputs` (the same block, the same numbers)."""
    p = np.atleast_2d(np.asarray(parameter_matrix, dtype=float))
    cases, n = p.shape[0], system.n_states
    x = np.zeros((cases, n)) if x0s is None else np.array(np.atleast_2d(x0s), dtype=float)
    if x.shape != (cases, n):
        raise ValueError(f"x0s of shape {x.shape}, need ({cases}, {n})")
    block = recursion_for(system, compile)
    f = _mapped_block(block, cases, threads)
    inputs = step_inputs(coeffs, system.n_inputs)
    n_c, steps, n_y = block.size1_in(1), block.size2_in(1), block.size1_out(1)
    n_cols = inputs.shape[1]
    rows, cols = block.sparsity_in(2).get_triplet()
    m = np.concatenate([np.asarray(discrete_map(system, output_dt, row))[rows, cols] for row in p])
    flat_c = inputs.ravel(order="F")  # a view: step_inputs is column-major
    y = np.empty((n_cols // steps, cases, steps, n_y))  # each block's output as the map lays it out
    x = np.ascontiguousarray(x.ravel())  # n × K column-major: each case's state contiguous
    x_end = np.empty_like(x)
    _drive(f, x, x_end, m, flat_c, steps * n_c, [y[b].reshape(-1) for b in range(n_cols // steps)])
    record = y.transpose(1, 3, 0, 2).reshape(cases, n_y, n_cols)
    return record[:, :, :np.shape(coeffs)[1] + 1]


def step_inputs(coeffs: np.ndarray, n_inputs: int) -> np.ndarray:
    """The recursion's input columns: each interval's cubic coefficients and a 1, then for the final
    sample the last cubic re-expanded at s = 1 (value and s-rate; what y_N needs), padded with zero
    columns to whole blocks. Column-major (Fortran order): a block's columns are contiguous, so
    `run_recursion` passes slices of it without a copy."""
    coeffs = np.asarray(coeffs, dtype=float)
    n = coeffs.shape[1]
    n_cols = -(-(n + 1) // BLOCK) * BLOCK
    out = np.zeros((n_cols, 4 * n_inputs + 1)).T
    out[:4 * n_inputs, :n] = coeffs
    last = coeffs[:, -1].reshape(4, n_inputs)  # c₀ … c₃ of the last interval
    out[:n_inputs, n] = last.sum(axis=0)
    out[n_inputs:2 * n_inputs, n] = last[1] + 2 * last[2] + 3 * last[3]
    out[-1, :n + 1] = 1.0
    return out


__all__ = ["BLOCK", "COMPILE_FLAGS", "METHOD", "affine_terms", "block_function", "compiled_block", "discrete_map",
           "discrete_matrices", "is_affine", "map_builds", "record_outputs", "record_outputs_batch", "recursion_for",
           "require_affine", "run_recursion", "step_function", "step_inputs", "step_matrix", "structural_pattern"]
