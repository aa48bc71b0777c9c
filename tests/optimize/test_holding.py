"""What holds an optimum (optimize.holding, nlp.solve's `holding`) against independent oracles:
CasADi's multiplier convention on a two-variable quadratic solved by hand, and the quarter-car of
test_nlp_oracles with its damper bound moved inside the closed-form optimal damping, where the
bound's multiplier must be the closed-form derivative dJ/dc."""
import casadi as ca
import numpy as np
import pytest

from activegear.optimize import holding, nlp
from tests.optimize.test_nlp_oracles import QC_GRID, QC_IPOPT, QC_MASS, QC_SPRING, _qc_problem, closed_form_damping

X0 = (0.05, 0.0)  # m, m/s: released from 50 mm at rest (ζ* = 0.5)


@pytest.mark.parametrize("obj_scaling", [1e-3, 1.0, 1e3])
def test_nlpsol_multipliers_are_those_of_the_problem_as_stated(obj_scaling):
    """min 5(x−3)² + (y+1)² s.t. x + y ≤ 1.2, x ≤ 2, y ≥ −0.5, solved by hand: y = −0.5 (lower bound),
    x = 1.7 (the constraint), λ_g = 10·1.3 = 13, and ∂f/∂y + lam_y = 1 − 14 + 13 = 0 ⇒ lam_y = −14.
    nlpsol returns exactly these for every obj_scaling_factor (IPOPT's internal scaling is undone),
    negative at a lower bound, positive at an active g ≤ ubg: the convention optimize.holding uses."""
    x = ca.SX.sym("x", 2)
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": 5 * (x[0] - 3) ** 2 + (x[1] + 1) ** 2, "g": x[0] + x[1]},
                       {"ipopt": {"print_level": 0, "sb": "yes", "obj_scaling_factor": obj_scaling, "tol": 1e-12},
                        "print_time": False})
    r = solver(x0=[0, 0], lbx=[-10, -0.5], ubx=[2, 10], lbg=-np.inf, ubg=1.2)
    np.testing.assert_allclose(np.array(r["x"]).ravel(), [1.7, -0.5], atol=1e-7)
    np.testing.assert_allclose(np.array(r["lam_g"]).ravel(), [13.0], rtol=1e-6)
    np.testing.assert_allclose(np.array(r["lam_x"]).ravel(), [0.0, -14.0], atol=1e-6)


def test_active_set_converts_to_physical_units_and_classifies():
    """Hand-made numbers: a decision of scale 100 at its lower bound with lam_x = −0.3 in z has
    μ = 0.3/100 = 3e-3 per unit and ∂J/∂value = 0.3/100 (= −side·μ); a reason makes it a physical
    limit; a multiplier below the flat threshold is flat; an interior decision and a constraint short
    of its limit are not listed."""
    args = dict(names=["a", "b", "c"], units=["N/m", "", "s"], values=[100.0, 50.0, 2.0], lower=[100.0, 0.0, 0.0],
                upper=[500.0, 50.0, 10.0], scale=[100.0, 1.0, 1.0], gradient_z=[0.3, -1e-9, 0.0],
                lam_x=[-0.3, 1e-9, 0.0], constraint_names=["stroke", "stability"], g=[0.99999, -0.5],
                limits=[1.0, 0.0], lam_g=[0.2, 0.0], flat_z=1e-6)
    items = {(h.kind, h.name): h for h in holding.active_set(**args)}
    assert set(items) == {("bound", "a"), ("bound", "b"), ("constraint", "stroke")}
    a = items[("bound", "a")]
    assert (a.side, a.classification, a.unit) == ("lower", holding.LIMITING, "N/m")
    assert a.multiplier == pytest.approx(3e-3) and a.gradient == pytest.approx(3e-3)
    assert items[("bound", "b")].classification == holding.FLAT
    assert items[("constraint", "stroke")].classification == holding.HOLDING
    assert holding.bound_limited(items.values())
    marked = holding.active_set(**args, reasons={"a": {"lower": "the strut bottoms out below it"}})
    a = next(h for h in marked if h.name == "a")
    assert a.classification == holding.PHYSICAL and a.reason == "the strut bottoms out below it"
    assert not holding.bound_limited(marked)
    wrong_way = holding.active_set(**{**args, "lam_x": [0.3, 1e-9, 0.0], "gradient_z": [-0.3, -1e-9, 0.0]})
    assert next(h for h in wrong_way if h.name == "a").classification == holding.NOT_STATIONARY


