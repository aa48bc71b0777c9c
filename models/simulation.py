"""Time simulation: one `System` (a CasADi ODE with exogenous inputs and outputs), two integrator
paths that see identical inputs, and one results object.

Inputs. Over each output interval [t_k, t_k + Δt] every exogenous signal w (runway elevation, later
references) is represented by the cubic through its exact values at s = 0, 1/3, 2/3, 1
(s = (t − t_k)/Δt); its rate is that cubic's derivative. Both integrators evaluate this cubic at
their own stage times, so there is no zero-order hold: a piecewise-linear input whose knots lie on
the output grid is represented exactly, and a smooth one to O(Δt⁴).

Paths. `cvodes`: SUNDIALS CVODES (BDF, tight tolerances), the cubics' coefficients passed as
piecewise-constant integrator controls; CVODES does not restart when a control changes, so the
record is integrated in pieces that restart at every input kink (`restart_pieces`). `fixed`:
classic RK4 with n_sub steps per output interval; a block of a few intervals is JIT-compiled when a
C compiler is available and `mapaccum`-ed over the record (docs/model.md §2 and the field notes: JIT a
step, never the whole map), then called through a FunctionBuffer on NumPy memory. `exact` (a
System affine in its state and inputs): the discrete map of one output interval from one matrix
exponential (models.exact), its recursion compiled when a C compiler is available; `auto` (the
study default) is exact where the System is affine, fixed otherwise.

Functions and integrators are built once per (system, grid, options) and cached; the parameter
vector is always a symbolic input. No file I/O here.
"""
from __future__ import annotations

import difflib
import hashlib
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from .compiled import compiled, find_compiler
from .errors import DivergenceError, SolverError
from .exact import METHOD as EXACT_METHOD, block_function, compiled_block, discrete_map, is_affine, map_builds, \
    record_outputs, recursion_for, require_affine
from .parameters import GEARS
from .plant import N_STATES, PLANT_OUTPUT_NAMES, PLANT_PARAMETER_NAMES, plant_function, plant_output_function

# `auto`: `exact` for a System affine in its state and inputs (models.exact), else `fixed`.
INTEGRATORS = ("auto", "exact", "fixed", "cvodes")
# Largest RK4 step of the fixed path (s), chosen from measurement (tests/models/test_plant.py and
# test_simulation.py). Stability alone allows ≈ 1 ms (fastest real pole ≈ −2700 s⁻¹, RK4 stable for
# h·|λ| ≲ 2.78). Accuracy, worst column against CVODES in units of its peak: paper bumps 6.9e-4 at
# 1 ms, 8.9e-6 at 0.5 ms; class-E random at 5 m/s (slope kinks every 10 ms excite the 190–430 Hz
# wheel poles), seeds 1–3: `delayed` 5.6e-3 at 0.5 ms and 4.7e-5 at 0.2 ms, `independent` 1.1–2.1e-4
# at 0.2 ms, 0.5–0.9e-4 at 1/6 ms, 1.5–2.7e-5 at 0.125 ms; class E at 55.5 m/s (knots 0.9 ms apart,
# off the grid) 2.2e-4 at 0.2 ms, 3.2e-5 at 0.125 ms. 0.125 ms meets 1e-4 on all with ≥ 3× margin.
DEFAULT_MAX_STEP = 1.25e-4
# Output intervals per compiled block, tried in order (the first that divides the record wins).
# Few sizes, so that few blocks are ever JIT-compiled.
BLOCK_SIZES = (10, 8, 5, 4, 2, 1)
# Output intervals per call of the fixed path (fixed_chunk): measured on the passive 10-s case, a
# 1000-interval mapaccum builds in ≈ 0.15 s against 1.4 s for the whole 10 000, and ten calls cost
# no more than one; a 100-s record is a hundred calls of the same Function.
CHUNK_INTERVALS = 1000
MAX_BLOCK_STEPS = 16  # 2 intervals of 8 steps: ≈ 2.4 s to compile, ≈ 19 ms per 10-s passive run
# No compiled Function ever unrolls more than MAX_BLOCK_STEPS RK4 steps: compile time grows with
# the unrolled code (an output interval of 4000 steps, output_dt 0.5 s at the default step, did not
# finish compiling in 4 min). An interval of more steps is a chunk of ≤ MAX_BLOCK_STEPS steps
# `mapaccum`-ed inside the interval (rk4_interval), with the same steps in the same order.
# Largest number of RK4 steps of one fixed-path run (output intervals × steps per interval): 125 ×
# the paper's 10-s case (8e4 steps), ≈ 5 s JIT-compiled and ≈ 10 min interpreted (jit: false,
# ≈ 55 µs a step): beyond it a too-small max_step is refused at validation (activegear.study).
MAX_TOTAL_STEPS = 10_000_000
# The RK4 block is compiled on the machine that runs it, so -march=native is safe; measured on the
# 10-s PID case: -O2 39.5 ms, -O3 -march=native 29.5 ms (no -ffast-math: it would change results).
JIT_FLAGS = ["-O3", "-march=native"]
CVODES_TOLERANCES = {"reltol": 1e-10, "abstol": 1e-12}

