"""The optimisation layer's gear types (optimize.laws): the LQR as a sampled law is the Riccati
feedback on its own model, its verdict's eigenvalues are its closed loop's, the unconstrained MPC
without a terminal cost is the finite-horizon Riccati gain (an oracle independent of the QP), and
both laws are in the registry the study reads. (The LQR law's own feedback, gain and cost:
tests/optimize/test_lqr_exact.py.)"""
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


def test_the_apps_registry_holds_mpc_and_lqr_and_the_models_registry_stays_its_own():
    from activegear.gear import GEAR_LAWS

    assert GEAR_LAWS["mpc"] is L.LAW_MPC and GEAR_LAWS["lqr"] is L.LAW_LQR
    assert set(GEAR_LAWS) == set(LAWS) | {"mpc", "lqr"}
    assert "mpc" not in LAWS and "lqr" not in LAWS  # importing the app layer changed nothing in models/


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


@pytest.mark.parametrize("terminal", ["none", "tail"])
def test_unconstrained_mpc_without_terminal_cost_is_the_receding_gain(aircraft, terminal):
    """The QP's first move with no terminal cost (or the free response's tail) and no active limit
    equals −K_N z̃ from the Riccati recursion from that terminal weight (NumPy, no QP): the MPC's
    verdict eigenvalues are of the law it applies."""
    law = L.LAW_MPC.build(aircraft, options(L.LAW_MPC, horizon=0.05, terminal=terminal)).sampled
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


def test_the_default_mpc_shares_the_default_lqrs_state_cost_and_gain(aircraft):
    """The gear types' defaults: the MPC (exact model, terminal P) and the LQR have the same weights
    (Bryson's: force 0.315², strut by bryson_strut_weight), the same cost and Riccati P on the
    deviation state (the MPC's with v⁻ appended, zero on it) and the same gain, so the unconstrained
    MPC's verdict eigenvalues are the LQR's (to the eigensolver's round-off on the extra zero modes:
    the largest real part equal within 1e-9 relative); at rest at the origin both ask no force."""
    mpc_loop, lqr_loop = L.LAW_MPC.build(aircraft, options(L.LAW_MPC)), L.LAW_LQR.build(aircraft, options(L.LAW_LQR))
    assert mpc_loop.description["weights"] == lqr_loop.description["weights"]
    assert mpc_loop.description["weights"]["force"] == pytest.approx(L.BRYSON_FORCE_WEIGHT, rel=1e-15)
    assert mpc_loop.description["model"] == "exact"
    mpc, lqr = mpc_loop.sampled, lqr_loop.sampled
    n = lqr.anchor.n_delta
    assert mpc.model.n_z == n
    for key in ("Q", "N", "R"):
        np.testing.assert_array_equal(mpc.anchor.cost[key][:n, :lqr.anchor.cost[key].shape[1]], lqr.anchor.cost[key])
    np.testing.assert_array_equal(mpc.anchor.P[:n, :n], lqr.anchor.P)
    np.testing.assert_array_equal(mpc.anchor.K_scaled[:, :n], lqr.anchor.K_scaled)
    assert not np.any(mpc.anchor.K_scaled[:, n:]) and not np.any(mpc.anchor.P[n:])
    lam_mpc, lam_lqr = mpc.loop_eigenvalues(), lqr.loop_eigenvalues()
    assert np.max(lam_mpc.real) == pytest.approx(np.max(lam_lqr.real), rel=1e-9)
    assert np.max(np.abs(mpc(0.0, np.zeros(12), None))) == 0.0