def closed_form_rms_derivative(c: float, x0: float) -> float:
    """dJ/dc of J = √(Σ_{k=0..N} x_k² / (3(N+1))) (strut_travel_rms, two struts zero) at damping c,
    from the closed form of test_nlp_oracles.closed_form_damping: Σ x_k² = I(ζ)/Δ + x0²/2 + (terms
    without c, O((ωΔ)⁴) and e^{−2ζωT} apart), I(ζ) = x0²(1 + 4ζ²)/(4ζω) released at rest, so
    dJ/dc = (dI/dζ)(dζ/dc) / (Δ · 6 (N+1) J), dI/dζ = x0²(1 − 1/(4ζ²))/ω, dζ/dc = 1/(2√(km))."""
    omega, dt, n = np.sqrt(QC_SPRING / QC_MASS), QC_GRID.output_dt, QC_GRID.n_intervals + 1
    zeta = c / (2 * np.sqrt(QC_SPRING * QC_MASS))
    integral = x0 ** 2 * (1 + 4 * zeta ** 2) / (4 * zeta * omega)
    j = np.sqrt((integral / dt + x0 ** 2 / 2) / (3 * n))
    d_integral = x0 ** 2 * (1 - 1 / (4 * zeta ** 2)) / omega
    return d_integral / (2 * np.sqrt(QC_SPRING * QC_MASS)) / (dt * 6 * n * j)


# The bound's multiplier against the closed form: IPOPT's stationarity on the scaled problem is
# tol = 1e-12 (QC_IPOPT) on f·obj_scaling ≈ 1, i.e. 5e-15 in J per unit of z against a multiplier of
# 6e-4 per z; the closed form is the sampled sum to O((ωΔ)⁴) ≈ 1e-8 and RK4 at 0.125 ms to ≈ 1e-9.
# Measured: μ 3.0e-8 (upper) and 1.4e-8 (lower) relative, ∂J/∂c by AD 1.4e-9 and 1e-10. 1e-6 leaves
# room for neither to be wrong.
MULTIPLIER_RTOL = 1e-6


@pytest.mark.parametrize("side", ["upper", "lower"])
def test_a_bound_inside_the_closed_form_optimum_is_limiting_with_the_closed_form_multiplier(side):
    """The quarter-car's damper c bounded to [300, 0.6 c*] (upper side) or [1.5 c*, 3e4] (lower side),
    c* the closed-form optimum: the NLP ends on the bound, nlp.solve's `holding` lists that bound (and
    nothing else) as limiting, its multiplier μ and ∂J/∂c in N·s/m equal the closed-form derivative
    (∂J/∂c = −side·μ, side −1 lower, +1 upper) to MULTIPLIER_RTOL. Catches a multiplier left in z (off
    by the scale 1000), one scaled by IPOPT's obj_scaling_factor (≈ 205 here), a wrong sign convention,
    a gradient of another function than the objective."""
    best = closed_form_damping(*X0)
    lower, upper = (300.0, 0.6 * best) if side == "upper" else (1.5 * best, 3e4)
    problem = _qc_problem({"strut_travel_rms": 1.0}, (nlp.Decision("c", ("c",), lower, upper, 1000.0, "N·s/m"),),
                          X0, QC_IPOPT)
    assert problem.ipopt["obj_scaling_factor"] > 100  # the objective is scaled inside IPOPT
    run = nlp.solve(problem, {"c": 0.5 * (lower + upper)}, "middle")
    assert run["success"], run["status"]
    (item,) = run["holding"]
    bound = upper if side == "upper" else lower
    assert (item.kind, item.name, item.side, item.classification, item.unit) == ("bound", "c", side, "limiting",
                                                                                  "N·s/m")
    assert item.value == pytest.approx(bound, rel=1e-9) and item.limit == bound
    expected = closed_form_rms_derivative(bound, X0[0])
    sign = 1.0 if side == "upper" else -1.0
    assert np.sign(expected) == -sign  # the objective falls beyond the bound
    print(f"{side}: μ {item.multiplier:.10g}, ∂J/∂c {item.gradient:.10g}, closed form {expected:.10g}")
    assert item.gradient == pytest.approx(expected, rel=MULTIPLIER_RTOL)
    assert -sign * item.multiplier == pytest.approx(expected, rel=MULTIPLIER_RTOL)
    assert holding.bound_limited(run["holding"])


