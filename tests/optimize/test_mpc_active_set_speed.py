"""The constrained step's faster linear algebra (issue 22 item 2) gives the answers of the plain
formulas: G's rows whole, kept lazily or formed in one product are C H⁻¹ Cᵀ's; the row bounds
from their constant parts are the row-by-row ones; the dual active-set method with G whole or
lazy gives the same forces, working set and iterations."""
from __future__ import annotations

import numpy as np

from activegear.optimize import mpc as M


def _random_qp(rng, n=30, m=90):
    q = rng.standard_normal((n, n))
    h = q @ q.T + 0.5 * np.eye(n)
    g = 3.0 * rng.standard_normal(n)
    C = np.vstack([rng.standard_normal((m, n)), np.eye(n), -np.eye(n)])
    b = np.concatenate([-rng.uniform(0.5, 2.0, m), -np.ones(2 * n)])
    h_inv = np.linalg.inv(h)
    return h, g, C, b, h_inv, C @ h_inv


def test_gram_rows_whole_lazy_and_batched_agree():
    rng = np.random.default_rng(3)
    _, _, C, _, h_inv, M_ = _random_qp(rng)
    G = C @ h_inv @ C.T
    whole, lazy = M.GramRows(C, M_, M_ @ C.T), M.GramRows(C, M_)
    W = [5, 17, 5, 140, 3]
    for gram in (whole, lazy):
        np.testing.assert_allclose(gram.rows(W), G[W], rtol=0, atol=1e-12 * np.abs(G).max())
        np.testing.assert_allclose(gram.block(W), G[np.ix_(W, W)], rtol=0, atol=1e-12 * np.abs(G).max())
        np.testing.assert_allclose(gram.row(140), G[140], rtol=0, atol=1e-12 * np.abs(G).max())
    assert set(lazy.kept) == set(W)  # the missing rows formed at once, each kept once


def test_dual_active_set_with_g_whole_or_lazy_gives_the_same_answer():
    rng = np.random.default_rng(5)
    for _ in range(8):
        h, g, C, b, h_inv, M_ = _random_qp(rng)
        cold = M.dual_active_set(C, M_, -h_inv @ g, b, G=M.GramRows(C, M_))
        whole = M.dual_active_set(C, M_, -h_inv @ g, b, G=M.GramRows(C, M_, M_ @ C.T))
        assert cold[4] == whole[4] == "optimal"
        assert cold[1] == whole[1] and cold[3] == whole[3]
        np.testing.assert_allclose(whole[0], cold[0], rtol=0, atol=1e-11)
        # and the KKT conditions themselves
        v, W, lam = whole[:3]
        assert np.all(C @ v - b >= -1e-9) and np.all(lam >= 0)
        assert np.max(np.abs(h @ v + g - C[W].T @ lam)) <= 1e-9 * np.max(np.abs(g))


def test_row_bounds_equal_the_row_by_row_formula():
    from activegear.models.parameters import load_parameters
    from activegear.optimize.lqr import MpcWeights
    aircraft = load_parameters("fokker_paper")
    travel = aircraft.strut_travel()
    load = aircraft.static_state()["strut_load"]
    lim = M.MpcLimits(tuple(0.25 * load), tuple(travel["extension"]), (0.003,) * 3, force_rate=tuple(2.0 * load))
    law = M.MpcLaw(aircraft.vector(), 0.01, 6, MpcWeights(), lim, sample_dt=0.002)
    rows, c, p = law.qp.parts["rows"], law.qp.parts["condensed"], law.qp.parts
    assert rows["G"].whole and rows["G"].full is None  # small: G to be whole, formed when a run starts
    law.start(0.0, np.zeros(12), aircraft.vector())
    assert rows["G"].full is not None
    rng = np.random.default_rng(2)
    offsets, v_prev = rng.standard_normal(c["A_c"].shape[0]), rng.uniform(-1, 1, 3)
    b = M._row_bounds(law, rows, offsets, v_prev)
    rate = p["rate"][rows["rate_g"]]
    b_rate = np.tile(np.repeat(-rate, 2), law.horizon)
    b_rate[:2 * rate.size] += np.ravel(np.column_stack([v_prev[rows["rate_g"]], -v_prev[rows["rate_g"]]]))
    expected = np.concatenate([c["lo"][rows["lo_rows"]] - offsets[rows["lo_rows"]],
                               -(c["up"][rows["up_rows"]] - offsets[rows["up_rows"]]), b_rate,
                               -np.ones(2 * 3 * law.horizon)])
    np.testing.assert_array_equal(b, expected)
    assert b.shape == (rows["C"].shape[0],)


def test_row_values_by_structure_equal_c_v():
    """`_one_sided_rows`' values(v): C v from A_c's distinct rows and the box's ±v."""
    from activegear.models.parameters import load_parameters
    from activegear.optimize.lqr import MpcWeights
    aircraft = load_parameters("fokker_paper")
    travel = aircraft.strut_travel()
    load = aircraft.static_state()["strut_load"]
    for rate in (np.inf, 2.0):
        lim = M.MpcLimits(tuple(0.25 * load), tuple(travel["extension"]), (0.003,) * 3, force_rate=tuple(rate * load))
        law = M.MpcLaw(aircraft.vector(), 0.01, 6, MpcWeights(), lim, sample_dt=0.002)
        rows = law.qp.parts["rows"]
        v = np.random.default_rng(4).uniform(-1, 1, rows["C"].shape[1])
        scale = np.abs(rows["C"]).sum(1).max()
        np.testing.assert_allclose(rows["values"](v), rows["C"] @ v, rtol=0, atol=1e-14 * scale)
