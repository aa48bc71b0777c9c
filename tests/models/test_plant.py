"""The CasADi plant and simulator against the independent NumPy oracle (tests/oracle.py), and physics
invariants: symmetry, rest, steady state, static loads, momentum, modal limits, integrator agreement
and the absence of a zero-order hold in the inputs (docs/model.md §1–4)."""
import numpy as np
import pytest

from activegear.models.parameters import load_parameters
from activegear.models.plant import modal_analysis, numeric_matrices, plant_function, undamped_frequencies_hz
from activegear.models.runway import PaperBumps, RunwayInput, UniformStep, one_minus_cosine, one_minus_cosine_rate
from activegear.models.simulation import DEFAULT_MAX_STEP, TimeGrid, passive_system, simulate
from tests.oracle import oracle_accelerations, oracle_matrices, oracle_simulate, oracle_simulate_held

GEARS = ("nose", "left", "right")
COUPLINGS = ("consistent", "paper")
# docs/study_format.md timeseries.csv required columns (t is compared separately).
CONTRACT_COLUMNS = ("ug_nose", "ug_left", "ug_right", "bounce", "pitch", "roll", "bounce_acc", "pitch_acc",
                    "roll_acc", *(f"{q}_{g}" for q in ("wheel", "strut", "force") for g in GEARS))
RESPONSE_COLUMNS = ("bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc",
                    *(f"{q}_{g}" for q in ("wheel", "strut", "strut_rate", "tyre_compression") for g in GEARS))
DISPLACEMENT_COLUMNS = ("bounce", "pitch", "roll", *(f"{q}_{g}" for q in ("wheel", "strut") for g in GEARS))
DAMPING_SYMBOLS = ("cs1", "cs2", "cs3", "ct1", "ct2", "ct3")
# An aircraft with nothing symmetric: d ≠ e (so h ≠ 0), every gear its own spring, damper and mass.
ASYMMETRIC = {"M": 21000.0, "Iyy": 95e3, "Ixx": 70e3, "m1": 125.0, "m2": 250.0, "m3": 272.0,
              "ks1": 7.1e5, "ks2": 3.9e5, "ks3": 4.35e5, "cs1": 1.3e5, "cs2": 6.0e5, "cs3": 6.6e5,
              "kt1": 1.5e6, "kt2": 1.62e6, "kt3": 1.57e6, "ct1": 3900.0, "ct2": 4100.0, "ct3": 4300.0,
              "a": 7.9, "b": 1.9, "d": 3.6, "e": 4.1}
PARAMETER_SETS = {"fokker": None, "asymmetric": ASYMMETRIC}


def peak_error(value, reference) -> float:
    """max |value − reference| in units of max |reference| (absolute if the reference is all zero)."""
    value, reference = np.asarray(value), np.asarray(reference)
    scale = np.max(np.abs(reference))
    return float(np.max(np.abs(value - reference)) / (scale if scale > 0 else 1.0))


def zero_signal(t):
    return np.zeros((np.size(t), 3))


@pytest.fixture(scope="module")
def fokker():
    return load_parameters()


@pytest.fixture(scope="module")
def bump_grid():
    return TimeGrid(10.0, 1e-3)


