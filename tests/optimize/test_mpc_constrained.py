"""The MPC's constrained step (issue 22, item 2): where a stroke row binds, the condensed QP (the
forces alone, slacks at zero) by the dual active-set method (optimize.mpc.dual_active_set) with its
certificate — KKT of the condensed QP, and per slack the soft rows' multipliers at most ρ (the exact
penalty) — equals the sparse QP's solution by HPIPM (the previous path) within its tolerance;
an iteration cap that is hit is a failed solve, counted, and the documented fallback is applied."""
from __future__ import annotations

import numpy as np
import pytest

from activegear.models.parameters import load_parameters
from activegear.optimize import mpc as M
from activegear.optimize.lqr import MpcWeights

CONTROL_DT, SAMPLE_DT, HORIZON = 0.01, 0.002, 15


@pytest.fixture(scope="module")
def stroke_law():
    """Horizon 0.15 s, force 25 % of the static load, compression travel cut to 3 mm; the body
    falling at 0.15 m/s onto the struts: the stroke rows bind."""
    aircraft = load_parameters("fokker_paper")
    travel = aircraft.strut_travel()
    lim = M.MpcLimits(tuple(0.25 * aircraft.static_state()["strut_load"]), tuple(travel["extension"]), (0.003,) * 3)
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, HORIZON, MpcWeights(strut=24.1, force=0.315 ** 2), lim,
                   sample_dt=SAMPLE_DT)
    x0 = np.zeros(12)
    x0[6] = -0.15
    return law, x0


def test_the_active_set_step_satisfies_the_kkt_conditions_and_is_the_qp_optimum(stroke_law):
    """Stationarity H_c v + g_c = C_Wᵀλ to 1e-9 of ‖g_c‖∞, λ ≥ 0, every row C v ≥ b within
    ACTIVE_SET_TOL (1e-9), the soft rows' multipliers per slack ≤ ρ; a stroke row is in W. The
    forces equal the sparse QP's optimum by qpOASES (the same QP, states and slacks kept) within
    1e-7 of F_max (qpOASES's own termination tolerance ~1e-9 on the KKT residual, times ‖H_c⁻¹‖;
    measured ~1e-12) and HPIPM's within 1e-5 (its stated stationarity tolerance 1e-10 on multipliers of
    order ρ = 1e4: it stops at its cap there; measured ~1e-8)."""
    law, x0 = stroke_law
    law.start(0.0, x0, None)
    z, r = law.state_estimate(x0), law.runway_stages(0.0, None)
    free = M._free_response(law, z, r)
    g_c, offsets = free.g_c, free.offsets
    assert M._shortcut(law, z, r) is None  # a soft row binds
    rows, c = law.qp.parts["rows"], law.qp.parts["condensed"]
    b = M._row_bounds(law, rows, offsets, z[law.model.n_z:])
    v, W, lam, iterations, status = M.dual_active_set(rows["C"], rows["M"], -c["H_inv"] @ g_c, b)
    assert status == "optimal" and iterations > 0
    W = np.array(W, int)
    h_c = np.linalg.inv(c["H_inv"])
    assert np.max(np.abs(h_c @ v + g_c - rows["C"][W].T @ lam)) <= 1e-9 * np.max(np.abs(g_c))
    assert np.all(lam >= 0) and np.all(rows["C"] @ v - b >= -M.ACTIVE_SET_TOL)
    soft = rows["slack"][W] >= 0
    assert soft.any()  # a stroke row is held: the check covers one
    assert np.max(np.bincount(rows["slack"][W][soft], weights=lam[soft])) <= law.slack_penalty
    solution, outcome = M._solve(law, z, r)
    assert outcome == "active_set"
    forces = solution[law.qp.nx:law.qp.nx + 3]
    assert np.max(np.abs(forces - v[:3])) <= 1e-12
    aircraft = load_parameters("fokker_paper")
    other = M.MpcLaw(aircraft.vector(), CONTROL_DT, HORIZON, law.weights, law.limits, sample_dt=SAMPLE_DT,
                     shortcut=False)
    out = other.qp.solver(**M.qp_arguments(other, z, r))
    sparse = np.array(out["x"]).ravel()
    qp = other.qp
    plan = np.concatenate([sparse[k * qp.stride + qp.nx:k * qp.stride + qp.nx + 3] for k in range(HORIZON)])
    assert np.max(np.abs(plan - v)) <= 1e-5


def test_a_hit_iteration_cap_is_a_counted_failed_solve_and_the_previous_plan_is_applied(stroke_law):
    """Two steps with the default cap, then the cap at 0: the third step is a failed solve, counted
    (failed_solves, iteration_cap_hits), and the force applied is the previous plan's next move
    (the plan shifted one stage), clipped to the box and the rate — not the capped iterate."""
    law, x0 = stroke_law
    law.start(0.0, x0, None)
    model = law.model
    z = np.zeros(model.n_z)
    z[:12] = x0
    for k in range(2):
        v = law(k * CONTROL_DT, z[:12], None) / model.force_limit
        z = model.A @ z + model.B @ v
    assert law.outcomes == ["active_set", "active_set"]
    expected = np.clip(law._warm[law.qp.nx:law.qp.nx + 3], -1.0, 1.0)
    law.active_set_max_iter = 0
    try:
        applied = law(2 * CONTROL_DT, z[:12], None) / model.force_limit
    finally:
        law.active_set_max_iter = M.ACTIVE_SET_MAX_ITER
    record = law.record()
    assert law.outcomes[-1] == "failed"
    assert record["failed_solves"] == 1 and record["iteration_cap_hits"] == 1
    assert record["failed_steps"][0]["reason"] == "active-set iteration cap"
    assert record["binding_steps"] == 3 and record["binding_share"] == 1.0
    assert np.max(np.abs(applied - expected)) <= 1e-15
    assert "previous plan" in record["fallback"]


def test_dual_active_set_on_random_qps_satisfies_its_kkt_conditions():
    """Random strictly convex QPs (n = 40, 120 random rows and the box), cold and warm (from the
    cold answer's W): every answer keeps the rows within tol, λ ≥ 0, Hv + g = C_Wᵀλ to 1e-9·‖g‖;
    the warm start from the optimal W takes ≤ 2 iterations."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        n = 40
        q = rng.standard_normal((n, n))
        h = q @ q.T + 0.5 * np.eye(n)
        g = 3.0 * rng.standard_normal(n)
        C = np.vstack([rng.standard_normal((120, n)), np.eye(n), -np.eye(n)])
        b = np.concatenate([-rng.uniform(0.5, 2.0, 120), -np.ones(2 * n)])
        h_inv = np.linalg.inv(h)
        M_ = C @ h_inv
        for start in (None, "warm"):
            s = None if start is None else W
            v, W, lam, iterations, status = M.dual_active_set(C, M_, -h_inv @ g, b, s)
            assert status == "optimal"
            assert np.all(C @ v - b >= -1e-9) and np.all(lam >= 0)
            assert np.max(np.abs(h @ v + g - C[W].T @ lam)) <= 1e-9 * np.max(np.abs(g))
            if start is not None:
                assert iterations <= 2
