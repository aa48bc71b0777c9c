"""The optimisation layer's gear types (optimize.laws): the LQR as a sampled law is the Riccati
feedback on its own model, its verdict's eigenvalues are its closed loop's, the unconstrained MPC
without a terminal cost is the finite-horizon Riccati gain (an oracle independent of the QP), and
both laws are in the registry the study reads."""
from __future__ import annotations

import numpy as np
import pytest

from activegear.models.controllers import LAWS
from activegear.models.parameters import load_parameters
from activegear.models.stability import sampled_loop_eigenvalues
from activegear.optimize import laws as L
from activegear.optimize.lqr import MpcWeights, solve_dare


@pytest.fixture(scope="module")
def aircraft():
    return load_parameters("fokker_paper")


def options(law, **changes):
    out = {p.name: p.default for p in law.parameters}
    out.update(changes)
    return out


def test_register_adds_mpc_and_lqr_once():
    L.register()
    L.register()
    assert LAWS["mpc"] is L.LAW_MPC and LAWS["lqr"] is L.LAW_LQR
    assert list(LAWS).count("mpc") == 1


def test_lqr_law_is_the_riccati_feedback_on_its_own_model(aircraft):
    """On its own prediction model from a displaced state, far from the force limit, the law's forces
    are −K z̃ with K from SciPy's Riccati solution (an independent oracle), to 1e-6 of their peak."""
    scipy_linalg = pytest.importorskip("scipy.linalg")
    loop = L.LAW_LQR.build(aircraft, options(L.LAW_LQR))
    law = loop.sampled
    cost = law.anchor.cost
    p = scipy_linalg.solve_discrete_are(cost["A"], cost["B"], cost["Q"], cost["R"], s=cost["N"])
    k = np.linalg.solve(cost["R"] + cost["B"].T @ p @ cost["B"], cost["B"].T @ p @ cost["A"] + cost["N"].T)
    model = law.model
    law.start(0.0, None, None)
    z = np.zeros(model.n_z + 3)
    z[6] = 0.005  # bounce rate 5 mm/s
    got, want = [], []
    for step in range(20):
        force = law(step * law.control_dt, z[:12], None)
        v_ref = -k @ z
        v = force / model.force_limit
        got.append(force)
        want.append(model.force_limit * v_ref)
        z = np.concatenate([model.A @ z[:model.n_z] + model.B @ v + model.e, v])
    got, want = np.array(got), np.array(want)
    assert np.max(np.abs(want)) < 0.5 * np.min(model.force_limit)  # no clipping
    assert np.max(np.abs(got - want)) <= 1e-6 * np.max(np.abs(want))
    assert law.record()["saturated_steps"] == 0


def test_the_verdict_reads_the_laws_own_loop(aircraft):
    """The verdict's eigenvalues are ln μ/Δt_c of the LQR's extended closed loop: their largest
    |μ| = exp(Re λ_max Δt_c) is the anchor's spectral radius, and < 1 (stable)."""
    loop = L.LAW_LQR.build(aircraft, options(L.LAW_LQR))
    law = loop.sampled
    eig = sampled_loop_eigenvalues(loop.system, loop.parameters, law)
    assert np.exp(np.max(eig.real) * law.control_dt) == pytest.approx(law.anchor.spectral_radius, rel=1e-9)
    assert law.anchor.spectral_radius < 1


def test_receding_gain_without_terminal_cost_tends_to_the_lqr(aircraft):
    """The finite-horizon Riccati gain (the unconstrained MPC with no terminal cost) approaches the
    infinite-horizon one as the horizon grows, and differs from it at a short horizon."""
    law = L.LAW_MPC.build(aircraft, options(L.LAW_MPC, horizon=0.03, terminal="none")).sampled
    short = L.receding_gain(law)
    cost = law.anchor.cost
    k_inf = law.anchor.K_scaled
    law.horizon = 3000  # the recursion only (no QP is solved here)
    long = L.receding_gain(law)
    assert np.max(np.abs(long - k_inf)) <= 1e-6 * np.max(np.abs(k_inf))
    assert np.max(np.abs(short - k_inf)) > 1e-3 * np.max(np.abs(k_inf))
    p = solve_dare(cost["A"], cost["B"], cost["Q"], cost["R"], cost["N"])
    assert np.all(np.isfinite(p))


def test_unconstrained_mpc_without_terminal_cost_is_the_receding_gain(aircraft):
    """The QP's first move with no terminal cost and no active limit equals −K_N z̃ from the
    Riccati recursion (NumPy, no QP): the MPC's verdict eigenvalues are of the law it applies."""
    law = L.LAW_MPC.build(aircraft, options(L.LAW_MPC, horizon=0.05, terminal="none")).sampled
    k_n = L.receding_gain(law)
    law.start(0.0, None, None)
    z = np.zeros(law.model.n_z + 3)
    z[6], z[7] = 0.004, 0.002
    force = law(0.0, z[:12], None)
    want = law.model.force_limit * (-k_n @ z)
    assert np.max(np.abs(want)) < 0.5 * np.min(law.model.force_limit)
    assert np.max(np.abs(force - want)) <= 1e-6 * np.max(np.abs(want))


def test_mpc_description_names_its_settings(aircraft):
    loop = L.LAW_MPC.build(aircraft, options(L.LAW_MPC))
    d = loop.description
    assert d["type"] == "mpc" and d["horizon_steps"] == 10 and d["preview"] == "none" and not loop.linear
    static = aircraft.static_state()["strut_load"]
    assert d["force_limit"]["nose"] == pytest.approx(0.25 * static[0])
    assert set(L.summary_mpc(d)) == {"horizon, interval", "preview", "weights", "force limit nose / main (N)"}
