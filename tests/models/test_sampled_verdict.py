"""The stability verdict of a sampled linear law (models.stability.sampled_loop_eigenvalues): the
exact discrete loop x_{k+1} = (Φ − ΓK) x_k, checked against the sampled simulation itself, against
the continuous loop as Δt_c → 0, and on a gain that only sampling destabilises."""
import numpy as np
import pytest

from activegear.models.controllers.sampled import SampledStateFeedback, forced_plant_system
from activegear.models.controllers.state_feedback import (skyhook_gain, state_feedback_parameter_vector,
                                                          state_feedback_system)
from activegear.models.discretise import zero_order_hold
from activegear.models.sampled_simulation import simulate_sampled
from activegear.models.simulation import TimeGrid
from activegear.models.stability import (linearisation, linearised_eigenvalues,
                                         sampled_loop_eigenvalues, spectral_abscissa)


def _flat(t):
    return np.zeros((np.size(t), 3))


def test_discrete_map_predicts_the_sampled_simulation(fokker):
    """From a perturbed state on flat ground, the simulated displacements at the control instants
    are C·M^k x0 with M = Φ − ΓK of the linearised plant (the plant is linear: exact to the
    integrator's tolerance)."""
    system, law = forced_plant_system(), SampledStateFeedback(skyhook_gain(fokker), 0.004)
    vector = fokker.vector()
    x0 = np.zeros(12)
    x0[0], x0[1], x0[6] = 0.01, 0.002, -0.05  # bounce (m), pitch (rad), bounce rate (m/s)
    grid = TimeGrid(0.2, 0.001)
    result = simulate_sampled(system, law, _flat, vector, grid, "cvodes", x0=x0)
    zeros = (np.zeros(12), np.zeros(6), vector)
    a, b = (np.array(m) for m in linearisation(system)(*zeros))
    b = b[:, 3:]
    phi, gamma = zero_order_hold(a, b, law.control_dt)
    m = phi - gamma @ law.gain
    x, worst = x0.copy(), 0.0
    for k in range(0, 50):
        i = 4 * k
        simulated = [result[c][i] for c in ("bounce", "pitch", "roll", "wheel_nose", "wheel_left", "wheel_right")]
        worst = max(worst, float(np.max(np.abs(np.array(simulated) - x[:6]))))
        x = m @ x
    assert worst < 1e-9 * 0.01


def test_fine_sampling_converges_to_the_continuous_loop(fokker):
    """As Δt_c → 0 the continuous-equivalent eigenvalues tend to those of F = −K x (first order)."""
    gain = skyhook_gain(fokker)
    continuous = linearised_eigenvalues(state_feedback_system(), state_feedback_parameter_vector(fokker, gain))
    slow = np.sort_complex(continuous[np.abs(continuous) < 100])  # the body modes (≈ 1–10 rad/s)
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        sampled = sampled_loop_eigenvalues(forced_plant_system(), fokker.vector(), SampledStateFeedback(gain, dt))
        near = np.array([sampled[np.argmin(np.abs(sampled - e))] for e in slow])
        errors.append(float(np.max(np.abs(near - slow))))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 0.01 * np.max(np.abs(slow)) and np.all((orders > 0.8) & (orders < 1.3)), (errors, orders)


def test_a_gain_that_sampling_destabilises_is_rejected_by_the_verdict(fokker):
    """A strong body-rate feedback (30 × the sky-hook design damping), stable as a continuous law,
    is unstable when held over 5 ms: the discrete loop's abscissa turns positive — and the
    simulation indeed grows."""
    gain = 30.0 * skyhook_gain(fokker)
    continuous = linearised_eigenvalues(state_feedback_system(), state_feedback_parameter_vector(fokker, gain))
    assert spectral_abscissa(continuous)[0] < 0
    fine = sampled_loop_eigenvalues(forced_plant_system(), fokker.vector(), SampledStateFeedback(gain, 0.001))
    coarse = sampled_loop_eigenvalues(forced_plant_system(), fokker.vector(), SampledStateFeedback(gain, 0.005))
    assert spectral_abscissa(fine)[0] < 0 < spectral_abscissa(coarse)[0]
    x0 = np.zeros(12)
    x0[6] = 0.001
    grid = TimeGrid(0.2, 0.001)
    result = simulate_sampled(forced_plant_system(), SampledStateFeedback(gain, 0.005), _flat, fokker.vector(), grid,
                              "cvodes", x0=x0)
    early, late = np.abs(result["bounce"][:50]).max(), np.abs(result["bounce"][-50:]).max()
    assert late > 10 * early


def test_a_law_without_a_linear_gain_has_no_sampled_map(fokker):
    class Opaque:
        control_dt, n_outputs, preview = 0.004, 3, "none"

        def __call__(self, t, x, preview):
            return np.zeros(3)

    assert sampled_loop_eigenvalues(forced_plant_system(), fokker.vector(), Opaque()) is None
