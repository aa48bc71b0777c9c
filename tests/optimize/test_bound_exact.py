"""The bound with the exact objective (optimize.bound, cost="exact"; issue 20 item 4): the QP's
optimal objective is the continuous J of its own forces — the plant with the analogue ISO filters
and the cost as one more state, integrated by SciPy's DOP853 over every output interval with the
runway's cubic and the held force, and the tail by Radau over the free response — to 1e-6
relative; the exact bound's J is below the sampled bound's forces' exact J (it minimises it), and
the tail's share is reported."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from activegear.models.parameters import load_parameters
from activegear.models.runway import PaperBumps, TimedBump
from activegear.models.simulation import TimeGrid
from activegear.optimize import bound as B
from activegear.optimize import exact_cost as X

CONTROL_DT = 0.005


@pytest.fixture(scope="module")
def case():
    aircraft = load_parameters("fokker_paper")
    grid = TimeGrid(0.3, 0.001)
    runway = PaperBumps((TimedBump("left", 0.03, 0.05, 0.2),))
    limits = B.Limits.of(0.25 * aircraft.static_state()["strut_load"], aircraft)
    weights = B.Weights(strut=10.0, force=1e-2)
    coeffs = B.runway_cubics(grid, runway)
    out = {}
    for cost in B.COSTS:
        qp = B.transcribe(aircraft.vector(), coeffs, grid, CONTROL_DT, np.zeros(12), weights, limits, cost=cost)
        out[cost] = (qp, B.solve(qp))
    model = X.continuous_model(aircraft.vector(), weights, limits.force)
    return {"grid": grid, "coeffs": coeffs, "model": model, "weights": weights, "limits": limits, **out}


def continuous_cost(model, grid, coeffs, forces) -> tuple[float, float]:
    """(∫₀ᵀ cost dt, tail) by DOP853 (rtol 1e-12) over each output interval, the cost a state of the
    ODE; the tail by Radau over 30 s of the free response from the end (runway held)."""
    v_all = np.repeat(forces, grid.n_intervals // forces.shape[0], axis=0) / model.force_limit[None, :]
    dt = grid.output_dt
    lz, lr, lrd, lv, l0 = (np.vstack([np.atleast_2d(row[i].T).T if i == 4 else row[i] for row in model.rows.values()])
                           if i < 4 else np.concatenate([row[4] for row in model.rows.values()]) for i in range(5))

    def integrand(z, r, rdot, v):
        y = lz @ z + lr @ r + lrd @ rdot + lv @ v + l0
        return float(y @ y)

    z = np.zeros(model.n_z)
    total = 0.0
    c = coeffs.reshape(4, 3, -1)
    for k in range(grid.n_intervals):
        ck, v = c[:, :, k], v_all[k]

        def rhs(t, y):
            s = t / dt
            r = ck[0] + ck[1] * s + ck[2] * s ** 2 + ck[3] * s ** 3
            rdot = (ck[1] + 2 * ck[2] * s + 3 * ck[3] * s ** 2) / dt
            zz = y[:-1]
            return np.append(model.A @ zz + model.B_r @ r + model.B_rdot @ rdot + model.B_v @ v + model.f,
                             integrand(zz, r, rdot, v))

        sol = solve_ivp(rhs, (0.0, dt), np.append(z, 0.0), method="DOP853", rtol=1e-12, atol=1e-14)
        z, total = sol.y[:-1, -1], total + sol.y[-1, -1]
    r_end = c[:, :, -1].sum(axis=0)
    zero = np.zeros(3)

    def free(t, y):
        zz = y[:-1]
        return np.append(model.A @ zz + model.B_r @ r_end + model.f, integrand(zz, r_end, zero, zero))

    tail = solve_ivp(free, (0.0, 30.0), np.append(z, 0.0), method="Radau", rtol=1e-10, atol=1e-16).y[-1, -1]
    return total, tail


@pytest.mark.slow
def test_the_exact_qp_objective_is_the_continuous_cost_of_its_forces(case):
    """The claim of issue 20: the QP's objective equals the continuous J of its forces to 1e-6
    relative (measured 7e-14: DOP853 at rtol 1e-12 and the expm agree to round-off; on this 0.3-s
    record the tail is 37 % of J, the bump ending 0.05 s before the record does)."""
    qp, solution = case["exact"]
    assert solution.solver["success"]
    integral, tail = continuous_cost(case["model"], case["grid"], case["coeffs"], solution.forces)
    j = (integral + tail) / case["grid"].duration
    assert abs(solution.objective - j) <= 1e-6 * j, (solution.objective, j, abs(solution.objective - j) / j)
    detail = solution.detail
    assert detail["tail_share"] == pytest.approx(tail / (integral + tail), rel=1e-4, abs=1e-9)
    assert sum(detail["terms"].values()) == pytest.approx(detail["total"], rel=1e-12)


def test_the_exact_bound_is_below_the_sampled_bounds_forces_in_exact_j(case):
    """The exact bound minimises the exact J: the sampled bound's forces score no lower (each J on
    the same exact scorer; HPIPM's tolerance 1e-10 is far below the gap)."""
    qp_e, exact = case["exact"]
    qp_s, sampled = case["sampled"]
    rescored = B.predicted_objective(qp_e, sampled.forces)
    assert exact.objective <= rescored["total"] * (1 + 1e-9)
    assert 0 <= exact.detail["tail_share"] < 1


def test_an_unknown_cost_is_refused(case):
    qp, _ = case["exact"]
    with pytest.raises(ValueError, match="cost must be one of"):
        B.transcribe(np.zeros(1), case["coeffs"], case["grid"], CONTROL_DT, np.zeros(12), case["weights"],
                     case["limits"], cost="samples")
