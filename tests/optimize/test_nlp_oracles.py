"""optimize.nlp against independent oracles: its exact gradients against central differences on
every objective term and constraint aggregate, its optimum against a closed-form optimal damping on
a quarter-car built here, and against a derivative-free baseline (SciPy Nelder–Mead on a NumPy
simulation of the same objective)."""
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

import activegear
from activegear.models.controllers.pid import smooth_twin
from activegear.models.simulation import System, TimeGrid, input_cubics
from activegear.optimize import nlp
from activegear.optimize.objectives import CONSTRAINTS, METRICS, metric_values

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "optimize_pid_right_bump.yaml"


# --- (a) exact gradients against central differences ---------------------------------------------

# Step in the scaled variables z (each decision's value over its scale, z ≈ 0.25 … 6 here). Measured
# on this case, worst row error over the row's largest entry: h = 3e-4 → 2.2e-4, 1e-4 → 2.5e-5,
# 3e-5 → 2.2e-6 (truncation, ∝ h²: the smooth valve limit bends within 2 % of the limit, so the
# third derivative is large), 1e-5 → 4.1e-7, 3e-6 → 9e-7 (round-off, ∝ 1/h). Richardson on
# 2e-4/1e-4 gives 1.1e-7, so the AD gradient is the limit the differences converge to.
FD_STEP = 1e-5
GRADIENT_RTOL = 1e-5


@pytest.fixture(scope="module")
def pid_problem():
    """The NLP of a 1-s, 1-ms PID record on the smooth twin (jit off: no compile, ≈ 0.1 s an
    objective): a 45 mm bump under the right main gear with valve sign −1, every metric weighted 1,
    every constraint, four decisions mixing gains and strut design (a tied pair kp_left = kp_right,
    ki of both mains, the nose kd, the main struts' damping cs2 = cs3)."""
    study = activegear.load(STUDY, overrides={
        "simulation.duration": 1.0, "windows.right": [0.0, 1.0],
        "runway.bumps": [{"gear": "right", "height": 0.045, "start": 0.1, "duration": 0.5}]})
    gear = study.built["gear"]
    system = smooth_twin(gear.system)
    coeffs = input_cubics(study.grid, gear.signal(study.runway))
    scenario = nlp.Scenario("bump", coeffs, np.zeros(system.n_states), study.grid)
    decisions = (nlp.Decision("kp_main", ("kp_left", "kp_right"), 0.0, 20.0, 1.0),
                 nlp.Decision("ki_main", ("ki_left", "ki_right"), 0.0, 300.0, 100.0),
                 nlp.Decision("kd_nose", ("kd_nose",), 0.0, 1.0, 0.01),
                 nlp.Decision("cs_main", ("cs2", "cs3"), 1e3, 1e6, 1e5))
    stroke = np.array([study.parameters.values[f"stroke{i}"] for i in (1, 2, 3)])
    limits = {name: default for name, (_, default) in CONSTRAINTS.items()}
    spec = nlp.ProblemSpec(system, gear.parameters, decisions, (scenario,), {m: 1.0 for m in METRICS}, limits,
                           stroke, None, jit=False)
    problem = nlp.build(spec, solver=False)
    p = system.parameter_values(gear.parameters)
    z0 = problem.to_z([p["kp_left"], p["ki_left"], p["kd_nose"], p["cs2"]])
    return problem, z0


def _central(f, z0, h):
    return np.column_stack([(f(z0 + h * e) - f(z0 - h * e)) / (2 * h) for e in np.eye(z0.size)])