# Divergence: a record is a run failure (DivergenceError) once any column is non-finite or beyond
# a bound no aircraft on its gears can reach while still being a response rather than an
# explosion. Strut deflection and tyre compression are bounded by the hardware (strokes and tyre
# deflections are < 1 m): 10 m is ten times any stroke. Bounce and wheel displacements follow the
# runway, so their bound is 10 m beyond the largest runway elevation of the record. Pitch and roll
# beyond π/2 rad put the aircraft on its tail or wing. 1e4 m/s² (≈ 1000 g) on the fuselage, or 1e4
# rad/s² in pitch or roll, destroys any airframe (taxiing sees < 10 m/s²). The bounds are far from
# every real result (the paper's cases peak at 0.1 m and 5 m/s²) and reached within a few
# milliseconds by a diverging loop (G = 1e12 under paper coupling: bounce 10 m at 0.02 s).
DIVERGENCE_TRAVEL = 10.0  # m
_GEAR_NAMES = GEARS
DIVERGENCE_BOUNDS = {  # column -> (bound, unit, whether it is beyond the largest runway elevation)
    **{f"{q}_{g}": (DIVERGENCE_TRAVEL, "m", False) for q in ("strut", "tyre_compression") for g in _GEAR_NAMES},
    **{f"wheel_{g}": (DIVERGENCE_TRAVEL, "m", True) for g in _GEAR_NAMES},
    "bounce": (DIVERGENCE_TRAVEL, "m", True),
    "pitch": (np.pi / 2, "rad", False),
    "roll": (np.pi / 2, "rad", False),
    "bounce_acc": (1e4, "m/s²", False),
    "pitch_acc": (1e4, "rad/s²", False),
    "roll_acc": (1e4, "rad/s²", False),
}  # every other column (rates, forces, valve, …) must be finite
# CVODES runs piece by piece; it stops early once a plant state (the first N_STATES of every
# System here: displacements in m and rad, their rates) is this large — a physical run stays below
# 1e2 — and the outputs then name the column. Controller states are left out: a PID's integral
# can legitimately track a huge command through its anti-windup (gains of 1e6).
STATE_ABORT = 1e6
# CVODES steps allowed per output interval (at 1 ms; in proportion for longer ones). Real runs take
# 3–100; a loop that chatters on a switch (a valve limit under gains of 1e6 with paper coupling)
# takes 5 000–35 000 steps a millisecond — hours for a 10-s record — and fails here with
# CV_TOO_MUCH_WORK, a SolverError, instead.
CVODES_STEPS_PER_MS = 10_000

# Lagrange basis at s = 0, 1/3, 2/3, 1 -> monomial coefficients: c = CUBIC_FIT @ w_samples.
_NODES = np.array([0.0, 1 / 3, 2 / 3, 1.0])
CUBIC_FIT = np.linalg.inv(np.vander(_NODES, 4, increasing=True))


class ParameterNameError(KeyError, ValueError):
    """A parameter name a System does not have (or a System without parameter names)."""

    def __str__(self):  # KeyError would print the message as a quoted repr
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class System:
    """ẋ = ode(x, w, ẇ, p), y = outputs(x, w, ẇ, p). w: exogenous signals (n_inputs), p: parameters.
    `input_names` and `output_names` label w and y; `name` names it in messages and built
    Functions. Caches key a System by `structure_key` (its graph), never by its name alone.
    `parameter_names` names every entry of p, in order (every System built here and by the laws has
    them; () only for a System built elsewhere without): code outside the module that builds a
    System sets and reads p by name (`parameter_vector`, `parameter_index`, `parameter_value`),
    never by position."""

    name: str
    ode: ca.Function
    outputs: ca.Function
    n_states: int
    n_inputs: int
    n_parameters: int
    input_names: tuple
    output_names: tuple
    parameter_names: tuple = ()

    def __post_init__(self):
        names = tuple(self.parameter_names)
        if names and len(names) != self.n_parameters:
            raise ValueError(f"System {self.name!r}: {len(names)} parameter names for {self.n_parameters} parameters")
        if isinstance(self.ode, ca.Function) and self.ode.numel_in(3) != self.n_parameters:
            raise ValueError(f"System {self.name!r}: n_parameters {self.n_parameters}, but its ode takes "
                             f"{self.ode.numel_in(3)} parameters")
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"System {self.name!r}: parameter names repeated: {', '.join(repeated)}")
        # frozen: set through object; the slots are derived from the names, not a field of their own
        object.__setattr__(self, "parameter_names", names)
        object.__setattr__(self, "_parameter_slots", {n: i for i, n in enumerate(names)})

    def parameter_index(self, name: str) -> int:
        """Position of the parameter `name` in this System's parameter vector. Raises
        ParameterNameError (a KeyError and a ValueError) naming the system and the close names."""
        try:
            return self._parameter_slots[name]
        except (KeyError, TypeError):
            pass
        if not self.parameter_names:
            raise ParameterNameError(f"System {self.name!r} has no parameter names (asked for {name!r})")
        close = difflib.get_close_matches(str(name), self.parameter_names, n=4, cutoff=0.5)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise ParameterNameError(f"System {self.name!r} has no parameter {name!r}{hint} "
                                 f"(its parameters: {', '.join(self.parameter_names)})")

    def parameter_indices(self, names) -> list[int]:
        """Positions of the parameters `names`, in the order given."""
        return [self.parameter_index(n) for n in names]

    def _checked(self, vector) -> np.ndarray:
        out = np.array(vector, dtype=float)
        if out.shape != (self.n_parameters,):
            raise ValueError(f"System {self.name!r}: a parameter vector has {self.n_parameters} entries, "
                             f"got shape {out.shape}")
        return out

    def parameter_vector(self, base, values: dict | None = None, /, **named) -> np.ndarray:
        """A copy of the parameter vector `base` (length n_parameters) with the entries named in
        `values` and `named` set, e.g. `parameter_vector(base, kp_nose=0.2)`; each value is a number
        in the unit of its parameter."""
        out = self._checked(base)
        for name, value in {**(values or {}), **named}.items():
            out[self.parameter_index(name)] = float(value)
        return out

    def parameter_value(self, vector, name: str) -> float:
        """The entry `name` of the parameter vector `vector`."""
        return float(self._checked(vector)[self.parameter_index(name)])

    def parameter_values(self, vector) -> dict:
        """{name: value} of every entry of the parameter vector `vector`, in order."""
        if not self.parameter_names:
            raise ParameterNameError(f"System {self.name!r} has no parameter names")
        return dict(zip(self.parameter_names, map(float, self._checked(vector))))

    @property
    def structure_key(self) -> str:
        """sha256 of what the System computes: its name, sizes and signal names, and the serialised
        graphs of its ode and outputs Functions (every number in them included; the parameters are
        symbolic inputs, so their values are not). The key of every cache of Functions built from a
        System: two Systems that share a name but not a graph never share an entry, and one System
        rebuilt (the same graph anew) hits the entries of the first. Computed once per System."""
        key = self.__dict__.get("_structure_key")
        if key is None:
            digest = hashlib.sha256()
            for part in (self.name, self.n_states, self.n_inputs, self.n_parameters, self.input_names,
                         self.output_names, self.parameter_names):
                digest.update(repr(part).encode())
            for function in (self.ode, self.outputs):
                digest.update(_graph_of(function).encode())
            key = digest.hexdigest()
            object.__setattr__(self, "_structure_key", key)
        return key

    def __hash__(self):
        return hash(self.structure_key)

    def __eq__(self, other):
        return isinstance(other, System) and (other is self or other.structure_key == self.structure_key)


