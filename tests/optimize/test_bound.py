"""The optimal-control bound (optimize.bound): its QP against an independent discrete LQR (SciPy's
Riccati solver on a plant discretised here from the mass, damping and stiffness matrices), its
optimal cost against the same forces re-simulated with CVODES, the constraint generation, and
mutations of the transcription (the force's zero-order hold, a filter state) that these checks catch.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from activegear.models.controllers.sampled import forced_plant_system
from activegear.models.exact import affine_terms

from activegear.models import comfort as C
from activegear.models.parameters import load_parameters
from activegear.models.plant import ground_equilibrium_state, numeric_matrices
from activegear.models.runway import PaperBumps, TimedBump
from activegear.models.simulation import TimeGrid
from activegear.optimize import bound as B


@pytest.fixture(scope="module")
def aircraft():
    return load_parameters("fokker_paper")


def reach(params):
    return 0.25 * params.static_state()["strut_load"]


def lqr_oracle(params, dt, weights, force_limit):
    """z0 ↦ z0ᵀ P z0, the infinite-horizon cost Σ_k ‖o_k‖²_W + Σ w_F (F/F_max)² of the plant held
    over dt with the comfort filters on its accelerations, built independently of optimize.bound:
    the continuous plant from M, C, K, B_a, its zero-order hold by scipy's expm, the accelerations
    M⁻¹(B_a F − C q̇ − K q), and the cross term of outputs y = C z + D F (Q = CᵀWC, N = CᵀWD,
    R = DᵀWD + R_F)."""
    m = numeric_matrices(params)
    minv = np.linalg.inv(m["M"])
    a = np.block([[np.zeros((6, 6)), np.eye(6)], [-minv @ m["K"], -minv @ m["C"]]])
    b = np.vstack([np.zeros((6, 3)), minv @ m["B_a"]])
    aug = np.zeros((15, 15))
    aug[:12, :12], aug[:12, 12:] = a * dt, b * dt
    e = sla.expm(aug)
    ad, bd = e[:12, :12], e[:12, 12:]
    acc_c, acc_d = a[6:9], b[6:9]  # bounce, pitch, roll accelerations
    filters = [C.state_space(name, dt) for _, name, _, _ in B.AXES]
    nf = sum(f[0].shape[0] for f in filters)
    n = 12 + nf
    A = np.zeros((n, n))
    Bm = np.zeros((n, 3))
    Cz = np.zeros((3, n))
    Dz = np.zeros((3, 3))
    A[:12, :12], Bm[:12] = ad, bd
    at = 12
    for i, (fa, fb, fc, fd) in enumerate(filters):
        k = fa.shape[0]
        A[at:at + k, at:at + k] = fa
        A[at:at + k, :12] = fb @ acc_c[i:i + 1]
        Bm[at:at + k] = fb @ acc_d[i:i + 1]
        Cz[i, at:at + k] = fc[0]
        Cz[i, :12] = fd[0, 0] * acc_c[i]
        Dz[i] = fd[0, 0] * acc_d[i]
        at += k
    w = np.diag([getattr(weights, key) * factor ** 2 for key, _, _, factor in B.AXES])
    q = Cz.T @ w @ Cz
    cross = Cz.T @ w @ Dz
    r = Dz.T @ w @ Dz + weights.force * np.diag(1.0 / np.asarray(force_limit) ** 2)
    p, remaining = refined_dare(A, Bm, q, r, cross)

    def cost(z0):
        return float(z0 @ p @ z0)

    cost.error = lambda z0: abs(float(z0 @ remaining @ z0))  # its first-order error estimate along z0
    return cost


def refined_dare(a, b, q, r, s):
    """SciPy's stabilising DARE solution refined by one Newton (Hewer) step, and the next step.
    Each step is E = L⁻¹(Res(P)) (L(X) = X − A_cᵀXA_c, a Stein solve): P's first-order forward error,
    as the residual is exactly a backward error in Q. SciPy's own P is off by an amount that changes
    with its version (1.3e-8 of z0ᵀPz0 along the flat-QP test's start with SciPy 1.17), of the order
    of the 8-s truncation gap; refined, the next step is 2e-10 (round-off: more steps stay there)."""
    def step(p):
        x = a.T @ p @ b + s
        k = np.linalg.solve(r + b.T @ p @ b, x.T)
        res = a.T @ p @ a - x @ k + q - p
        return sla.solve_discrete_lyapunov((a - b @ k).T, 0.5 * (res + res.T))

    p = sla.solve_discrete_are(a, b, q, r, s=s)
    p = p + step(p)
    return p, step(p)


def flat_qp(params, duration, dt, x0, weights):
    grid = TimeGrid(duration, dt)
    limits = B.Limits.of(reach(params), params)
    coeffs = np.zeros((12, grid.n_intervals))
    return B.transcribe(params.vector(), coeffs, grid, dt, x0, weights, limits)


@pytest.mark.slow  # ~25 s: the 8-s record is 200 QP stages
def test_qp_equals_lqr_on_a_flat_runway_with_the_gap_shrinking_with_the_record(aircraft):
    """From a displaced start on a flat runway (no constraint active: every force well inside its
    limit, the struts and tyres far from theirs) the QP's optimal cost is the truncated LQR cost;
    the truncation (no cost past the record's end) is what separates it from x0ᵀPx0, and that gap
    shrinks as the record grows (measured: 3.2e-3 at 2 s, 3.7e-5 at 4 s, 1.9e-8 at 8 s relative — the
    slowest closed-loop mode decays at ~0.9 s⁻¹), so the test holds 4 s below 1e-4, 8 s below 1e-7
    and the 8-s gap at least 100× smaller than the 4-s one."""
    dt = 0.002  # 500 Hz: inside the weightings' range (≥ 250 Hz); control interval = output step
    weights = B.Weights(force=1e-3)
    x0 = np.zeros(12)
    x0[0], x0[1], x0[2] = 0.004, 0.002, -0.001  # bounce 4 mm, pitch 2 mrad, roll −1 mrad
    oracle = lqr_oracle(aircraft, dt, weights, reach(aircraft))
    z0 = np.zeros(12 + 26)
    z0[:12] = x0
    exact = oracle(z0)
    # The gap is ≥ 0 (a truncated horizon costs less); measured it is off by the oracle's error (10×
    # its estimate, 2e-9) and the QP's (HPIPM's 1e-10 KKT residuals on the O(1e2) scaled objective).
    slack = 10 * oracle.error(z0) / exact + 1e-10
    gaps = {}
    for duration in (4.0, 8.0):
        qp = flat_qp(aircraft, duration, dt, x0, weights)
        solution = B.solve(qp)
        assert solution.solver["success"]
        assert np.max(np.abs(solution.forces) / reach(aircraft)) < 0.5  # no force limit active
        assert solution.solver["constraint_rows"] == 0  # nothing near a stroke or tyre limit
        total = solution.objective * qp.scale
        gaps[duration] = (exact - total) / exact
    assert -slack <= gaps[4.0] < 1e-4
    assert -slack <= gaps[8.0] < 1e-7
    assert gaps[8.0] < 1e-2 * gaps[4.0]


@pytest.fixture(scope="module")
def bump_case(aircraft):
    """One 30 mm, 0.2 s bump under the left main gear on a 2-s record, solved once."""
    grid = TimeGrid(2.0, 0.001)
    runway = PaperBumps((TimedBump("left", 0.03, 0.3, 0.2),))
    x0 = ground_equilibrium_state(aircraft.vector(), runway.elevation(np.zeros(1))[0])
    weights = B.Weights()
    limits = B.Limits.of(reach(aircraft), aircraft)
    qp = B.transcribe(aircraft.vector(), B.runway_cubics(grid, runway), grid, 0.005, x0, weights, limits)
    solution = B.solve(qp)
    result = B.resimulate(solution.forces, 0.005, aircraft.vector(), runway, grid, x0)
    return {"grid": grid, "runway": runway, "x0": x0, "weights": weights, "limits": limits, "qp": qp,
            "solution": solution, "result": result}


def test_qp_objective_equals_its_cvodes_resimulation(bump_case):
    """The QP's optimal cost is the objective of its forces re-simulated with CVODES, scored by
    models.comfort's weight_signal: to 1e-6 relative (measured 3e-9; CVODES at 1e-10 reltol)."""
    c = bump_case
    assert c["solution"].solver["success"]
    resim = B.objective_terms(c["result"].columns, c["grid"].output_dt, c["weights"], c["limits"].force)
    assert abs(resim["total"] - c["solution"].objective) / resim["total"] < 1e-6
    predicted = B.predicted_objective(c["qp"], c["solution"].forces)
    assert abs(predicted["total"] - c["solution"].objective) / predicted["total"] < 1e-9
    # the force limit is what binds on this case: the bound uses the actuator's whole reach
    assert np.max(np.abs(c["solution"].forces[:, 1])) == pytest.approx(c["limits"].force[1], rel=1e-6)


def test_a_wrong_force_hold_or_filter_state_breaks_the_agreement(bump_case):
    """Mutations of the transcription: the force's map by Euler (B·Δt) instead of the zero-order
    hold, or one coefficient of the Wk filter's state off by 1 %, and the QP's model no longer
    predicts the CVODES record (the agreement test above fails by > 1e-4)."""
    c = bump_case
    resim = B.objective_terms(c["result"].columns, c["grid"].output_dt, c["weights"], c["limits"].force)["total"]
    qp = c["qp"]
    good = dict(qp.step)
    try:
        terms = affine_terms(forced_plant_system(), load_parameters("fokker_paper").vector())
        euler = good["B_F"].copy()
        euler[:12] = terms["B_w"][:, 3:6] * c["grid"].output_dt
        qp.step = {**good, "B_F": euler}
        wrong_hold = B.predicted_objective(qp, c["solution"].forces)["total"]
        a = good["A"].copy()
        a[12, 12] *= 1.01  # the first state of the Wk filter
        qp.step = {**good, "A": a}
        wrong_filter = B.predicted_objective(qp, c["solution"].forces)["total"]
    finally:
        qp.step = good
    assert abs(wrong_hold - resim) / resim > 1e-4
    assert abs(wrong_filter - resim) / resim > 1e-4


def test_constraints_hold_on_the_resimulation_and_bind_when_tight(aircraft, bump_case):
    """With a least tyre force above what the bound left on the nose tyre, constraint generation
    brings the rows in and the CVODES record keeps them (to 1e-6 of the static tyre load); the
    bound rises, as it must when the feasible set shrinks."""
    c = bump_case
    free = B.constraint_report(c["result"].columns, c["limits"])
    assert all(entry["violation"] == 0 for entry in free.values())
    least = -free["tyre_contact_nose"]["value"]
    tight = B.Limits(c["limits"].force, c["limits"].extension, c["limits"].compression, least + 2000.0)
    qp = B.transcribe(aircraft.vector(), B.runway_cubics(c["grid"], c["runway"]), c["grid"], 0.005, c["x0"],
                      c["weights"], tight)
    solution = B.solve(qp)
    assert solution.solver["success"] and solution.solver["constraint_rows"] > 0
    assert solution.objective > c["solution"].objective
    result = B.resimulate(solution.forces, 0.005, aircraft.vector(), c["runway"], c["grid"], c["x0"])
    report = B.constraint_report(result.columns, tight)
    static = aircraft.static_state()["tyre_load"][0]
    assert report["tyre_contact_nose"]["violation"] < 1e-6 * static


def test_bad_weights_are_refused():
    with pytest.raises(ValueError, match="at least one"):
        B.Weights(bounce=0, pitch=0, roll=0, strut=0)
    with pytest.raises(ValueError, match="strictly convex"):
        B.Weights(force=0)
