"""The exact path's compiled recursion (models.exact.compiled_block): equal to the interpreted block
to within the recursion's own round-off bound, one compiled build for every parameter vector of a
System (keyed by structure, not numbers), the interpreted fallback without a C compiler, and the
batched entry (`record_outputs_batch`) against the single-case path."""
import numpy as np
import pytest

from activegear.models import compiled as C
from activegear.models import exact
from activegear.models.parameters import load_parameters
from activegear.models.runway import PaperBumps
from activegear.models.simulation import TimeGrid, input_cubics, passive_system

GRID = TimeGrid(3.0, 0.001)  # the nose bump and the right one: 3001 steps
needs_compiler = pytest.mark.skipif(C.find_compiler() is None, reason="no C compiler")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh cache folder, nothing loaded or noted before, and the compiled block rebuilt (and
    forgotten again afterwards, so no other test sees this folder's block or a fallback)."""
    monkeypatch.setenv(C.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(C, "_loaded", {})
    monkeypatch.setattr(C, "_note", [])
    monkeypatch.setattr(C, "_note_taken", [])
    exact.compiled_block.cache_clear()
    yield tmp_path / "cache"
    exact.compiled_block.cache_clear()


def case(scale=1.0):
    system, params = passive_system(), load_parameters()
    coeffs = input_cubics(GRID, PaperBumps().elevation)
    return system, coeffs, params.vector() * scale


def states(step, inputs, n, count):
    """The states x_0 … x_{count-1} of the recursion (NumPy, for the error bound's |z_k|)."""
    a, g = step[:n, :n], step[:n, n:] @ inputs[:, :count]
    x = np.zeros((n, count))
    for k in range(count - 1):
        x[:, k + 1] = a @ x[:, k] + g[:, k]
    return x


def round_off_estimate(step, inputs, n, count, ulps=4):
    """An estimate (per output row) of |y_k − ŷ_k| of one floating-point evaluation of the recursion
    (any order of its sums): `ulps` units of round-off u = 2⁻⁵³ of |M| |z_k| per step (z_k = [x_k;
    c_k]), amplified by the norm growth S = Σ_{j<count} ‖A_dʲ‖₂ of the state errors and passed to
    the outputs by ‖C_i‖₂, plus the output row's own rounding. (The passive map's S is ≈ 1.2e4 over
    3001 steps: slow modes. Measured: the compiled and the interpreted block differ by at most 2e-4
    of this estimate.)"""
    u = 2.0 ** -53
    z = np.vstack([states(step, inputs, n, count), inputs[:, :count]])
    rounding = ulps * u * (np.abs(step) @ np.abs(z))  # (n + n_y) × count
    a, growth, power = step[:n, :n], 0.0, np.eye(n)
    for _ in range(count):
        growth += np.linalg.norm(power, 2)
        power = a @ power
    state_error = growth * np.max(np.linalg.norm(rounding[:n], axis=0))
    return np.linalg.norm(step[n:, :n], axis=1) * state_error + np.max(rounding[n:], axis=1)


@needs_compiler
def test_compiled_recursion_equals_interpreted_within_round_off(cache):
    system, coeffs, p = case()
    compiled_y = exact.record_outputs(system, coeffs, p, GRID.output_dt, np.zeros(system.n_states))
    interpreted_y = exact.record_outputs(system, coeffs, p, GRID.output_dt, np.zeros(system.n_states), compile=False)
    assert exact.recursion_for(system).class_name() == "External"  # really the compiled one
    assert not exact.recursion_for(system, compile=False).class_name() == "External"
    step = exact.discrete_map(system, GRID.output_dt, p)
    inputs = exact.step_inputs(coeffs, system.n_inputs)
    estimate = round_off_estimate(step, inputs, system.n_states, coeffs.shape[1] + 1)
    difference = np.max(np.abs(compiled_y - interpreted_y), axis=1)
    assert (difference <= estimate).all(), np.max(difference / estimate)
    assert (difference <= 1e-12 * np.max(np.abs(interpreted_y), axis=1)).all()  # and of round-off size


@needs_compiler
def test_two_parameter_vectors_use_one_compiled_build(cache):
    system, coeffs, p = case()
    _, _, q = case(scale=1.05)
    before = C.counters()
    first = exact.record_outputs(system, coeffs, p, GRID.output_dt, np.zeros(system.n_states))
    block = exact.recursion_for(system)
    second = exact.record_outputs(system, coeffs, q, GRID.output_dt, np.zeros(system.n_states))
    after = C.counters()
    assert exact.recursion_for(system) is block and block.class_name() == "External"
    assert exact.compiled_block.cache_info().misses == 1  # one block built for both vectors
    assert after["compiles"] - before["compiles"] == 1 and after["hits"] == before["hits"]
    assert len(C.cache_entries(str(cache))) == 1
    assert not np.allclose(first, second)  # two different maps did run
    # a new process (here: a forgotten load) finds the entry on disk: a hit, no compile
    exact.compiled_block.cache_clear()
    C._loaded.clear()
    again = exact.record_outputs(system, coeffs, q, GRID.output_dt, np.zeros(system.n_states))
    assert C.counters()["compiles"] == after["compiles"] and C.counters()["hits"] == after["hits"] + 1
    np.testing.assert_array_equal(again, second)


def test_without_a_compiler_the_recursion_runs_interpreted(cache, monkeypatch):
    monkeypatch.setattr(C, "find_compiler", lambda: None)
    system, coeffs, p = case()
    block = exact.recursion_for(system)
    assert block is exact.recursion_for(system, compile=False)  # the interpreted MX block
    assert "no C compiler" in C.compiled_note()
    y = exact.record_outputs(system, coeffs, p, GRID.output_dt, np.zeros(system.n_states))
    np.testing.assert_array_equal(y, exact.record_outputs(system, coeffs, p, GRID.output_dt,
                                                          np.zeros(system.n_states), compile=False))


@pytest.mark.parametrize("compile", [True, False])
def test_batch_equals_the_single_case_path(compile):
    system, coeffs, p = case()
    vectors = np.vstack([p, p * 1.05, p * 0.9])
    x0s = np.zeros((3, system.n_states))
    x0s[1, 0] = 0.01  # one case starts off rest
    batch = exact.record_outputs_batch(system, coeffs, vectors, GRID.output_dt, x0s, compile=compile)
    assert batch.shape == (3, len(system.output_names), coeffs.shape[1] + 1)
    for row, x0, got in zip(vectors, x0s, batch):
        np.testing.assert_array_equal(got, exact.record_outputs(system, coeffs, row, GRID.output_dt, x0,
                                                                compile=compile))


def test_within_bounds_agrees_with_check_divergence():
    """simulate's one-comparison divergence check passes exactly the records check_divergence passes
    (non-finite anywhere, a bound exceeded, a runway-relative bound) and check_divergence then names it."""
    from activegear.models.simulation import DivergenceError, check_divergence, within_bounds
    names = passive_system().output_names
    t = np.arange(50) * 0.001
    row = {name: i for i, name in enumerate(names)}
    cases = [(None, None, True), ("pitch", 2.0, False), ("force_nose", np.inf, False),
             ("strut_rate_left", np.nan, False), ("bounce", 10.05, True), ("bounce", 10.2, False), ("strut_left", -10.05, False)]
    for name, value, ok in cases:
        y = np.zeros((len(names), t.size))
        if name is not None:
            y[row[name], 7] = value
        assert within_bounds(names, y, runway_peak=0.1) is ok, (name, value)
        if ok:
            check_divergence(t, dict(zip(names, y)), 0.1)
        else:
            with pytest.raises(DivergenceError, match=name):
                check_divergence(t, dict(zip(names, y)), 0.1)