def _graph_of(function) -> str:
    """A Function's serialised graph; for what CasADi cannot serialise (or a duck-typed callable),
    its identity in this process: then only that very object is ever the same System."""
    if isinstance(function, ca.Function):
        try:
            return function.serialize()
        except RuntimeError:
            pass
    return f"object:{id(function)}"


@lru_cache(maxsize=None)
def passive_system(coupling: str = "consistent") -> System:
    """The passive aircraft: w = runway elevation under nose, left, right (m); F_a = 0."""
    plant, out = plant_function(coupling), plant_output_function(coupling)
    x = ca.SX.sym("x", N_STATES)
    w, w_rate = ca.SX.sym("w", 3), ca.SX.sym("w_rate", 3)
    p = ca.SX.sym("p", plant.size1_in(4))
    zero = ca.DM.zeros(3)
    ode = ca.Function("passive_ode", [x, w, w_rate, p], [plant(x, w, w_rate, zero, p)])
    y = ca.Function("passive_outputs", [x, w, w_rate, p], [out(x, w, w_rate, zero, p)])
    return System(f"passive_{coupling}", ode, y, N_STATES, 3, p.numel(),
                  ("ug_nose", "ug_left", "ug_right"), PLANT_OUTPUT_NAMES, PLANT_PARAMETER_NAMES)


@dataclass(frozen=True)
class TimeGrid:
    """Output grid t = 0, Δt, …, N·Δt (s)."""

    duration: float
    output_dt: float

    @property
    def n_intervals(self) -> int:
        return int(round(self.duration / self.output_dt))

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.n_intervals + 1) * self.output_dt

    def sample_times(self) -> np.ndarray:
        """Times at which the inputs are sampled: every interval at s = 0, 1/3, 2/3 (and the end)."""
        n = self.n_intervals
        return (np.arange(3 * n + 1) / 3.0) * self.output_dt


def input_cubics(grid: TimeGrid, signal) -> np.ndarray:
    """Coefficients (4·n_inputs, N) of the per-interval cubic in s of each input column.
    `signal(t) -> (len(t), n_inputs)` must give exact values."""
    values = np.asarray(signal(grid.sample_times()), dtype=float)
    n, m = grid.n_intervals, values.shape[1]
    # interval k's four samples are values[3k], …, values[3k + 3]: four strided views, and the fit is
    # one (4 × 4)·(4 × N·n_inputs) product (3× faster than N batched 4 × 4 products)
    stacked = np.stack([values[j:3 * n + j:3] for j in range(4)])  # (4, N, n_inputs)
    coeffs = (CUBIC_FIT @ stacked.reshape(4, -1)).reshape(4, n, m)  # c0..c3 of every interval and input
    return coeffs.transpose(1, 0, 2).reshape(n, -1).T  # rows: c0 of every input, then c1, …


def _cubic_eval(coeffs, s, n_inputs, dt):
    """Symbolic value and time-rate of the cubic at s ∈ [0, 1]."""
    c = [coeffs[j * n_inputs:(j + 1) * n_inputs] for j in range(4)]
    value = c[0] + s * (c[1] + s * (c[2] + s * c[3]))
    rate = (c[1] + s * (2 * c[2] + 3 * s * c[3])) / dt
    return value, rate


def compiler_available() -> bool:
    """Whether a C compiler is found (models.compiled: $CC, gcc or cc): whether jit compiles."""
    return find_compiler() is not None


@lru_cache(maxsize=None)
def cvodes_piece(system: System, output_dt: float, n_intervals: int) -> ca.Function:
    """CVODES over n_intervals output intervals from local time 0, inputs as per-interval controls
    [local start time, cubic coefficients]. One call is one fresh CVODES start."""
    x = ca.SX.sym("x", system.n_states)
    t = ca.SX.sym("t")
    control = ca.SX.sym("u", 1 + 4 * system.n_inputs)
    p = ca.SX.sym("p", system.n_parameters)
    s = (t - control[0]) / output_dt
    w, w_rate = _cubic_eval(control[1:], s, system.n_inputs, output_dt)
    dae = {"x": x, "t": t, "u": control, "p": p, "ode": system.ode(x, w, w_rate, p)}
    steps = min(max(CVODES_STEPS_PER_MS, CVODES_STEPS_PER_MS * output_dt / 1e-3), 1e9)
    opts = dict(CVODES_TOLERANCES, max_num_steps=int(steps))
    grid = list(output_dt * np.arange(1, n_intervals + 1))
    return ca.integrator(f"cvodes_{system.name}_{n_intervals}", "cvodes", dae, 0.0, grid, opts)