class HandBumps:
    """The paper's §7 input written out here, independently of models.runway: one-minus-cosine bumps
    u = (H/2)(1 − cos 2π(t − t0)/T) on [t0, t0 + T] — 40 mm under the nose from 0.2 s, 60 mm under the
    right main from 2.6 s, 100 mm under the left main from 5.0 s, each 0.8 s long."""

    bumps = ((0, 0.040, 0.2, 0.8), (2, 0.060, 2.6, 0.8), (1, 0.100, 5.0, 0.8))  # gear column, H, t0, T

    def elevation(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((t.size, 3))
        for column, height, start, length in self.bumps:
            inside = (t >= start) & (t <= start + length)
            out[inside, column] = 0.5 * height * (1.0 - np.cos(2.0 * np.pi * (t[inside] - start) / length))
        return out

    def elevation_rate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((t.size, 3))
        for column, height, start, length in self.bumps:
            inside = (t >= start) & (t <= start + length)
            out[inside, column] = np.pi * height / length * np.sin(2.0 * np.pi * (t[inside] - start) / length)
        return out

    def breakpoints(self):
        return np.array(sorted(x for _, _, start, length in self.bumps for x in (start, start + length)))


@pytest.fixture(scope="module")
def bump_oracle(fokker, bump_grid):
    """The paper bump case from the oracle on the hand-written bumps: Radau, rtol 1e-10, atol 1e-12,
    split at the bump ends, 1 ms output (≈ 7 s, the slowest step of this file)."""
    return oracle_simulate(fokker.values, HandBumps(), bump_grid.times, method="Radau", rtol=1e-10, atol=1e-12)


@pytest.fixture(scope="module")
def bump_cvodes(fokker, bump_grid):
    return simulate(passive_system("consistent"), PaperBumps().elevation, fokker.vector(), bump_grid, "cvodes")


# ---------------------------------------------------------------- matrices and right-hand side

@pytest.mark.parametrize("coupling", COUPLINGS)
@pytest.mark.parametrize("parameter_set", PARAMETER_SETS)
def test_matrices_match_oracle(coupling, parameter_set):
    params = load_parameters(overrides=PARAMETER_SETS[parameter_set])
    plant = numeric_matrices(params, coupling)
    for name, expected in zip(("M", "C", "K", "B_t", "B_a"), oracle_matrices(params.values, coupling)):
        # entrywise 1e-10 relative; entries that cancel to ~0 are compared at 1e-14 of the matrix scale
        np.testing.assert_allclose(plant[name], expected, rtol=1e-10, atol=1e-14 * np.abs(expected).max(),
                                   err_msg=f"{name} ({coupling}, {parameter_set})")


@pytest.mark.parametrize("parameter_set", PARAMETER_SETS)
def test_matrices_symmetric_and_stiffness_positive_definite(parameter_set):
    params = load_parameters(overrides=PARAMETER_SETS[parameter_set])
    m = numeric_matrices(params)
    for name in ("M", "C", "K"):
        np.testing.assert_allclose(m[name], m[name].T, rtol=0, atol=1e-12 * np.abs(m[name]).max(), err_msg=name)
    assert np.all(np.linalg.eigvalsh(m["K"]) > 0)
    np.linalg.cholesky(m["K"])  # raises if K is not positive definite
    assert np.all(np.diag(m["M"]) > 0)
    assert np.all(np.linalg.eigvalsh(m["C"]) > -1e-9 * np.abs(m["C"]).max())  # C positive semi-definite


@pytest.mark.parametrize("coupling", COUPLINGS)
@pytest.mark.parametrize("parameter_set", PARAMETER_SETS)
def test_plant_function_matches_oracle_rhs(coupling, parameter_set):
    params = load_parameters(overrides=PARAMETER_SETS[parameter_set])
    plant = plant_function(coupling)
    rng = np.random.default_rng(11)
    scale_x = np.array([0.05, 0.01, 0.01, 0.05, 0.05, 0.05, 0.5, 0.1, 0.1, 1.0, 1.0, 1.0])
    for _ in range(20):
        x = rng.standard_normal(12) * scale_x
        ground, ground_rate = 0.05 * rng.standard_normal(3), 0.5 * rng.standard_normal(3)
        force = 2e4 * rng.standard_normal(3)
        xdot = np.array(plant(x, ground, ground_rate, force, params.vector())).ravel()
        expected = np.concatenate([x[6:], oracle_accelerations(params.values, x[:6], x[6:], ground, ground_rate,
                                                               force, coupling)])
        np.testing.assert_allclose(xdot, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())


# ---------------------------------------------------------------- time response against the oracle

@pytest.mark.slow
def test_paper_bump_response_matches_oracle(bump_cvodes, bump_oracle):
    # Measured: worst 2.0e-8 of peak (pitch_acc, roll_acc), displacements ≤ 2.3e-9; DOP853 at the same
    # tolerances is worse on this stiff plant (1e-5 on the accelerations), hence Radau in the oracle.
    errors = {c: peak_error(bump_cvodes[c], bump_oracle[c]) for c in RESPONSE_COLUMNS}
    assert max(errors.values()) < 1e-6, errors
    # the runway the CasADi path saw is the paper's, by the closed form (not by models.runway twice)
    hand = HandBumps().elevation(bump_cvodes.t)
    for i, gear in enumerate(GEARS):
        np.testing.assert_allclose(bump_cvodes[f"ug_{gear}"], hand[:, i], rtol=0, atol=1e-15)
    peaks = {gear: (bump_cvodes.t[np.argmax(bump_cvodes[f"ug_{gear}"])], np.max(bump_cvodes[f"ug_{gear}"]))
             for gear in GEARS}
    assert peaks == {"nose": (pytest.approx(0.6), pytest.approx(0.040, abs=1e-15)),
                     "right": (pytest.approx(3.0), pytest.approx(0.060, abs=1e-15)),
                     "left": (pytest.approx(5.4), pytest.approx(0.100, abs=1e-15))}


# ---------------------------------------------------------------- modal analysis

def test_modes_of_the_fokker_preset(fokker):
    modes = modal_analysis(fokker)
    pairs = [m for m in modes if m["kind"] == "oscillatory"]
    real = [m["frequency_hz"] for m in modes if m["kind"] == "real"]
    assert len(pairs) == 3 and len(real) == 6
    for mode, frequency, damping in zip(pairs, (2.17, 4.03, 4.88), (0.13, 0.07, 0.18)):
        assert mode["frequency_hz"] == pytest.approx(frequency, rel=0.01)
        assert mode["damping_ratio"] == pytest.approx(damping, abs=0.01)
    # docs/model.md: slow real poles "near 0.10 Hz and 0.80 Hz" (measured 0.1041, 0.1047, 0.8017), fast 192, 401, 430
    np.testing.assert_allclose(real[:3], (0.10, 0.10, 0.80), atol=0.01)
    np.testing.assert_allclose(real[3:], (192.0, 401.0, 430.0), rtol=0.01)


def test_undamped_modes_equal_oracle_eigenvalues():
    params = load_parameters(overrides={s: 0.0 for s in DAMPING_SYMBOLS})
    mass, _, stiffness, _, _ = oracle_matrices(params.values)
    expected = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real)) / (2 * np.pi)
    modes = modal_analysis(params)
    assert all(m["kind"] == "oscillatory" and abs(m["damping_ratio"]) < 1e-10 for m in modes)
    np.testing.assert_allclose([m["frequency_hz"] for m in modes], expected, rtol=1e-8)
    np.testing.assert_allclose(undamped_frequencies_hz(params), expected, rtol=1e-8)
    # docs/model.md §2 (undamped limit), to its printed rounding
    np.testing.assert_allclose(expected, (1.02, 1.93, 2.83, 13.96, 13.99, 21.08), atol=0.006)
    # the undamped frequencies do not depend on the damping: the same computation on the same M and K,
    # so bitwise identity is the claim (not 1e-12 of the oracle, which the function meets only to 1e-8)
    np.testing.assert_array_equal(undamped_frequencies_hz(load_parameters()), undamped_frequencies_hz(params))