@pytest.mark.slow  # ≈ 9 s: the fixture's build, one reverse Jacobian, 8 evaluations
def test_every_objective_term_and_constraint_gradient_matches_central_differences(pid_problem):
    """d(term)/dz for every METRICS term (rows of problem.terms), of the weighted objective, and of
    every constraint aggregate, by CasADi reverse AD through the RK4 mapaccum, the appended last
    sample, the ISO weighting filters and the log-sum-exp, against central differences of the same
    Functions: each row agrees to 1e-5 of its largest entry (measured ≤ 4.1e-7, FD_STEP). Catches
    a wrong adjoint anywhere in that chain (e.g. a kinked clip left in the smooth twin: the right
    valve command goes ≈ 7 % past its limit here; an aggregate whose non-differentiated shift leaked into the
    gradient; a last sample built from the wrong state), and a decision that sets a parameter the
    objective does not see through the same path as its gradient."""
    problem, z0 = pid_problem
    z = ca.MX.sym("z", z0.size)
    exact_f = ca.Function("exact_derivatives", [z], [ca.jacobian(problem.terms(z)[:, 0], z),
                                                     ca.gradient(problem.objective(z), z).T,
                                                     ca.jacobian(problem.constraints(z), z)])
    terms, objective, constraints = (np.array(v) for v in exact_f(z0))
    exact = np.vstack([terms, objective, constraints])

    def values(zz):
        return np.concatenate([np.array(problem.terms(zz)).ravel(), np.array(problem.objective(zz)).ravel(),
                               np.array(problem.constraints(zz)).ravel()])

    numeric = _central(values, z0, FD_STEP)
    labels = list(METRICS) + ["objective"] + [f"constraint {n}" for n in problem.constraint_names]
    assert len(labels) == exact.shape[0] and problem.constraint_names == tuple(CONSTRAINTS)
    valve = float(np.array(problem.constraints(z0)).ravel()[problem.constraint_names.index("valve")])
    assert 1.0 < valve < 1.2  # the command crosses the valve limit: the smooth twin's bend is in play
    for label, e, n in zip(labels, exact, numeric):
        scale = np.max(np.abs(e))
        assert scale > 0, label
        worst = np.max(np.abs(e - n)) / scale
        assert worst <= GRADIENT_RTOL, f"{label}: {worst:.2e} (exact {e}, central {n})"
        # Entries within 1 % of the row's largest are good to 1e-5 of themselves, not only of the row.
        big = np.abs(e) > 1e-2 * scale
        np.testing.assert_allclose(e[big], n[big], rtol=1e-5 * 100, err_msg=label)
    # The weighted objective is the sum of the terms (weights 1, one scenario).
    np.testing.assert_allclose(objective.ravel(), terms.sum(axis=0), rtol=1e-12)


# --- (b) the quarter-car's optimal damping, closed form --------------------------------------------

QC_MASS, QC_SPRING = 300.0, 3.0e4  # kg, N/m: ω_n = 10 rad/s
QC_GRID = TimeGrid(4.0, 0.001)  # the tail past T, e^{-2ζωT}: e^{-40} at ζ* = 0.5


def quarter_car_system() -> System:
    """A sprung mass m on a strut (spring k, damper c) over a base at elevation w (the quarter-car
    with a rigid tyre): states (x, ẋ), m ẍ = −k(x − w) − c(ẋ − ẇ). Parameters (m, k, c). Outputs:
    the columns the metrics read, the strut as the nose gear's (the other two struts zero): bounce,
    bounce_acc, strut_*, strut_rate_*, force_* (the damper's), pitch_acc and roll_acc zero."""
    x, w, w_rate, p = ca.SX.sym("x", 2), ca.SX.sym("w", 1), ca.SX.sym("w_rate", 1), ca.SX.sym("p", 3)
    m, k, c = p[0], p[1], p[2]
    strut, strut_rate = x[0] - w, x[1] - w_rate
    acc = (-k * strut - c * strut_rate) / m
    zero = ca.SX(0)
    columns = {"bounce": x[0], "bounce_acc": acc, "pitch_acc": zero, "roll_acc": zero,
               "strut_nose": strut, "strut_left": zero, "strut_right": zero,
               "strut_rate_nose": strut_rate, "strut_rate_left": zero, "strut_rate_right": zero,
               "force_nose": -c * strut_rate, "force_left": zero, "force_right": zero}
    ode = ca.Function("qc_ode", [x, w, w_rate, p], [ca.vertcat(x[1], acc)])
    outputs = ca.Function("qc_outputs", [x, w, w_rate, p], [ca.densify(ca.vertcat(*columns.values()))])
    return System("test_quarter_car_rigid_tyre", ode, outputs, 2, 1, 3, ("ug",), tuple(columns), ("m", "k", "c"))


