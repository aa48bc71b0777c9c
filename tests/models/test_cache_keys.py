"""Caches of built Functions are keyed by structure, never by a name or by the numbers' zeros
(issue 19): the exact path's block by the structural pattern of the step matrix (the symbolic
sparsity), so a sweep over any parameter builds one block; a System by its graph
(`System.structure_key`), so two Systems that share a name but not a graph never share an entry and
one System built anew hits the first one's entries."""
import casadi as ca
import numpy as np

from activegear.models import exact, simulation
from activegear.models.runway import PaperBumps
from activegear.models.simulation import System, TimeGrid, passive_system, simulate

GRID = TimeGrid(1.0, 0.001)


def test_seven_stiffness_values_through_the_exact_path_build_one_block(fokker):
    """The numeric zeros of the step matrix move with ks (round-off decides some); its structure does not."""
    system, runway = passive_system(), PaperBumps()
    base = fokker.vector()
    index = system.parameter_index("ks2")
    simulate(system, runway.elevation, base, GRID, "exact")  # the block for this structure, once
    before = simulation._builds()
    peaks = []
    for ks in np.linspace(3.0e5, 6.0e5, 7):
        p = base.copy()
        p[index] = p[system.parameter_index("ks3")] = ks
        result = simulate(system, runway.elevation, p, GRID, "exact")
        peaks.append(np.max(np.abs(result["bounce_acc"])))
    assert simulation._builds() == before
    assert len(set(np.round(peaks, 12))) == 7  # seven different cases, not one case seven times


def test_the_structural_pattern_covers_every_nonzero_of_the_map(fokker):
    """Every nonzero of a step matrix lies inside the structural pattern (else the block would drop it)."""
    system = passive_system()
    shape = (system.n_states + len(system.output_names), system.n_states + 4 * system.n_inputs + 1)
    bits = np.unpackbits(np.frombuffer(exact.structural_pattern(system), dtype=np.uint8), count=shape[0] * shape[1])
    pattern = bits.reshape(shape, order="F").astype(bool)
    for ks in (3.0e5, 4.08e5, 6.0e5):
        p = system.parameter_vector(fokker.vector(), ks2=ks, ks3=ks)
        step = exact.discrete_map(system, 0.001, p)
        assert not np.any((step != 0) & ~pattern)
    assert pattern.sum() < pattern.size  # sparse: the outputs' rows are


def _toy(name: str, stiffness: float) -> System:
    """A one-mass oscillator ẍ = −k x + w whose k is a number in the graph (not a parameter)."""
    x, w, w_rate, p = ca.SX.sym("x", 2), ca.SX.sym("w"), ca.SX.sym("w_rate"), ca.SX.sym("p", 1)
    ode = ca.Function("toy_ode", [x, w, w_rate, p], [ca.vertcat(x[1], -stiffness * x[0] + w)])
    out = ca.Function("toy_out", [x, w, w_rate, p], [x[0]])
    return System(name, ode, out, 2, 1, 1, ("w",), ("x",), ("unused",))


def test_two_systems_that_share_a_name_never_share_a_cache_entry():
    soft, stiff = _toy("toy", 1.0), _toy("toy", 100.0)
    assert soft != stiff and soft.structure_key != stiff.structure_key
    grid = TimeGrid(3.0, 0.01)
    step = lambda t: np.ones((len(t), 1))  # noqa: E731
    x_soft = simulate(soft, step, np.zeros(1), grid, "exact")["x"]
    x_stiff = simulate(stiff, step, np.zeros(1), grid, "exact")["x"]
    t = grid.times
    # closed forms of a unit step from rest: x = (1 − cos ωt)/ω²; the exact path's error is round-off
    assert np.max(np.abs(x_soft - (1 - np.cos(t)))) < 1e-9
    assert np.max(np.abs(x_stiff - (1 - np.cos(10 * t)) / 100)) < 1e-11


def test_a_system_built_anew_shares_the_first_ones_entries(fokker):
    first = passive_system()
    passive_system.cache_clear()
    try:
        again = passive_system()
        assert again is not first and again == first and hash(again) == hash(first)
        simulate(first, PaperBumps().elevation, fokker.vector(), GRID, "exact")
        before = simulation._builds() + exact.map_builds()
        simulate(again, PaperBumps().elevation, fokker.vector(), GRID, "exact")
        assert simulation._builds() + exact.map_builds() == before
    finally:
        passive_system.cache_clear()
