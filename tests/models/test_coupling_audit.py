"""The paper coupling's net external force and the open-loop force replay (models.coupling_audit)."""
import numpy as np
import pytest

from activegear.models import coupling_audit as CA
from activegear.models.actuator import ActuatorSettings, default_servo_gain
from activegear.models.controllers import PidGains, pid_parameter_vector, pid_system
from activegear.models.runway import PaperBumps, TimedBump
from activegear.models.simulation import TimeGrid, passive_system, simulate

GRID = TimeGrid(3.0, 0.001)  # fixed path without JIT: compiling would cost more than these short runs


@pytest.fixture(scope="module")
def forces():
    rng = np.random.default_rng(3)
    return rng.normal(scale=2e4, size=(500, 3))


def test_consistent_coupling_puts_no_net_force_on_the_aircraft(fokker, forces):
    """B_a = [Tᵀ; −I]: bounce row ΣF, wheel rows −F each — zero to round-off."""
    net = CA.net_external_force(forces, fokker, "consistent")
    assert np.max(np.abs(net)) <= 1e-11 * np.max(np.abs(forces))


def test_paper_coupling_net_force_is_the_sum_of_the_main_gear_forces(fokker, forces):
    """B_a = [−I; I]: bounce row −F_nose, wheel rows +F: the translational rows sum to F_left + F_right."""
    net = CA.net_external_force(forces, fokker, "paper")
    np.testing.assert_allclose(net, forces[:, 1] + forces[:, 2], rtol=1e-12, atol=1e-9)
    summary = CA.net_force_summary(forces, fokker, "paper")
    v = fokker.values
    assert summary["weight_N"] == pytest.approx((v["M"] + v["m1"] + v["m2"] + v["m3"]) * 9.81)
    assert summary["peak_over_weight"] == pytest.approx(np.max(np.abs(forces[:, 1] + forces[:, 2])) / summary["weight_N"])


def _right_bump():
    return PaperBumps(bumps=(TimedBump("right", 0.06, 0.2, 0.8),))


def _closed_loop(fokker, coupling, sign):
    gain = default_servo_gain(fokker.static_state()["strut_load"], np.ones(3), 0.25) * 8
    settings = ActuatorSettings(servo_gain=tuple(gain), valve_limit=(1.0,) * 3, force_limit=(np.inf,) * 3,
                                valve_lag=0.004, valve_sign=sign, coupling=coupling)
    vector = pid_parameter_vector(fokker, PidGains.preset("zn_paper"), settings)
    runway = _right_bump()
    system = pid_system(coupling, True)
    signal = lambda t: np.hstack([runway.elevation(t), np.zeros((np.size(t), 3))])  # noqa: E731
    return runway, simulate(system, signal, vector, GRID, "fixed", jit=False)


@pytest.mark.parametrize("coupling,sign", [("paper", -1), ("consistent", 1)])
def test_replaying_a_closed_loops_forces_reproduces_it(fokker, coupling, sign):
    """The forces of a closed loop, replayed open loop under the same coupling, give the same
    response (linear interpolation between 1-ms samples: within 1e-3 of the peak)."""
    runway, closed = _closed_loop(fokker, coupling, sign)
    forces = closed.gear("force")
    assert np.max(np.abs(forces)) > 1e3
    replayed = CA.replay(runway, forces, closed.t, fokker, GRID, coupling, jit=False)
    for column in ("bounce_acc", "bounce", "strut_right"):
        scale = np.max(np.abs(closed[column]))
        assert np.max(np.abs(replayed[column] - closed[column])) <= 1e-3 * scale, column


def test_replay_with_no_force_is_the_passive_aircraft(fokker):
    runway = _right_bump()
    passive = simulate(passive_system("consistent"), runway.elevation, fokker.vector(), GRID, "fixed", jit=False)
    t = passive.t
    replayed = CA.replay(runway, np.zeros((t.size, 3)), t, fokker, GRID, "consistent", jit=False)
    np.testing.assert_allclose(replayed["bounce_acc"], passive["bounce_acc"], rtol=0, atol=1e-12)


def test_the_missing_reaction_changes_the_answer(fokker):
    """The same force histories with and without their reaction are different aircraft responses:
    under `paper` the forces act on the aircraft from outside."""
    runway, closed = _closed_loop(fokker, "paper", -1)
    forces = closed.gear("force")
    physical = CA.replay(runway, forces, closed.t, fokker, GRID, "consistent", jit=False)
    assert np.max(np.abs(physical["bounce_acc"] - closed["bounce_acc"])) > 0.05 * np.max(np.abs(closed["bounce_acc"]))