# ---------------------------------------------------------------- physics invariants

@pytest.mark.parametrize("integrator", ("cvodes", "fixed"))
def test_zero_input_stays_exactly_at_rest(fokker, bump_grid, integrator):
    result = simulate(passive_system("consistent"), zero_signal, fokker.vector(), bump_grid, integrator)
    for name, column in result.columns.items():
        if name.startswith("tyre_force_"):
            continue
        assert np.all(column == 0.0), (name, np.abs(column).max())
    # the total tyre force at rest is the static tyre load N_i + m_i g
    tyre_load = fokker.static_state()["tyre_load"]
    np.testing.assert_allclose(result.gear("tyre_force"), np.broadcast_to(tyre_load, (len(result.t), 3)),
                               rtol=1e-12)


class MainsTogether(RunwayInput):
    """A nose bump, then one bump met by both mains at the same instant (a symmetric input)."""

    nose, mains = (0.04, 0.2, 0.8), (0.08, 1.5, 0.8)  # height (m), start (s), duration (s)

    def elevation(self, t):
        t = np.asarray(t, dtype=float)
        main = one_minus_cosine(t, *self.mains)
        return np.column_stack([one_minus_cosine(t, *self.nose), main, main])

    def elevation_rate(self, t):
        t = np.asarray(t, dtype=float)
        main = one_minus_cosine_rate(t, *self.mains)
        return np.column_stack([one_minus_cosine_rate(t, *self.nose), main, main])

    def breakpoints(self):
        return np.array([0.2, 1.0, 1.5, 2.3])