def closed_form_damping(x0: float, v0: float) -> float:
    """The damping c that minimises ∫₀^∞ x² dt after release from (x0, v0), x the strut deflection.

    With ω = √(k/m), ζ = c/(2√(km)), ẍ + 2ζω ẋ + ω² x = 0, the integral is X₀ᵀ P X₀ with P the
    solution of the Lyapunov equation AᵀP + PA + e₁e₁ᵀ = 0, A = [[0, 1], [−ω², −2ζω]]:
        P₁₁ = (1 + 4ζ²)/(4ζω),  P₁₂ = 1/(2ω²),  P₂₂ = 1/(4ζω³)   (check: the (2,2) entry gives
        2P₁₂ − 4ζωP₂₂ = 0, the (1,2) entry P₁₁ − 2ζωP₁₂ − ω²P₂₂ = 0, the (1,1) −2ω²P₁₂ + 1 = 0),
    so I(ζ) = x0²(1 + 4ζ²)/(4ζω) + x0 v0/ω² + v0²/(4ζω³), and
        dI/dζ = x0²(1 − 1/(4ζ²))/ω − v0²/(4ζ²ω³) = 0  ⇒  ζ* = ½ √(1 + (v0/(ω x0))²)
    (½ for a release from rest: the textbook ISE-optimal damping ratio), c* = 2ζ*√(km).

    The NLP minimises the sampled RMS √(Σ_{k=0..N} x(kΔ)² / (3(N+1))) (strut_travel_rms over the
    three struts, two zero): a monotone function of Σ x_k². By Euler–Maclaurin, Δ Σ f(kΔ) = ∫₀^T f
    + Δ/2 (f(0) + f(T)) + Δ²/12 (f'(T) − f'(0)) − …, f = x²; f(0) = x0² and f'(0) = 2 x0 v0 do not
    depend on c, the first term that does is O((ωΔ)⁴) ≈ 1e-8, and the tail past T = 4 s is below
    e^{−2ζωT} = e^{−40} at the optimum. (test_closed_form_is_the_sampled_optimum checks this with
    SciPy: the exact discrete sum's minimiser is within 1e-7 of c*.)"""
    omega = np.sqrt(QC_SPRING / QC_MASS)
    zeta = 0.5 * np.sqrt(1.0 + (v0 / (omega * x0)) ** 2)
    return 2.0 * zeta * np.sqrt(QC_SPRING * QC_MASS)


def _qc_matrix(k, c):
    return np.array([[0.0, 1.0], [-k / QC_MASS, -c / QC_MASS]])