def test_an_interior_optimum_has_nothing_holding_it():
    """The same quarter-car with the bounds [300, 3e4] around c* = 3000: nothing holds the optimum."""
    problem = _qc_problem({"strut_travel_rms": 1.0}, (nlp.Decision("c", ("c",), 300.0, 3e4, 1000.0),), X0, QC_IPOPT)
    run = nlp.solve(problem, {"c": 1000.0})
    assert run["success"] and run["values"]["c"] == pytest.approx(closed_form_damping(*X0), rel=1e-4)
    assert run["holding"] == ()
    assert not holding.bound_limited(run["holding"])


def test_a_bound_the_study_names_a_physical_limit_is_classified_so():
    """The upper bound 0.6 c* given a reason: the same active bound, classified 'physical limit' with
    the reason, and the point is not bound-limited."""
    best = closed_form_damping(*X0)
    decision = nlp.Decision("c", ("c",), 300.0, 0.6 * best, 1000.0, "N·s/m", upper_reason="the damper's orifice")
    problem = _qc_problem({"strut_travel_rms": 1.0}, (decision,), X0, QC_IPOPT)
    run = nlp.solve(problem, {"c": 1000.0})
    (item,) = run["holding"]
    assert (item.classification, item.reason) == ("physical limit", "the damper's orifice")
    assert item.multiplier > 0
    assert not holding.bound_limited(run["holding"])


def test_a_constraint_at_its_limit_holds_with_the_closed_form_multiplier():
    """The quarter-car (c free in [300, 3e4]) with the stability constraint: its spectral abscissa
    is −ζω = −c/(2m) (underdamped), so a margin of 6 1/s asks c ≥ 2m·6 = 3600 N·s/m, above c* = 3000.
    KKT: ∂J/∂c + λ ∂g/∂c = 0 with ∂g/∂c = −1/(2m) ⇒ λ = 2m ∂J/∂c at c = 3600, the closed form of
    closed_form_rms_derivative. `holding` lists the constraint alone (the bound is far), as holding,
    with that multiplier to MULTIPLIER_RTOL (the Callback's central differences are exact on a linear
    abscissa). Measured: 4.4e-8 relative."""
    from tests.optimize.test_nlp_oracles import quarter_car_system

    scenario = nlp.Scenario("release", np.zeros((4, QC_GRID.n_intervals)), np.asarray(X0, float), QC_GRID)
    spec = nlp.ProblemSpec(quarter_car_system(), np.array([QC_MASS, QC_SPRING, 2000.0]),
                           (nlp.Decision("c", ("c",), 300.0, 3e4, 1000.0, "N·s/m"),), (scenario,),
                           {"strut_travel_rms": 1.0}, stability_margin=6.0, ipopt=QC_IPOPT, jit=False)
    run = nlp.solve(nlp.build(spec), {"c": 4000.0})
    assert run["success"], run["status"]
    assert run["values"]["c"] == pytest.approx(2 * QC_MASS * 6.0, rel=1e-6)
    (item,) = run["holding"]
    assert (item.kind, item.name, item.side, item.classification, item.unit) == ("constraint", "stability", "upper",
                                                                                  "holding", "1/s")
    assert item.limit == -6.0 and item.gradient is None
    expected = 2 * QC_MASS * closed_form_rms_derivative(2 * QC_MASS * 6.0, X0[0])
    print(f"stability: λ {item.multiplier:.10g}, closed form {expected:.10g}")
    assert item.multiplier == pytest.approx(expected, rel=MULTIPLIER_RTOL)
    assert not holding.bound_limited(run["holding"])