def restart_pieces(n_intervals: int, breakpoints: np.ndarray, output_dt: float) -> list[tuple[int, int]]:
    """(first interval, number of intervals) of each CVODES run. CVODES must restart wherever the
    input's slope jumps (it does not restart by itself when a control changes, and fails its error
    test on a random runway's kinks otherwise): at both grid points around every breakpoint.
    Each segment is covered by power-of-two pieces so only ~log2(N) integrators are ever built."""
    k = np.asarray(breakpoints, dtype=float).ravel() / output_dt
    k = k[np.isfinite(k) & (k > 0) & (k < n_intervals)]
    near = np.concatenate([np.floor(k + 1e-9), np.ceil(k - 1e-9)]).astype(np.int64)
    near = near[(near > 0) & (near < n_intervals)]
    cuts = [int(c) for c in np.unique(np.concatenate([[0, n_intervals], near]))]
    pieces = []
    for start, end in zip(cuts[:-1], cuts[1:]):
        while start < end:
            length = 1 << ((end - start).bit_length() - 1)
            pieces.append((start, length))
            start += length
    return pieces


def substeps(output_dt: float, max_step: float = DEFAULT_MAX_STEP) -> int:
    """Number of RK4 steps per output interval so that the step is ≤ max_step."""
    return max(1, int(np.ceil(output_dt / max_step - 1e-9)))


def block_size(n_intervals: int, n_sub: int = 2) -> int:
    """Output intervals per compiled block: the first of BLOCK_SIZES that divides n_intervals and
    keeps the block within MAX_BLOCK_STEPS RK4 steps (compile time grows with the block).
    Blocks amortise the per-call overhead of `mapaccum` (measured: 10 000 single-interval calls
    cost ≈ 20 ms whatever the step; the arithmetic itself is a few ms)."""
    return next(k for k in BLOCK_SIZES if n_intervals % k == 0 and (k * n_sub <= MAX_BLOCK_STEPS or k == 1))


@lru_cache(maxsize=None)
def rk4_block(system: System, output_dt: float, n_sub: int, n_block: int, jit: bool,
              derivatives: tuple = ()) -> ca.Function:
    """n_block output intervals of n_sub classic RK4 steps each, inputs from each interval's cubic.
    (x0, C[4·n_inputs × n_block], p) -> (x at the block's end, outputs y at each interval's start).
    `jit`: compiled through the persistent cache, with `derivatives` (see _compiled)."""
    x0 = ca.SX.sym("x", system.n_states)
    coeffs = ca.SX.sym("c", 4 * system.n_inputs, n_block)
    p = ca.SX.sym("p", system.n_parameters)
    h = 1.0 / n_sub  # step in s = (t − t_k)/Δt

    x, outputs = x0, []
    for k in range(n_block):
        def f(state, s, c=coeffs[:, k]):
            w, w_rate = _cubic_eval(c, s, system.n_inputs, output_dt)
            return system.ode(state, w, w_rate, p) * output_dt  # d/ds

        w0, w0_rate = _cubic_eval(coeffs[:, k], 0.0, system.n_inputs, output_dt)
        outputs.append(system.outputs(x, w0, w0_rate, p))
        for j in range(n_sub):
            s = j * h
            k1 = f(x, s)
            k2 = f(x + 0.5 * h * k1, s + 0.5 * h)
            k3 = f(x + 0.5 * h * k2, s + 0.5 * h)
            k4 = f(x + h * k3, s + h)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    block = ca.Function(f"rk4_{system.name}_{n_sub}x{n_block}", [x0, coeffs, p], [x, ca.horzcat(*outputs)],
                        ["x0", "c", "p"], ["xf", "y"], _function_options(system, jit))
    return _compiled(block, jit, derivatives)


def _function_options(system: System, jit: bool) -> dict:
    """Options of an RK4 block or chunk, built plain (compiled afterwards by `_compiled`)."""
    # Common-subexpression elimination shares the parameter-only terms (Tᵀ Ks T, M⁻¹ …) across the
    # block's stages: 21 729 -> 12 617 instructions for 2 × 8 steps.
    return {"cse": True}


def _compiled(function: ca.Function, jit: bool, derivatives: tuple) -> ca.Function:
    """The block as compiled code from the persistent cache (models.compiled) when `jit`, else as
    built (interpreted). `derivatives` ("reverse", "forward"…) are compiled into the same library:
    only those can be taken of a compiled block (the NLP asks for them, simulations need none)."""
    if not jit:
        return function
    return compiled(function, derivatives=derivatives, flags=JIT_FLAGS)


def chunk_split(n_sub: int) -> tuple[int, int, int]:
    """(m, q, r): an interval of n_sub > MAX_BLOCK_STEPS steps as q chunks of m steps, then r.
    m is the largest divisor of n_sub within MAX_BLOCK_STEPS when it is at least half of it (one
    compiled chunk), else MAX_BLOCK_STEPS with a remainder chunk of r < m steps (two)."""
    divisor = next(m for m in range(min(n_sub, MAX_BLOCK_STEPS), 0, -1) if n_sub % m == 0)
    m = divisor if 2 * divisor >= MAX_BLOCK_STEPS else MAX_BLOCK_STEPS
    return m, n_sub // m, n_sub % m


@lru_cache(maxsize=None)
def rk4_chunk(system: System, output_dt: float, n_sub: int, m: int, jit: bool,
              derivatives: tuple = ()) -> ca.Function:
    """m classic RK4 steps (m ≤ MAX_BLOCK_STEPS) of an interval of n_sub steps, starting at the
    given step starts: (x, c[4·n_inputs], s[1 × m] (step starts in s = (t − t_k)/Δt), p) -> x.
    The step starts are numbers j/n_sub passed in, so every step is the step rk4_block takes."""
    x0 = ca.SX.sym("x", system.n_states)
    c = ca.SX.sym("c", 4 * system.n_inputs)
    starts = ca.SX.sym("s", 1, m)
    p = ca.SX.sym("p", system.n_parameters)
    h = 1.0 / n_sub

    def f(state, s):
        w, w_rate = _cubic_eval(c, s, system.n_inputs, output_dt)
        return system.ode(state, w, w_rate, p) * output_dt  # d/ds

    x = x0
    for j in range(m):
        s = starts[0, j]
        k1 = f(x, s)
        k2 = f(x + 0.5 * h * k1, s + 0.5 * h)
        k3 = f(x + 0.5 * h * k2, s + 0.5 * h)
        k4 = f(x + h * k3, s + h)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    chunk = ca.Function(f"rk4_{system.name}_{n_sub}_chunk{m}", [x0, c, starts, p], [x], ["x0", "c", "s", "p"], ["xf"],
                        _function_options(system, jit))
    return _compiled(chunk, jit, derivatives)


