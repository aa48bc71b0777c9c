"""The bound's conic solver built once per structure (optimize.bound.conic_solver): a second solve
of the same structure reuses it with the same answer; constraint rows posed to a stage capacity
give a sparsity that depends on the capacities only and the same rows as without; the exact QP
padded to the sampled QP's state shares its solver and keeps its optimum.
"""
from __future__ import annotations

import numpy as np
import pytest

from activegear.models.parameters import load_parameters
from activegear.models.plant import ground_equilibrium_state
from activegear.models.runway import PaperBumps, TimedBump
from activegear.models.simulation import TimeGrid
from activegear.optimize import bound as B


@pytest.fixture(scope="module")
def problem():
    """A 1-s record with one 30 mm bump under the left main gear, 5-ms forces (10 QP stages)."""
    params = load_parameters("fokker_paper")
    grid = TimeGrid(1.0, 0.001)
    runway = PaperBumps((TimedBump("left", 0.03, 0.3, 0.2),))
    x0 = ground_equilibrium_state(params.vector(), runway.elevation(np.zeros(1))[0])
    limits = B.Limits.of(0.25 * params.static_state()["strut_load"], params)

    def qp(cost="sampled", limits=limits, **kw):
        return B.transcribe(params.vector(), B.runway_cubics(grid, runway), grid, 0.005, x0, B.Weights(), limits,
                            cost=cost, **kw)

    return {"qp": qp, "limits": limits}


def test_a_second_solve_of_a_structure_reuses_its_solver_and_answers_the_same(problem):
    B.clear_solver_cache()
    qp = problem["qp"]()
    first, second = B.solve(qp), B.solve(qp)
    assert [r["solver_reused"] for r in first.solver["rounds"]][0] is False
    assert all(r["solver_reused"] for r in second.solver["rounds"])
    assert second.objective == first.objective
    np.testing.assert_array_equal(second.forces, first.forces)


def test_capacity_rows_fix_the_sparsity_and_hold_the_same_rows(problem):
    qp = problem["qp"]()
    n = qp.grid.n_intervals + 1
    rng = np.random.default_rng(3)
    masks = [rng.random((n, 6)) < 0.02, rng.random((n, 6)) < 0.02]
    capacity = np.maximum(B.stage_rows(qp, masks[0]), B.stage_rows(qp, masks[1])) + 2
    built = [qp.constraint_matrix(m, capacity) for m in masks]
    assert built[0][0].sparsity() == built[1][0].sparsity()
    assert built[0][3] == built[1][3] == [int(c) for c in capacity] + [0]
    x = rng.standard_normal(qp.n_variables)
    for mask, (a, lba, uba, _) in zip(masks, built):
        a0, lba0, uba0, _ = qp.constraint_matrix(mask)
        real = np.isfinite(lba) | np.isfinite(uba)  # the capacity's spare rows: zero, both bounds infinite
        assert real.sum() == a0.shape[0]
        np.testing.assert_allclose((a @ x).full().ravel()[real], (a0 @ x).full().ravel(), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(lba[real], lba0)
        np.testing.assert_array_equal(uba[real], uba0)
        assert not np.any((a @ x).full().ravel()[~real])
    with pytest.raises(ValueError, match="capacity"):
        qp.constraint_matrix(masks[0], np.zeros(qp.n_stages, int))


def test_capacity_grows_by_powers_of_two_within_the_candidates():
    need = np.array([0, 3, 9, 0])
    first = B.grown_capacity(need, None, np.full(4, 12))
    np.testing.assert_array_equal(first, need)
    np.testing.assert_array_equal(B.grown_capacity(np.array([1, 5, 9, 0]), first, np.full(4, 12)), [1, 8, 12, 0])


def test_binding_constraints_solve_the_same_with_the_capacity_rows(problem):
    """A least nose tyre force above what the free bound leaves: the rows come in by constraint
    generation and the optimum is what the rows alone give (objective to 1e-9 relative)."""
    free = B.solve(problem["qp"]())
    least = float(np.min(B.predict(problem["qp"](), free.forces)["tyre_force_nose"]))
    lim = problem["limits"]
    qp = problem["qp"](limits=B.Limits(lim.force, lim.extension, lim.compression, least + 2000.0))
    solution = B.solve(qp)
    assert solution.solver["success"] and solution.solver["constraint_rows"] > 0
    assert solution.objective > free.objective
    assert np.max(B.constraint_values(qp, solution.forces)) <= B.ROW_TOLERANCE


def test_the_padded_exact_qp_shares_the_sampled_solver_and_keeps_its_optimum(problem):
    B.clear_solver_cache()
    sampled = problem["qp"]()
    B.solve(sampled)
    own_qp = problem["qp"]("exact")
    own = B.solve(own_qp)
    padded_qp = problem["qp"]("exact", pad_states_to=sampled.n_z)
    assert padded_qp.n_z == sampled.n_z and padded_qp.H.sparsity() == sampled.H.sparsity()
    padded = B.solve(padded_qp)
    assert padded.solver["rounds"][0]["solver_reused"]
    assert padded.objective == pytest.approx(own.objective, rel=1e-9)
    assert padded.detail["total"] == pytest.approx(own.detail["total"], rel=1e-9)
    # the padding's states have no dynamics, no input and no output: from their zero start they stay zero
    k = own_qp.n_z
    for key in ("A", "B_F", "B_r"):
        assert not np.any(padded_qp.step[key][k:])
    assert not np.any(padded_qp.step["A"][:, k:]) and not np.any(padded_qp.step["C"][:, k:])
    # a size at or below the model's leaves the QP as it is
    assert problem["qp"]("exact", pad_states_to=1).n_z == k