def qc_columns(k: float, c: float, x0, grid: TimeGrid = QC_GRID) -> dict:
    """The quarter-car's record by its exact discrete map x_{j+1} = e^{AΔ} x_j (NumPy/SciPy, no
    CasADi): the columns metric_values reads."""
    phi = scipy.linalg.expm(_qc_matrix(k, c) * grid.output_dt)
    n, block = grid.n_intervals + 1, 64
    first = np.empty((2, block))  # x_0 … x_63 step by step, then x_{64b + r} = (e^{AΔ})^{64b} x_r
    first[:, 0] = x0
    for j in range(1, block):
        first[:, j] = phi @ first[:, j - 1]
    jump, power, blocks = np.linalg.matrix_power(phi, block), np.eye(2), []
    for _ in range(-(-n // block)):
        blocks.append(power @ first)
        power = jump @ power
    states = np.hstack(blocks)[:, :n]
    zero = np.zeros(n)
    return {"bounce_acc": (-k * states[0] - c * states[1]) / QC_MASS, "pitch_acc": zero, "roll_acc": zero,
            "strut_nose": states[0], "strut_left": zero, "strut_right": zero,
            "force_nose": -c * states[1], "force_left": zero, "force_right": zero,
            "strut_rate_nose": states[1], "strut_rate_left": zero, "strut_rate_right": zero}


@pytest.mark.parametrize("v0", [0.0, 0.5])
def test_closed_form_is_the_sampled_optimum(v0):
    """The oracle's own check (SciPy, no CasADi): the Lyapunov integral equals the formula of
    closed_form_damping, and the minimiser of the exact infinite discrete sum Σ x_k² (discrete
    Lyapunov equation of e^{AΔ}) is c* to 1e-7. Catches an algebra slip in the derivation."""
    x0 = np.array([0.05, v0])
    omega = np.sqrt(QC_SPRING / QC_MASS)
    for c in (1500.0, 4000.0):
        zeta = c / (2 * np.sqrt(QC_SPRING * QC_MASS))
        p = scipy.linalg.solve_continuous_lyapunov(_qc_matrix(QC_SPRING, c).T, -np.diag([1.0, 0.0]))
        formula = (x0[0] ** 2 * (1 + 4 * zeta ** 2) / (4 * zeta * omega) + x0[0] * x0[1] / omega ** 2
                   + x0[1] ** 2 / (4 * zeta * omega ** 3))
        assert x0 @ p @ x0 == pytest.approx(formula, rel=1e-12)

    def discrete_sum(c):
        phi = scipy.linalg.expm(_qc_matrix(QC_SPRING, c) * QC_GRID.output_dt)
        return x0 @ scipy.linalg.solve_discrete_lyapunov(phi.T, np.diag([1.0, 0.0])) @ x0

    best = closed_form_damping(*x0)
    found = scipy.optimize.minimize_scalar(discrete_sum, bracket=(0.5 * best, best, 2 * best), tol=1e-12).x
    assert found == pytest.approx(best, rel=1e-7)


def _qc_problem(weights, decisions, x0, ipopt=None):
    system = quarter_car_system()
    scenario = nlp.Scenario("release", np.zeros((4, QC_GRID.n_intervals)), np.asarray(x0, float), QC_GRID)
    spec = nlp.ProblemSpec(system, np.array([QC_MASS, QC_SPRING, 2000.0]), decisions, (scenario,), weights,
                           stability_margin=None, ipopt=ipopt or {}, jit=False)
    return nlp.build(spec)


# IPOPT's default tol (1e-6) is on the gradient: with J ≈ 5e-3 and J'' ≈ 1e-4 in z it leaves z
# wrong by ~1e-2. The tolerance is the caller's (ProblemSpec.ipopt), so the test tightens it.
QC_IPOPT = {"tol": 1e-12, "acceptable_tol": 1e-12, "max_iter": 200}


@pytest.mark.parametrize("v0", [0.0, 0.5])
def test_nlp_finds_the_closed_form_optimal_damping(v0):
    """nlp.build + nlp.solve on the quarter-car (one decision, c; no constraints; no stability
    margin) from c = 1000 (ζ = 0.17) finds c* of closed_form_damping to 1e-4 relative: ζ* = 0.5
    released from rest, ζ* = 0.5·√2 released with v0 = ω x0. Measured: 1.8e-10 and 1.0e-10
    (with IPOPT's default tol, 5e-5 and 1.8e-4: see QC_IPOPT). Catches a
    Decision that sets the wrong parameter or a wrong scale, an objective that is not the sampled
    RMS (e.g. without the last sample or with the pitch axis mixed in), a solve that returns the
    start or a bound."""
    x0 = (0.05, v0)
    problem = _qc_problem({"strut_travel_rms": 1.0}, (nlp.Decision("c", ("c",), 300.0, 3e4, 1000.0),), x0, QC_IPOPT)
    run = nlp.solve(problem, {"c": 1000.0}, "low damping")
    assert run["success"], run["status"]
    best = closed_form_damping(*x0)
    assert run["values"]["c"] == pytest.approx(best, rel=1e-4)
    # The NLP's objective is the sampled RMS of the exact record (RK4 at 0.125 ms: ≤ 1e-9 apart).
    expected = metric_values(qc_columns(QC_SPRING, run["values"]["c"], x0), QC_GRID.output_dt, ["strut_travel_rms"])
    assert run["objective"] == pytest.approx(expected["strut_travel_rms"], rel=1e-8)


QC_TERMS = ("rms_bounce_acc", "strut_travel_rms", "force_rms", "power_rms", "a_w_z", "vdv_z")


def test_nlp_terms_are_the_metrics_of_an_independent_simulation():
    """problem.terms of the quarter-car (RK4 through CasADi, the last sample appended from the last
    block's end state) against metric_values of the exact discrete map (SciPy), on a 0.3-s record
    at ζ = 0.1 that has not decayed (its last sample carries 1/301 of a mean square): to 1e-9.
    Catches an NLP record that drops or misplaces the last sample (e.g. from the previous block's
    end: 2e-3 off), an objective on a different grid, a decision written into the wrong slot."""
    grid = TimeGrid(0.3, 0.001)
    system = quarter_car_system()
    x0 = np.array([0.05, -0.2])
    scenario = nlp.Scenario("short", np.zeros((4, grid.n_intervals)), x0, grid)
    c = 0.2 * np.sqrt(QC_SPRING * QC_MASS)
    spec = nlp.ProblemSpec(system, np.array([QC_MASS, 1.0, 1.0]), (nlp.Decision("k", ("k",), 1.0, 1e6, 1e4),
                           nlp.Decision("c", ("c",), 1.0, 1e6, 1e3)), (scenario,), {m: 1.0 for m in QC_TERMS},
                           stability_margin=None, jit=False)
    problem = nlp.build(spec, solver=False)
    got = np.array(problem.terms(problem.to_z([QC_SPRING, c]))).ravel()
    expected = metric_values(qc_columns(QC_SPRING, c, x0, grid), grid.output_dt, QC_TERMS)
    for name, value in zip(QC_TERMS, got):
        assert value == pytest.approx(expected[name], rel=1e-9), name


# --- (c) a derivative-free baseline --------------------------------------------------------------

DFO_WEIGHTS = {"rms_bounce_acc": 1.0, "strut_travel_rms": 300.0}
DFO_START = {"k": 3.0e4, "c": 2000.0}
DFO_DECISIONS = (nlp.Decision("k", ("k",), 5e3, 2e5, 1e4), nlp.Decision("c", ("c",), 300.0, 3e4, 1e3))


def numpy_objective(z, x0=(0.05, 0.0)):
    """The NLP's objective, Σ w_m metric_m, from the exact discrete map and metric_values (no CasADi)."""
    k, c = np.asarray(z, float) * np.array([d.scale for d in DFO_DECISIONS])
    values = metric_values(qc_columns(k, c, np.asarray(x0)), QC_GRID.output_dt, list(DFO_WEIGHTS))
    return sum(w * values[m] for m, w in DFO_WEIGHTS.items())


@pytest.mark.slow  # ≈ 5 s on 2 cores: the fast tier stays under 5 min
def test_nelder_mead_reaches_no_better_objective_than_the_nlp(record_property):
    """Two decisions (spring k and damper c of the quarter-car released from 50 mm), objective
    rms_bounce_acc + 300·strut_travel_rms (a trade-off: ∫ẍ² = x0²k²/(2cm) grows with k and falls
    with c, ∫x² = x0²(m/(2c) + c/(2k)) falls with k and has its minimum in c, so the optimum is
    interior). SciPy Nelder–Mead on the NumPy simulation (numpy_objective), from the same start,
    same bounds, tight tolerances: its best objective, evaluated the same way as the NLP's optimum,
    is no lower than the NLP's by more than 1e-9 relative. Measured: NLP 1.886663697 (k = 29 451 N/m,
    c = 4175 N s/m) in 11 iterations, 1.9 s; Nelder–Mead the same to 2e-15 after ≈ 140 evaluations
    (within 1e-6 of it after ≈ 50); benchmarks/bench_nlp_vs_dfo.py times both. Catches an NLP that stops early or at a
    point that is not a minimum (a wrong gradient sign or scale) and a NumPy twin that is not the
    NLP's objective (the two optima would differ)."""
    problem = _qc_problem(DFO_WEIGHTS, DFO_DECISIONS, (0.05, 0.0), {"tol": 1e-10, "acceptable_tol": 1e-10})
    run = nlp.solve(problem, DFO_START, "start")
    assert run["success"], run["status"]
    z_nlp = np.array(run["z"])
    lower, upper = problem.lower, problem.upper
    assert np.all(z_nlp > lower + 1e-3) and np.all(z_nlp < upper - 1e-3)  # interior: no bound decided it
    nlp_value = numpy_objective(z_nlp)
    assert run["objective"] == pytest.approx(nlp_value, rel=1e-8)  # the two simulations agree
    z_start = problem.to_z([DFO_START[d.name] for d in DFO_DECISIONS])
    dfo = scipy.optimize.minimize(numpy_objective, z_start, method="Nelder-Mead", bounds=list(zip(lower, upper)),
                                  options={"xatol": 1e-8, "fatol": 1e-12, "maxfev": 4000})
    record_property("nlp_iterations", run["iterations"])
    record_property("nelder_mead_evaluations", dfo.nfev)
    print(f"NLP {nlp_value:.10g} in {run['iterations']} iterations; Nelder–Mead {dfo.fun:.10g} in {dfo.nfev} "
          f"evaluations")
    assert dfo.fun >= nlp_value * (1 - 1e-9)
    # And the NLP is not worse either: both found the same minimum.
    assert nlp_value <= dfo.fun * (1 + 1e-8)
    np.testing.assert_allclose(z_nlp, dfo.x, rtol=1e-4)