@pytest.mark.parametrize("integrator", ("cvodes", "fixed"))
def test_symmetric_input_excites_no_roll(fokker, integrator):
    result = simulate(passive_system("consistent"), MainsTogether().elevation, fokker.vector(),
                      TimeGrid(5.0, 1e-3), integrator)
    d = fokker["d"]  # roll (rad) as the vertical motion (m) it gives at a main gear
    assert np.abs(result["bounce"]).max() > 0.01
    assert d * np.abs(result["roll"]).max() <= 1e-12 * np.abs(result["bounce"]).max()
    # RK4 does the same arithmetic on left and right: roll_acc is exactly 0 (measured). CVODES does
    # not: its Newton iteration solves with a pivoted LU, which treats the left and right rows
    # differently, and stops at its convergence test (a fraction of reltol = 1e-10), not at rounding.
    # Measured: left/right wheel velocities differ by 2.8e-11 m/s, which the strut dampers turn into
    # roll_acc = d·cs2·Δu̇/Ixx ≈ 1.0e-9 rad/s², i.e. d·|roll_acc| = 1.0e-9 of the bounce_acc peak
    # (4.1 m/s²); roll itself stays below 1e-15 rad. Solver tolerance, not model asymmetry.
    acc_bound = 1e-12 if integrator == "fixed" else 1e-8
    assert d * np.abs(result["roll_acc"]).max() <= acc_bound * np.abs(result["bounce_acc"]).max()
    # left = right: exactly for RK4; for CVODES to its reltol (measured 1.5e-12 of the strut peak)
    side_bound = 1e-12 if integrator == "fixed" else 1e-10
    for quantity in ("wheel", "strut"):
        left, right = result[f"{quantity}_left"], result[f"{quantity}_right"]
        assert np.abs(left - right).max() <= side_bound * np.abs(left).max(), quantity


def test_uniform_step_settles_to_the_raised_equilibrium(fokker):
    # The slowest poles are real, ≈ 0.104 Hz (rate 0.655 s⁻¹, time constant 1.5 s): the struts relaxing
    # through their stiff dampers. Measured worst relative deviation (of 0.05 m; angles as a·θ, d·φ)
    # from t onwards: 1.5e-5 at 10 s, 5.5e-7 at 15 s, 2.1e-8 at 20 s, as e^{-0.655 t} predicts. 20 s
    # therefore settles far inside the 1e-4 (5 µm) tolerance asserted on the last second; the tolerance
    # is the brief's, and the margin (5000×) absorbs any integrator tolerance change.
    height, duration = 0.05, 20.0
    result = simulate(passive_system("consistent"), UniformStep(height).elevation, fokker.vector(),
                      TimeGrid(duration, 1e-2), "cvodes")
    last = result.t >= duration - 1.0
    tolerance = 1e-4 * height
    assert np.abs(result["bounce"][last] - height).max() < tolerance
    assert fokker["a"] * np.abs(result["pitch"][last]).max() < tolerance
    assert fokker["d"] * np.abs(result["roll"][last]).max() < tolerance
    for gear in GEARS:
        assert np.abs(result[f"wheel_{gear}"][last] - height).max() < tolerance
        assert np.abs(result[f"strut_{gear}"][last]).max() < tolerance
    # while it moves, the struts do deflect (the test is not trivially at rest)
    assert np.abs(result.gear("strut")).max() > 1e-3


def test_static_state_matches_model_md(fokker):
    static = fokker.static_state()
    np.testing.assert_allclose(static["strut_load"], (43164.0, 86328.0, 86328.0), rtol=1e-12)
    np.testing.assert_allclose(static["strut_compression"], (0.064, 0.212, 0.212), atol=5e-4)
    np.testing.assert_allclose(static["tyre_deflection"], (0.0279, 0.0559, 0.0559), atol=5e-5)  # 4 decimals
    g = 9.81
    assert static["strut_load"].sum() == pytest.approx(fokker["M"] * g, rel=1e-12)  # vertical balance
    # moment balance about the CG: nose ahead by a, mains behind by b; left at −d, right at +e
    loads = static["strut_load"]
    assert -fokker["a"] * loads[0] + fokker["b"] * (loads[1] + loads[2]) == pytest.approx(0.0, abs=1e-8)
    assert -fokker["d"] * loads[1] + fokker["e"] * loads[2] == pytest.approx(0.0, abs=1e-8)


