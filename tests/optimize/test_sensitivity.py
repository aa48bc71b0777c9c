"""optimize.sensitivity: the reverse-mode AD sensitivities against central finite differences of the
same Function on the paper bump case (issue 13: 1e-5 relative), the runway speed and the wheelbase
through the input against finite differences of re-evaluations on the same bumps placed in space,
the batched map against single calls, and SALib's Sobol path on the Ishigami function (known
analytically)."""
from __future__ import annotations

import numpy as np
import pytest

from activegear.models.parameters import SYMBOL_NAMES
from activegear.models.runway import GearTrack, PaperBumps, PhysicalBumps, PlacedBump
from activegear.models.simulation import TimeGrid, input_cubics, passive_system
from activegear.optimize import sensitivity as S

METRICS = ["a_w_z", "a_w_pitch", "vdv_z", "strut_travel_rms"]
GRID = TimeGrid(10.0, 0.001)
# Elasticities of parameters that cannot move a metric by symmetry (Ixx on the bounce and pitch of
# a gear with d = e) are round-off: ~1e-19 by AD, ~1e-13 by differences; below this both are zero.
STRUCTURAL_ZERO = 1e-10


@pytest.fixture(scope="module")
def problem(fokker):
    return S.build(passive_system(), fokker.vector(), {n: (n,) for n in SYMBOL_NAMES}, GRID, METRICS)


def paper_inputs():
    return input_cubics(GRID, PaperBumps().elevation), np.zeros(3)


@pytest.mark.slow
def test_ad_agrees_with_central_differences_on_the_bump_case(problem):
    """Every Table 1 parameter, four metrics, 10-s paper bump case: |∂m/∂p (AD) − FD| ≤ 1e-5·|AD|.
    FD: central differences at relative steps h = 1e-3 and h/2, Richardson-extrapolated (O(h⁴));
    measured, plain central differences at h = 1e-4 already agree to 1e-7 (round-off ~1e-16/h of the
    metric is 1e-12 here), at 1e-3 to 9e-6 (truncation), the extrapolation to 1.1e-7."""
    c, g0 = paper_inputs()
    q = problem.nominal()
    m, dq, _, _ = problem.gradient(q, c, g0)
    columns = []
    for h in (1e-3, 5e-4):
        steps = h * np.abs(q)
        Q = np.hstack([q[:, None] + np.diag(steps), q[:, None] - np.diag(steps)])
        Y = problem.batch(Q, c, g0)
        n = len(q)
        columns.append((Y[:, :n] - Y[:, n:]) / (2 * steps[None, :]))
    fd = (4 * columns[1] - columns[0]) / 3
    assert np.allclose(m, problem.values(q, c, g0), rtol=0, atol=0)
    e_ad = S.elasticities(q, m, dq)
    e_fd = S.elasticities(q, m, fd)
    zero = np.abs(e_ad) < STRUCTURAL_ZERO
    assert zero.sum() <= 3 and np.all(np.abs(e_fd[zero]) < STRUCTURAL_ZERO)  # Ixx on a_w_z, a_w_pitch, vdv_z
    relative = np.abs(fd - dq)[~zero] / np.abs(dq)[~zero]
    assert relative.max() < 1e-5, relative.max()


def physical_bumps(speed: float, wheelbase: float) -> PhysicalBumps:
    """The paper's three bumps placed in space (studies/sensitivity_nominal.yaml): at 55.5 m/s and
    a + b = 9.7 m, the paper_bumps input."""
    return PhysicalBumps((PlacedBump(11.1, 44.4, 0.04, "centre"), PlacedBump(134.6, 44.4, 0.06, "right"),
                          PlacedBump(267.8, 44.4, 0.10, "left")), GearTrack(speed, wheelbase))


def test_physical_bumps_are_the_paper_bumps_at_its_speed(fokker):
    wheelbase = fokker.values["a"] + fokker.values["b"]
    assert np.abs(input_cubics(GRID, physical_bumps(55.5, wheelbase).elevation) - paper_inputs()[0]).max() < 1e-14