def _random_closed_loop(fokker):
    """The paper-coupling PID (valve sign −1, G × 8) on the paper's class-E runway at 5 m/s, seed 1,
    from static equilibrium on the profile: it starts 0.1 m off zero, so the bounce has a mean."""
    from activegear.models.plant import ground_equilibrium_state
    from activegear.models.runway import GearTrack
    from activegear.models.runway_random import ShapingFilterRunway

    runway = ShapingFilterRunway(sigma=0.032, track=GearTrack(5.0, fokker["a"] + fokker["b"]), seed=1,
                                 duration=GRID.duration, mapping="same")
    gain = default_servo_gain(fokker.static_state()["strut_load"], np.ones(3), 0.25) * 8
    settings = ActuatorSettings(servo_gain=tuple(gain), valve_limit=(1.0,) * 3, force_limit=(np.inf,) * 3,
                                valve_lag=0.004, valve_sign=-1, coupling="paper")
    vector = pid_parameter_vector(fokker, PidGains.preset("zn_paper"), settings)
    system = pid_system("paper", True)
    x0 = np.zeros(system.n_states)
    x0[:12] = ground_equilibrium_state(fokker.vector(), runway.elevation(np.zeros(1))[0])
    signal = lambda t: np.hstack([runway.elevation(t), np.zeros((np.size(t), 3))])  # noqa: E731
    return runway, x0, simulate(system, signal, vector, GRID, "fixed", x0=x0, jit=False)


def _about_mean(values):
    return float(np.sqrt(np.mean((values - np.mean(values)) ** 2)))


def test_replay_on_the_random_runway_reproduces_the_closed_loop(fokker):
    """The issue's "+31.9 % against −3.1 %": on a random runway the bounce has a mean (the profile
    under the wheels at t = 0), and the sweep scores the bounce RMS about it. Replayed from the same
    initial state, the forces reproduce the closed loop's RMS about the mean within the replay's own
    interpolation error estimate (replay_agreement); the plain RMS is another quantity, off by far more."""
    runway, x0, closed = _random_closed_loop(fokker)
    assert abs(np.mean(closed["bounce"])) > 0.5 * _about_mean(closed["bounce"])  # a mean that matters
    forces = closed.gear("force")
    assert np.max(np.abs(forces)) > 1e3
    keep = CA.halved_samples(closed.t.size)
    replays = [CA.replay(runway, forces[k], closed.t[k], fokker, GRID, "paper", jit=False, x0=x0[:12])
               for k in (slice(None), keep)]
    as_score = lambda r: {"score": 100 * np.sqrt(np.mean(r["bounce_acc"] ** 2)),  # noqa: E731
                          "displacement_score": 100 * _about_mean(r["bounce"])}
    check = CA.replay_agreement(as_score(closed), *map(as_score, replays))
    assert check["reproduces"], check
    plain = 100 * float(np.sqrt(np.mean(replays[0]["bounce"] ** 2)))
    assert abs(plain - as_score(closed)["displacement_score"]) > 100 * check["scores"]["displacement_score"]["tolerance"]


def test_halved_samples_keep_both_ends():
    assert CA.halved_samples(5).tolist() == [0, 2, 4]
    assert CA.halved_samples(6).tolist() == [0, 2, 4, 5]
    assert CA.halved_samples(1).tolist() == [0]


def test_replay_agreement_from_the_numbers():
    """Within |s(2h) − s(h)| of the closed loop: reproduces; beyond it, or a score missing: does not."""
    closed = {"score": -3.1, "displacement_score": -20.0}
    good = CA.replay_agreement(closed, {"score": -3.1004, "displacement_score": -20.0},
                               {"score": -3.1016, "displacement_score": -20.0})
    assert good["reproduces"] and good["scores"]["score"]["tolerance"] == pytest.approx(0.0012)
    assert good["scores"]["score"]["error_estimate"] == pytest.approx(0.0004)
    assert good["scores"]["displacement_score"]["tolerance"] == CA.REPLAY_FLOOR_PCT_POINTS
    bad = CA.replay_agreement({"score": -3.1, "displacement_score": -3.1}, {"score": -3.1, "displacement_score": 31.9},
                              {"score": -3.1, "displacement_score": 31.8})
    assert not bad["reproduces"] and not bad["scores"]["displacement_score"]["within"]
    assert bad["scores"]["score"]["within"]
    missing = CA.replay_agreement({"score": None}, {"score": 1.0}, {"score": 1.0})
    assert not missing["reproduces"]