@lru_cache(maxsize=None)
def rk4_interval(system: System, output_dt: float, n_sub: int, jit: bool,
                 derivatives: tuple = ()) -> ca.Function:
    """One output interval of n_sub > MAX_BLOCK_STEPS RK4 steps without unrolling them: a compiled
    chunk of m steps `mapaccum`-ed q times, then a chunk of the r remaining steps (chunk_split).
    Same signature as rk4_block with n_block = 1: (x0, c[4·n_inputs × 1], p) -> (xf, y at the start)."""
    m, q, r = chunk_split(n_sub)
    x0 = ca.MX.sym("x", system.n_states)
    c = ca.MX.sym("c", 4 * system.n_inputs, 1)
    p = ca.MX.sym("p", system.n_parameters)
    h = 1.0 / n_sub
    steps = np.arange(n_sub) * h  # step j starts at s = j·h, as in rk4_block
    chunk = rk4_chunk(system, output_dt, n_sub, m, jit, derivatives).mapaccum(f"rk4_{system.name}_{n_sub}_{m}x{q}", q, [0], [0])
    x = chunk(x0, ca.repmat(c, 1, q), ca.DM(steps[:q * m].reshape(1, q * m)), ca.repmat(p, 1, q))[:, -1]
    if r:
        x = rk4_chunk(system, output_dt, n_sub, r, jit, derivatives)(x, c, ca.DM(steps[q * m:].reshape(1, r)), p)
    w0, w0_rate = _cubic_eval(c, 0.0, system.n_inputs, output_dt)
    y = system.outputs(x0, w0, w0_rate, p)
    return ca.Function(f"rk4_{system.name}_{n_sub}x1", [x0, c, p], [x, y], ["x0", "c", "p"], ["xf", "y"])


@lru_cache(maxsize=None)
def fixed_integrator(system: System, grid: TimeGrid, max_step: float = DEFAULT_MAX_STEP,
                     jit: bool = True, n_block: int | None = None, derivatives: tuple = (),
                     map_base: int | None = None) -> ca.Function:
    """The RK4 block `mapaccum`-ed over the grid:
    (x0, C[4·n_inputs × N], p) -> (states at the block ends, outputs y at t_0 … t_{N−1}).
    Intervals of more than MAX_BLOCK_STEPS steps are one block each, built by rk4_interval.
    `n_block`: output intervals per block (default: block_size of the grid; it must divide N).
    `derivatives`: compiled into the block's library with it (a compiled block has no others; the
    NLP asks for its adjoint); `map_base`: mapaccum's `base` option (the NLP's, measured).
    Its build grows with N (a 100-s record at 1 ms: ≈ 6.5 s and 300 MB, against 1.4 s for 10 s):
    `simulate` runs long records through one of fixed length (fixed_chunk); the NLP, which
    differentiates the whole record, builds it whole."""
    n_sub = substeps(grid.output_dt, max_step)
    if n_sub > MAX_BLOCK_STEPS:
        n_block, block = 1, rk4_interval(system, grid.output_dt, n_sub, jit, derivatives)
    else:
        n_block = n_block or block_size(grid.n_intervals, n_sub)
        block = rk4_block(system, grid.output_dt, n_sub, n_block, jit, derivatives)
    n_blocks = grid.n_intervals // n_block
    prefix = "nlp_" if derivatives else ""
    mapped = block.mapaccum(f"{prefix}fixed_{system.name}_map", n_blocks, [0], [0],
                            {} if map_base is None else {"base": map_base})
    # A thin MX wrapper so that p is one column (mapaccum maps every non-accumulated input).
    x0 = ca.MX.sym("x0", system.n_states)
    coeffs = ca.MX.sym("c", 4 * system.n_inputs, grid.n_intervals)
    p = ca.MX.sym("p", system.n_parameters)
    ends, outputs = mapped(x0, coeffs, ca.repmat(p, 1, n_blocks))
    return ca.Function(f"{prefix}fixed_{system.name}", [x0, coeffs, p], [ends, outputs],
                       ["x0", "c", "p"], ["x_block_ends", "y"])