def _momentum_residual(params, coupling, x, ground, ground_rate, force):
    """(M ü + Σ m_i ü_i) − Σ (kt_i δ_i + ct_i δ̇_i): the vertical force not accounted for by the tyres."""
    xdot = np.array(plant_function(coupling)(x, ground, ground_rate, force, params.vector())).ravel()
    v = params.values
    masses = np.array([v["M"], v["m1"], v["m2"], v["m3"]])
    momentum_rate = masses @ xdot[[6, 9, 10, 11]]
    kt = np.array([v["kt1"], v["kt2"], v["kt3"]])
    ct = np.array([v["ct1"], v["ct2"], v["ct3"]])
    tyre = kt * (ground - x[3:6]) + ct * (ground_rate - x[9:12])
    return momentum_rate - tyre.sum(), np.abs(tyre).sum() + np.abs(force).sum()


@pytest.mark.parametrize("parameter_set", PARAMETER_SETS)
def test_consistent_coupling_conserves_vertical_momentum(parameter_set):
    params = load_parameters(overrides=PARAMETER_SETS[parameter_set])
    rng = np.random.default_rng(5)
    for _ in range(20):
        x = rng.standard_normal(12) * 0.05
        ground, ground_rate, force = 0.05 * rng.standard_normal(3), rng.standard_normal(3), 3e4 * rng.standard_normal(3)
        residual, scale = _momentum_residual(params, "consistent", x, ground, ground_rate, force)
        assert abs(residual) <= 1e-10 * scale


@pytest.mark.parametrize("parameter_set", PARAMETER_SETS)
def test_paper_coupling_creates_momentum_from_a_main_gear_force(parameter_set):
    params = load_parameters(overrides=PARAMETER_SETS[parameter_set])
    rng = np.random.default_rng(6)
    x, ground, ground_rate = rng.standard_normal(12) * 0.05, 0.05 * rng.standard_normal(3), rng.standard_normal(3)
    for gear in (1, 2):
        force = np.zeros(3)
        force[gear] = 1e4
        residual, _ = _momentum_residual(params, "paper", x, ground, ground_rate, force)
        # eqs 1–12 put F_i into the pitch/roll equation and +F_i on the wheel: a net external force F_i
        assert residual == pytest.approx(force[gear], rel=1e-8)
    # the nose force enters the bounce equation and its wheel with opposite signs: no net force there
    residual, scale = _momentum_residual(params, "paper", x, ground, ground_rate, np.array([1e4, 0.0, 0.0]))
    assert abs(residual) <= 1e-10 * scale


@pytest.mark.parametrize("gear", (0, 1, 2))
def test_equilibrium_under_a_constant_active_force(fokker, gear):
    """Zero runway, constant F on one gear: the equilibrium K x = B_a F. Consistent coupling: the tyres
    carry exactly the static load (Σ kt δ = 0, the force is internal). Paper coupling, main gear: the
    tyres lose F (Σ kt δ = −F), as if an external hand lifted the aircraft."""
    force = np.zeros(3)
    force[gear] = 1e4
    kt = np.array([fokker[f"kt{i}"] for i in (1, 2, 3)])
    for coupling in COUPLINGS:
        m = numeric_matrices(fokker, coupling)
        q = np.linalg.solve(m["K"], m["B_a"] @ force)
        x = np.concatenate([q, np.zeros(6)])
        xdot = np.array(plant_function(coupling)(x, np.zeros(3), np.zeros(3), force, fokker.vector())).ravel()
        assert np.abs(xdot).max() <= 1e-9 * np.abs(force).max() / fokker["m1"]  # it is an equilibrium
        tyre_total = kt @ (-q[3:])
        if coupling == "consistent" or gear == 0:
            assert abs(tyre_total) <= 1e-9 * force[gear]
        else:
            assert tyre_total == pytest.approx(-force[gear], rel=1e-9)
    # consistent: the strut pushed to extend (F > 0 pushes fuselage up at that gear, wheel down)
    m = numeric_matrices(fokker, "consistent")
    q = np.linalg.solve(m["K"], m["B_a"] @ force)
    strut = m["T"] @ q[:3] - q[3:]
    assert strut[gear] > 0