@pytest.mark.slow
def test_speed_and_wheelbase_through_the_input_agree_with_re_evaluations(problem, fokker):
    """∂m/∂V and the total ∂m/∂a (plant and the mains' bump timing) by AD × the input's exact
    derivative, against central differences of re-evaluations with the runway rebuilt. The
    re-evaluation's difference converges only as O(h) here (measured on a_w_z: 3.3e-6 relative off
    at h = 1e-5·V, 3.3e-7 at 1e-6, 2.4e-9 at 1e-7; the bumps' ends are C¹: each sample that a bump's
    end crosses within ±h adds its own O(h) error), so h = 1e-7 relative: round-off 1e-16/1e-7 of
    the metric, 1e-9 relative, is far below."""
    V, a, b = 55.5, fokker.values["a"], fokker.values["b"]
    runway = physical_bumps(V, a + b)
    c, g0 = input_cubics(GRID, runway.elevation), np.zeros(3)
    index = problem.names.index("a")
    wheelbase = S.wheelbase_input(GRID, runway.elevation_rate, V)
    out = S.local(problem, c, g0, {"speed": (V, S.speed_input(GRID, runway.elevation_rate, V), None),
                                   "a (wheelbase)": (None, wheelbase, index)})
    q = problem.nominal()
    h = 1e-7 * V
    plus = problem.values(q, input_cubics(GRID, physical_bumps(V + h, a + b).elevation), g0)
    minus = problem.values(q, input_cubics(GRID, physical_bumps(V - h, a + b).elevation), g0)
    fd_speed = (plus - minus) / (2 * h)
    speed = out["gradient"][:, out["names"].index("speed")]
    assert np.all(np.abs(fd_speed / speed - 1) < 1e-5), fd_speed / speed - 1
    h = 1e-7 * a
    qp, qm = q.copy(), q.copy()
    qp[index] += h
    qm[index] -= h
    plus = problem.values(qp, input_cubics(GRID, physical_bumps(V, a + h + b).elevation), g0)
    minus = problem.values(qm, input_cubics(GRID, physical_bumps(V, a - h + b).elevation), g0)
    fd_a = (plus - minus) / (2 * h)
    assert np.all(np.abs(fd_a / out["gradient"][:, index] - 1) < 1e-5), fd_a / out["gradient"][:, index] - 1
    assert out["how"][index] == "AD (plant and input)"


@pytest.mark.slow
def test_batched_map_equals_single_calls(problem):
    """The threaded map over 5 cases gives each single call's numbers (a short last batch, padded, is
    exercised by the finite-difference test: 88 cases in batches of 32)."""
    c, g0 = paper_inputs()
    rng = np.random.default_rng(3)
    Q = problem.nominal()[:, None] * rng.uniform(0.9, 1.1, (len(problem.names), 5))
    Y = problem.batch(Q, c, g0)
    for j in range(5):
        assert np.array_equal(Y[:, j], problem.values(Q[:, j], c, g0))


def ishigami(X, a=7.0, b=0.1):
    return np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])