def fixed_chunk(system: System, grid: TimeGrid, max_step: float = DEFAULT_MAX_STEP,
                jit: bool = True) -> tuple[ca.Function, int, int]:
    """(the fixed-path Function of one chunk, its output intervals m, intervals per block) for a
    record on `grid`: the same compiled block as the whole record's (block_size of the record, so
    the arithmetic is the same), `mapaccum`-ed over m = the multiple of the block nearest above
    CHUNK_INTERVALS (or the whole record when shorter). `simulate` calls it chunk after chunk, the
    inputs zero-padded past the end: building a 100-s case costs what a 10-s one does."""
    n_sub = substeps(grid.output_dt, max_step)
    n_block = 1 if n_sub > MAX_BLOCK_STEPS else block_size(grid.n_intervals, n_sub)
    m = min(grid.n_intervals, n_block * -(-CHUNK_INTERVALS // n_block))
    return fixed_integrator(system, TimeGrid(m * grid.output_dt, grid.output_dt), max_step, jit, n_block), m, n_block


@lru_cache(maxsize=None)
def _mapped_outputs(system: System, n: int) -> ca.Function:
    """Outputs at n samples; p (input 3) is shared, not mapped."""
    return system.outputs.map(f"{system.name}_outputs_{n}", "serial", n, [3], [])


@dataclass
class SimulationResult:
    """Sampled outputs of one run. `columns` maps each name (inputs as ug_*, then the system's
    outputs) to an array over `t`; `solver` records the path and its wall time (s)."""

    t: np.ndarray
    columns: dict
    solver: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def gear(self, prefix: str) -> np.ndarray:
        """(len(t), 3) array of a per-gear quantity, e.g. gear('strut') -> strut_nose/left/right."""
        return np.column_stack([self.columns[f"{prefix}_{g}"] for g in GEARS])

    def window(self, start: float, end: float, closed: bool = False) -> np.ndarray:
        """Boolean mask of start ≤ t < end (≤ end if closed)."""
        tol = 1e-9
        upper = self.t <= end + tol if closed else self.t < end - tol
        return (self.t >= start - tol) & upper


_BUILDERS = (fixed_integrator, rk4_block, rk4_chunk, rk4_interval, cvodes_piece, _mapped_outputs, block_function,
             compiled_block)


def _builds() -> int:
    """How many Functions the cached builders have built so far in this process."""
    return sum(f.cache_info().misses for f in _BUILDERS)


def prepare(system: System, grid: TimeGrid, integrator: str = "cvodes", max_step: float = DEFAULT_MAX_STEP,
            jit: bool = True, breakpoints: np.ndarray | None = None) -> float:
    """Build (and compile: the fixed path's RK4 blocks, the exact path's recursion block) every
    Function `simulate` needs for these settings, ahead of the run, so that the build can be shown
    as a stage (the exact path's map needs the parameters: simulate builds it). Returns the seconds it took:
    0.0 when everything was already built in this process (the builders are cached)."""
    integrator = resolve_integrator(system, integrator)
    before, start = _builds(), time.perf_counter()
    if integrator == "exact":  # the block (compiled) by structure here; the map needs p: built by simulate
        require_affine(system)
        recursion_for(system)
    elif integrator == "fixed":
        fixed_chunk(system, grid, max_step, jit)
    else:
        for _, length in restart_pieces(grid.n_intervals, np.empty(0) if breakpoints is None else breakpoints,
                                        grid.output_dt):
            cvodes_piece(system, grid.output_dt, length)
        _mapped_outputs(system, grid.n_intervals + 1)
    return time.perf_counter() - start if _builds() != before else 0.0


def resolve_integrator(system: System, integrator: str) -> str:
    """The path a run takes: `auto` is `exact` for a System affine in (x, w, ẇ), else `fixed`;
    `exact` on a System that is not affine is a ValueError naming it (models.exact)."""
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    if integrator == "auto":
        return "exact" if is_affine(system) else "fixed"
    if integrator == "exact":
        require_affine(system)
    return integrator


def simulate(system: System, signal, parameters: np.ndarray, grid: TimeGrid, integrator: str = "cvodes",
             x0: np.ndarray | None = None, max_step: float = DEFAULT_MAX_STEP, jit: bool = True,
             breakpoints: np.ndarray | None = None) -> SimulationResult:
    """Integrate `system` over `grid` with exogenous inputs `signal(t) -> (len(t), n_inputs)`.
    `breakpoints` (s): where the inputs' slope jumps; CVODES restarts there (the other paths need none).
    `integrator`: `exact` (a System affine in x, w, ẇ: models.exact), `fixed`, `cvodes`, or `auto`
    (exact where the System is affine, else fixed: `resolve_integrator`).
    Starts at rest (x0 = 0: static equilibrium) unless x0 is given. `wall_s` in the result covers
    input fitting, integration and outputs; `build_s` the building and JIT compilation of Functions
    on this call (0 when they were built before: see `prepare`).
    Raises DivergenceError when the record becomes non-finite or leaves DIVERGENCE_BOUNDS, and
    SolverError when CVODES (or a Function evaluation) fails."""
    integrator = resolve_integrator(system, integrator)
    x0 = np.zeros(system.n_states) if x0 is None else np.asarray(x0, float)
    p = np.asarray(parameters, dtype=float)
    breakpoints = np.empty(0) if breakpoints is None else breakpoints
    build_s = prepare(system, grid, integrator, max_step, jit, breakpoints)
    if integrator == "exact":  # the discrete map at these parameters: built once per (system, Δt, p)
        builds, tic = map_builds() + _builds(), time.perf_counter()
        discrete_map(system, grid.output_dt, p)
        build_s += 0.0 if map_builds() + _builds() == builds else time.perf_counter() - tic
    start = time.perf_counter()
    coeffs = input_cubics(grid, signal)
    w, w_rate = grid_inputs(coeffs, system.n_inputs, grid.output_dt)
    if not np.all(np.isfinite(x0)):
        raise DivergenceError("the initial state is not finite", 0.0)
    if not np.all(np.isfinite(coeffs)):
        bad = int(np.argmax(~np.all(np.isfinite(coeffs), axis=0)))
        raise DivergenceError(f"the runway input is not finite at t = {bad * grid.output_dt:.6g} s", bad * grid.output_dt)
    if integrator == "cvodes":
        pieces = restart_pieces(grid.n_intervals, breakpoints, grid.output_dt)
        states = np.empty((system.n_states, grid.n_intervals + 1))
        states[:, 0] = x0
        local_start = np.arange(grid.n_intervals) * grid.output_dt
        for first, length in pieces:
            controls = np.vstack([local_start[:length][None, :], coeffs[:, first:first + length]])
            try:
                (xf,) = call_buffered(cvodes_piece(system, grid.output_dt, length), states[:, first], p, controls,
                                      names=("x0", "p", "u"), outputs=("xf",))
            except RuntimeError as exc:
                _check_record(system, grid, states[:, :first + 1], w, w_rate, p)  # diverging before it failed?
                message = solver_message(exc)
                if "TOO_MUCH_WORK" in message:
                    message += (f" (more than {CVODES_STEPS_PER_MS} steps a millisecond: the right-hand side switches "
                                f"faster than CVODES can follow, e.g. a high-gain loop chattering on its valve limit; "
                                f"the fixed path takes fixed steps)")
                raise SolverError(f"CVODES failed between t = {first * grid.output_dt:.6g} s and "
                                  f"{(first + length) * grid.output_dt:.6g} s: {message}") from None
            states[:, first + 1:first + length + 1] = xf
            plant = xf[:min(system.n_states, N_STATES)]
            if not np.all(np.isfinite(xf)) or np.max(np.abs(plant)) > STATE_ABORT:
                _check_record(system, grid, states[:, :first + length + 1], w, w_rate, p)
                bad = np.flatnonzero(~(np.abs(plant) <= STATE_ABORT).all(axis=0) | ~np.isfinite(xf).all(axis=0))[0]
                t_bad = (first + 1 + bad) * grid.output_dt
                raise DivergenceError(f"the run diverged at t = {t_bad:.6g} s: a state exceeded {STATE_ABORT:g}", t_bad)
        (y,) = call_buffered(_mapped_outputs(system, grid.n_intervals + 1), states, w, w_rate, p)
        info = {"integrator": "cvodes", **CVODES_TOLERANCES, "restarts": len(pieces)}
    elif integrator == "exact":  # outputs from the same map, in the same call
        try:
            y = record_outputs(system, coeffs, p, grid.output_dt, x0)
        except RuntimeError as exc:
            raise SolverError(f"the exact-path recursion failed: {solver_message(exc)}") from None
        info = {"integrator": "exact", "method": EXACT_METHOD}
    else:
        try:
            block_ends, y_starts = _run_chunks(system, grid, max_step, jit, x0, coeffs, p)
        except RuntimeError as exc:
            raise SolverError(f"the fixed-path RK4 evaluation failed: {solver_message(exc)}") from None
        y_end = np.array(system.outputs(block_ends[:, -1], w[:, -1], w_rate[:, -1], p)).ravel()
        y = np.column_stack([y_starts, y_end])
        n_sub = substeps(grid.output_dt, max_step)
        info = {"integrator": "fixed", "method": "rk4", "step_s": grid.output_dt / n_sub,
                "jit": bool(jit and compiler_available())}
    runway_peak = np.max(np.abs(w[:3])) if w.size else 0.0
    if not within_bounds(system.output_names, y, runway_peak):  # check_divergence names the failure
        check_divergence(grid.times, dict(zip(system.output_names, y)), runway_peak)
    columns = {name: w[i] for i, name in enumerate(system.input_names)}
    columns.update({name: y[i] for i, name in enumerate(system.output_names)})
    info["wall_s"] = time.perf_counter() - start
    info["build_s"] = build_s
    return SimulationResult(grid.times, columns, info)


def _run_chunks(system, grid, max_step, jit, x0, coeffs, p) -> tuple[np.ndarray, np.ndarray]:
    """The fixed path over the record, one chunk (fixed_chunk) after another, the last one's inputs
    zero-padded (its outputs past the end are dropped): the states at the block ends and the outputs
    at t_0 … t_{N−1}, as one fixed_integrator over the whole record would give them."""
    chunk, m, n_block = fixed_chunk(system, grid, max_step, jit)
    n = grid.n_intervals
    n_chunks = -(-n // m)
    padded = np.zeros((coeffs.shape[0], n_chunks * m))
    padded[:, :n] = coeffs
    ends, outputs, x = [], [], np.asarray(x0, float)
    for k in range(n_chunks):
        e, y = call_buffered(chunk, x, padded[:, k * m:(k + 1) * m], p)
        ends.append(e)
        outputs.append(y)
        x = e[:, -1]
    return np.hstack(ends)[:, :n // n_block], np.hstack(outputs)[:, :n]


def solver_message(exc: Exception) -> str:
    """CasADi's message of a failed evaluation as one line, without its source-file prefixes
    (e.g. 'CVode returned "CV_ERR_FAILURE". Consult CVODES documentation.')."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    last = lines[-1] if lines else type(exc).__name__
    return re.sub(r"^(?:\S*[/\\]\S*:\d+:\s*)+", "", last)[:300]


def _check_record(system: System, grid: TimeGrid, states: np.ndarray, w: np.ndarray, w_rate: np.ndarray,
                  p: np.ndarray) -> None:
    """check_divergence on the outputs of the first states.shape[1] samples (CVODES stopped early)."""
    n = states.shape[1]
    with np.errstate(all="ignore"):
        y = np.array(_mapped_outputs(system, n)(states, w[:, :n], w_rate[:, :n], p))
    check_divergence(grid.times[:n], dict(zip(system.output_names, y)), np.max(np.abs(w[:3])) if w.size else 0.0)


@lru_cache(maxsize=None)
def _bound_vectors(names: tuple) -> tuple[np.ndarray, np.ndarray]:
    """(bound, whether beyond the runway) per column of DIVERGENCE_BOUNDS; the largest finite float
    for a column that must only be finite (|v| ≤ it fails for ±inf and nan alike)."""
    bounds = [DIVERGENCE_BOUNDS.get(name, (np.finfo(float).max, "", False)) for name in names]
    return np.array([b[0] for b in bounds]), np.array([b[2] for b in bounds])


def within_bounds(names, y: np.ndarray, runway_peak: float = 0.0) -> bool:
    """Whether every row of y (the columns `names`, over time) is finite and within its
    DIVERGENCE_BOUNDS entry: what check_divergence checks, as one comparison of the whole record
    (measured 10-s passive record, 24 columns: 0.2 ms against check_divergence's 1.0 ms), so that
    check_divergence runs only to name a failure."""
    bound, relative = _bound_vectors(tuple(names))
    limit = np.where(relative, bound + runway_peak, bound)
    with np.errstate(invalid="ignore"):
        return bool((np.abs(y) <= limit[:, None]).all())


def check_divergence(t: np.ndarray, columns: dict, runway_peak: float = 0.0) -> None:
    """Raise DivergenceError at the first sample at which any column is non-finite or beyond its
    DIVERGENCE_BOUNDS entry (displacements that follow the runway: beyond it by the bound). Of the
    columns that fail at that sample, the message names the one furthest beyond its bound."""
    failing = []  # (first index, -excess, name, value, bound, unit, relative)
    for name, values in columns.items():
        values = np.asarray(values, dtype=float)
        bound, unit, relative = DIVERGENCE_BOUNDS.get(name, (np.inf, "", False))
        limit = bound + (runway_peak if relative else 0.0)
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(values) | (np.abs(values) > limit)
        if bad.any():
            k = int(np.argmax(bad))
            excess = abs(values[k]) / limit if np.isfinite(values[k]) else np.inf
            failing.append((k, -excess, name, values[k], bound, unit, relative))
    if not failing:
        return
    k, _, name, value, bound, unit, relative = min(failing, key=lambda f: f[:2])
    if not np.isfinite(value):
        what = f"{name} became {value} (non-finite)"
    elif relative:
        what = (f"{name} reached {value:.3g} {unit}, more than {bound:g} {unit} beyond the largest runway "
                f"elevation ({runway_peak:.3g} m)")
    else:
        what = f"{name} reached {value:.3g} {unit}, beyond ±{bound:.3g} {unit}"
    raise DivergenceError(f"the run diverged at t = {t[k]:.6g} s: {what} (no aircraft on its gears gets there)",
                          float(t[k]))


def call_buffered(f: ca.Function, *args, names=None, outputs=None) -> list[np.ndarray]:
    """Evaluate `f` on NumPy arrays through a FunctionBuffer: no DM conversion, which costs more
    than the integration itself for 10⁴-sample records (measured: 25 ms to build a 24 × 10⁴ DM).
    `names` binds args to named inputs (others get their defaults); `outputs` selects named outputs."""
    buffer, evaluate = f.buffer()
    indices = range(len(args)) if names is None else [f.index_in(n) for n in names]
    bound = []
    for i, value in zip(indices, args):
        flat = np.asarray(value, dtype=float).ravel(order="F")
        flat = np.ascontiguousarray(np.broadcast_to(flat, (f.nnz_in(i),)) if flat.size == 1 else flat)
        if flat.size != f.nnz_in(i):
            raise ValueError(f"{f.name()}: input {f.name_in(i)} needs {f.nnz_in(i)} values, got {flat.size}")
        bound.append(flat)
        buffer.set_arg(i, memoryview(flat))
    for i in set(range(f.n_in())) - set(indices):
        default = np.full(f.nnz_in(i), f.default_in(i))
        bound.append(default)
        buffer.set_arg(i, memoryview(default))
    out_indices = range(f.n_out()) if outputs is None else [f.index_out(n) for n in outputs]
    results = {}
    for i in range(f.n_out()):
        results[i] = np.zeros(f.nnz_out(i))
        buffer.set_res(i, memoryview(results[i]))
    with _casadi_messages() as said:
        try:
            evaluate()
        except RuntimeError as exc:
            raise _failure(exc, said) from None
    if buffer.ret() != 0:
        raise _failure(RuntimeError(f"{f.name()}: evaluation failed (return code {buffer.ret()})"), said)
    return [results[i].reshape(f.size2_out(i), f.size1_out(i)).T for i in out_indices]


class _casadi_messages:
    """What CasADi's C++ layer writes to Python's sys.stderr during one evaluation (its solvers'
    "rhs failed: …" and SUNDIALS' own lines), held back: on success written on as it came; on a
    failure it is the failure's reason (see _failure), not lines above an error. Printing is not this
    module's: it only decides where CasADi's text goes."""

    def __enter__(self):
        import io
        import sys

        self.real, self.buffer = sys.stderr, io.StringIO()
        sys.stderr = self.buffer
        return self.buffer

    def __exit__(self, exc_type, exc, tb):
        import sys

        sys.stderr = self.real
        if exc_type is None and self.buffer.getvalue():
            self.real.write(self.buffer.getvalue())
        return False


def _failure(exc: RuntimeError, said) -> BaseException:
    """A failed evaluation: a KeyboardInterrupt where CasADi's text says one was swallowed inside the
    solver (Ctrl-C inside CVODES surfaced as CV_RHSFUNC_FAIL, a SolverError, and two lines on
    stderr), else the RuntimeError with CasADi's first line of text ahead of its own message."""
    text = said.getvalue()
    if "KeyboardInterrupt" in text:
        return KeyboardInterrupt()
    first = next((line.strip() for line in text.splitlines() if line.strip()), "")
    return RuntimeError(f"{first}\n{exc}" if first else str(exc))


def grid_inputs(coeffs: np.ndarray, n_inputs: int, output_dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Input values and rates at the output times (n_inputs × N+1) from the per-interval cubics:
    each sample is the start (s = 0) of its interval, the last one the end (s = 1) of the last."""
    m, n = n_inputs, coeffs.shape[1]
    last = coeffs[:, -1].reshape(4, m)  # row slices, not a reshape of the whole (Fortran-ordered) array: no copy
    w, w_rate = np.empty((m, n + 1)), np.empty((m, n + 1))
    w[:, :n], w[:, n] = coeffs[:m], last.sum(axis=0)
    w_rate[:, :n], w_rate[:, n] = coeffs[m:2 * m], last[1] + 2 * last[2] + 3 * last[3]
    w_rate /= output_dt
    return w, w_rate