# ---------------------------------------------------------------- the fixed-step path

def test_fixed_matches_cvodes_on_every_column(fokker, bump_grid, bump_cvodes):
    # Default RK4 step (0.2 ms; the random runway sets it, see test_simulation.py). At 0.5 ms this
    # case measured worst 8.9e-6 of peak (roll_acc), 6.4e-6 (pitch_acc), 1.4e-6 (bounce_acc).
    fixed = simulate(passive_system("consistent"), PaperBumps().elevation, fokker.vector(), bump_grid, "fixed")
    assert fixed.solver["step_s"] == pytest.approx(DEFAULT_MAX_STEP)
    np.testing.assert_array_equal(fixed.t, bump_cvodes.t)
    errors = {c: peak_error(fixed[c], bump_cvodes[c]) for c in CONTRACT_COLUMNS}
    assert max(errors.values()) < 1e-4, errors
    for gear in GEARS:  # passive: no active force, on both paths
        assert np.all(fixed[f"force_{gear}"] == 0.0) and np.all(bump_cvodes[f"force_{gear}"] == 0.0)
    assert max(peak_error(fixed[c], bump_cvodes[c]) for c in bump_cvodes.columns) < 1e-4


@pytest.mark.slow
def test_fixed_at_1ms_step_misses_the_bound(fokker, bump_grid, bump_cvodes):
    # At h = 1 ms (h·|λ_max| ≈ 2.7, at RK4's stability edge) the run is stable but measured worst
    # 6.9e-4 of peak (roll_acc; pitch_acc 2.4e-4, strut_rate_left 1.7e-4, bounce_acc 5.3e-5): over the
    # 1e-4 agreement (0.5 ms gives 8.9e-6, 77× smaller, ≈ 2⁴ × 4.8).
    fixed = simulate(passive_system("consistent"), PaperBumps().elevation, fokker.vector(), bump_grid, "fixed",
                     max_step=1e-3)
    assert fixed.solver["step_s"] == pytest.approx(1e-3)
    worst = max(peak_error(fixed[c], bump_cvodes[c]) for c in CONTRACT_COLUMNS)
    assert 1e-4 < worst < 1e-2, worst


# ---------------------------------------------------------------- no zero-order hold in the inputs

@pytest.mark.slow
def test_inputs_are_not_held(fokker, bump_oracle):
    """cvodes at output_dt 2 ms and 1 ms agrees with the exact-input oracle to ~1e-8 of peak at both
    (measured 1.1e-8 and 2.0e-8: the solver tolerances, no Δt dependence), whereas the oracle with
    u_g, u̇_g held at the previous sample is off by O(Δt): measured 3.0e-2 / 1.2e-2 of peak (roll_acc),
    bounce 5.35e-3 / 2.68e-3 — halving with Δt."""
    exact = {c: bump_oracle[c][::2] for c in RESPONSE_COLUMNS}  # the 2 ms times, common to both grids
    cubic, held = {}, {}
    for dt, stride in ((2e-3, 1), (1e-3, 2)):
        result = simulate(passive_system("consistent"), PaperBumps().elevation, fokker.vector(),
                          TimeGrid(10.0, dt), "cvodes")
        np.testing.assert_allclose(result.t[::stride], bump_oracle["t"][::2], rtol=0, atol=1e-12)
        cubic[dt] = {c: peak_error(result[c][::stride], exact[c]) for c in RESPONSE_COLUMNS}
        zoh = oracle_simulate_held(fokker.values, HandBumps(), dt, 10.0)
        held[dt] = {c: peak_error(zoh[c][::stride], exact[c]) for c in RESPONSE_COLUMNS}
    for dt in cubic:
        assert max(cubic[dt].values()) < 1e-6, (dt, cubic[dt])
        assert max(held[dt].values()) > 1e4 * max(cubic[dt].values())
    for c in DISPLACEMENT_COLUMNS:  # first order: the error halves with Δt
        assert 1.8 < held[2e-3][c] / held[1e-3][c] < 2.2, (c, held[2e-3][c], held[1e-3][c])
    for c in RESPONSE_COLUMNS:
        assert 1.5 < held[2e-3][c] / held[1e-3][c] < 3.0, (c, held[2e-3][c], held[1e-3][c])