def test_sobol_indices_of_ishigami_within_their_confidence_intervals():
    """The kind's SALib path (global_sample, global_indices) on Ishigami (a = 7, b = 0.1, x_i
    uniform on [−π, π]): S1 = 0.3139, 0.4424, 0 and ST = 0.5576, 0.4424, 0.2437 (closed form) each
    within its 95 % interval, and the intervals narrow (< 0.05) at N = 4096."""
    a, b = 7.0, 0.1
    v = a ** 2 / 8 + b * np.pi ** 4 / 5 + b ** 2 * np.pi ** 8 / 18 + 0.5
    v1 = 0.5 * (1 + b * np.pi ** 4 / 5) ** 2
    v2 = a ** 2 / 8
    v13 = b ** 2 * np.pi ** 8 * (1 / 18 - 1 / 50)
    s1 = np.array([v1, v2, 0.0]) / v
    st = np.array([v1 + v13, v2, v13]) / v
    assert np.allclose(s1, [0.3139, 0.4424, 0.0], atol=1e-4) and np.allclose(st, [0.5576, 0.4424, 0.2437], atol=1e-4)
    problem = S.salib_problem(["x1", "x2", "x3"], [[-np.pi, np.pi]] * 3)
    X = S.global_sample("sobol", problem, 4096, seed=1)
    assert X.shape == (4096 * 5, 3)
    indices = S.global_indices("sobol", problem, X, ishigami(X, a, b), 0.95, seed=1)
    for j, name in enumerate(problem["names"]):
        i = indices[name]
        assert abs(i["S1"] - s1[j]) <= i["S1_conf"], (name, i, s1[j])
        assert abs(i["ST"] - st[j]) <= i["ST_conf"], (name, i, st[j])
        assert i["S1_conf"] < 0.05 and i["ST_conf"] < 0.05


def test_morris_ranks_ishigami_inputs():
    """Morris screening through the same path: x1 and x2 matter, and x3 acts only through its
    interaction with x1 (μ* of x3 well above 0, its σ ≥ μ*: an effect that changes sign with x1)."""
    problem = S.salib_problem(["x1", "x2", "x3"], [[-np.pi, np.pi]] * 3)
    X = S.global_sample("morris", problem, 200, seed=1, levels=4)
    indices = S.global_indices("morris", problem, X, ishigami(X), 0.95, seed=1, levels=4)
    assert all(indices[n]["mu_star"] > 1.0 for n in problem["names"])
    assert indices["x3"]["sigma"] >= indices["x3"]["mu_star"]
    assert abs(indices["x3"]["mu"]) < indices["x3"]["mu_star_conf"] + 0.5 * indices["x3"]["mu_star"]


def test_elasticity_of_a_zero_metric_is_nan():
    e = S.elasticities([2.0, 3.0], [0.0, 1.0], [[1.0, 1.0], [1.0, 2.0]])
    assert np.isnan(e[0]).all() and np.allclose(e[1], [2.0, 6.0])


@pytest.mark.slow
def test_start_on_uneven_ground_matches_the_simulator_and_differentiates_through_it(problem, fokker):
    """Ground not at zero at t = 0 (tilted: +20, −10, +15 mm under nose, left, right, then the
    paper's bumps): F's metrics equal models.simulation.simulate's on the same fixed path from
    models.plant.ground_equilibrium_state, and the geometry's derivatives (which move that
    equilibrium through T) agree with central differences (Richardson, as above)."""
    from activegear.models.plant import ground_equilibrium_state
    from activegear.models.simulation import simulate
    from activegear.optimize.objectives import metric_values

    tilt = np.array([0.02, -0.01, 0.015])

    def signal(t):
        return PaperBumps().elevation(t) + tilt[None, :]

    c = input_cubics(GRID, signal)
    system = passive_system()
    x0 = ground_equilibrium_state(fokker.vector(), tilt, system)
    result = simulate(system, signal, fokker.vector(), GRID, "fixed", x0=x0)
    own = metric_values(result.columns, GRID.output_dt, METRICS)
    q = problem.nominal()
    m, dq, _, _ = problem.gradient(q, c, tilt)
    assert np.allclose(m, [own[n] for n in METRICS], rtol=1e-10, atol=0)
    for name in ("a", "b", "d"):
        j = problem.names.index(name)
        estimates = []
        for h in (1e-3, 5e-4):
            step = h * q[j]
            Q = np.repeat(q[:, None], 2, axis=1)
            Q[j, 0] += step
            Q[j, 1] -= step
            Y = problem.batch(Q, c, tilt)
            estimates.append((Y[:, 0] - Y[:, 1]) / (2 * step))
        fd = (4 * estimates[1] - estimates[0]) / 3
        assert np.all(np.abs(fd / dq[:, j] - 1) < 1e-5), (name, fd / dq[:, j] - 1)
