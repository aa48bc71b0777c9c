"""activegear.linearise and the loop margins (models.margins, computed by the kinds into metrics.json
`loop_margins`, rendered by activegear.report_margins): a control.StateSpace with names (or a
StateSpaceRecord without python-control), one-line errors naming what is allowed, the margins against
python-control's stability_margins of the open loop assembled independently in
tests/models/test_linearise.py, the kinds' entry equal to loop_margins of activegear.linearise on the
same study (the same computation: exact equality), and (slow) a simulate and a compare run's
metrics.json and reports, the verdict's eigenvalues of a run and the main job's Bode plots.

Margin tolerances (test_margins_are_python_controls_on_the_independent_loop): the two responses on
the grid differ by at most δ (the first-order bound of tests/models/test_linearise.response_bound);
the interpolating spline through them by at most Λ·δ, Λ ≤ 2 (a cubic spline's Lebesgue constant on a
quasi-uniform grid); then the crossover moves by ≤ Λδ/|d|L|/dω| (+ brentq's 2e-12 rad/s), the phase
margin by ≤ (Λδ/|L| + |dφ/dω|·δω) rad and min|1 + L| by ≤ Λδ; all × 10.
"""
import sys

import numpy as np
import pytest

import activegear
from activegear.models.linearise import loop_model
from activegear.models.parameters import load_parameters
from activegear.state_space import StateSpaceRecord
from tests.models.test_linearise import independent_open_loop, pid_loop, response_bound, rounding_bounds

control = pytest.importorskip("control")

COMPARE = {"name": "linearise_compare", "kind": "compare", "aircraft": {"preset": "fokker_paper"},
           "cases": [{"name": "passive", "gear": {"type": "passive"}},
                     {"name": "pid_zn", "gear": {"type": "pid", "gains": "zn_paper"}},
                     {"name": "sky", "gear": {"type": "skyhook", "c_sky": {"nose": 7.6e4, "main": 8.4e4}}}],
           "runway": {"type": "paper_bumps", "speed": 55.5},
           "simulation": {"duration": 6.0, "output_dt": 0.001}}


@pytest.fixture(scope="module")
def study():
    return activegear.load(COMPARE)


def test_plant_is_a_named_state_space(study):
    import activegear.state_space as module  # importing the module leaves the public name the function

    assert activegear.linearise is module.linearise
    ss = activegear.linearise(study, case="passive", inputs=["force_left", "ug_left"], outputs=["bounce_acc", "strut_left"])
    assert isinstance(ss, control.StateSpace)
    assert ss.input_labels == ["force_left", "ug_left"] and ss.output_labels == ["bounce_acc", "strut_left"]
    assert ss.state_labels[:3] == ["bounce", "pitch", "roll"] and ss.nstates == 12
    record = activegear.linearise(study, case="passive", as_record=True)
    np.testing.assert_array_equal(record.to_statespace().A, ss.A)
    assert record.input_units[:3] == ("N", "N", "N") and record.output_units[3] == "m/s²"


def test_open_loop_has_the_broken_gears_names(study):
    ss = activegear.linearise(study, case="pid_zn", loop="open", gear="nose", valve_amplitude=0.5)
    assert ss.input_labels[0] == "force_in_nose" and ss.output_labels[0] == "loop_return_nose"
    assert ss.nstates == 21 and "valve_nose" in ss.state_labels


def test_without_python_control_a_record_whose_to_statespace_says_how_to_install(study, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # `import control` raises ImportError
    record = activegear.linearise(study, case="sky", loop="closed")
    assert isinstance(record, StateSpaceRecord) and record.A.shape == (15, 15)
    assert record.state_names[12:] == ("force_nose", "force_left", "force_right")  # the lag states, by their outputs
    with pytest.raises(ImportError, match=r"activegear\[control\]"):
        record.to_statespace()


@pytest.mark.parametrize("kwargs, key, allowed", [
    ({}, "case", "passive, pid_zn, sky"),
    ({"case": "lqr"}, "case", "passive, pid_zn, sky"),
    ({"case": "pid_zn", "loop": "half"}, "loop", "plant, closed, open"),
    ({"case": "pid_zn", "loop": "open"}, "gear", "nose, left, right"),
    ({"case": "pid_zn", "loop": "open", "gear": "tail"}, "gear", "nose, left, right"),
    ({"case": "pid_zn", "loop": "closed", "gear": "nose"}, "gear", "None"),
    ({"case": "passive", "loop": "open", "gear": "nose"}, "loop", "plant, closed"),
    ({"case": "pid_zn", "inputs": ["ug_tail"]}, "inputs", "force_nose"),
    ({"case": "pid_zn", "loop": "closed", "outputs": ["lift"]}, "outputs", "valve_nose"),
    ({"case": "pid_zn", "loop": "closed", "valve_amplitude": 0.0}, "valve_amplitude", "positive"),
    ({"case": "sky", "loop": "closed", "valve_amplitude": 0.5}, "valve_amplitude", "None"),
    ({"case": "pid_zn", "valve_amplitude": 0.5}, "valve_amplitude", "None"),
])
def test_bad_arguments_are_one_line_naming_what_is_allowed(study, kwargs, key, allowed):
    with pytest.raises(activegear.StudyError) as info:
        activegear.linearise(study, **kwargs)
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"linearise: {key}: ") and allowed in text, text


def test_a_study_must_come_from_load():
    with pytest.raises(activegear.StudyError, match=r"^linearise: study: .*activegear.load"):
        activegear.linearise("studies/paper_bump_passive.yaml")


def test_sampled_laws_only_as_their_plant():
    lqr = activegear.load({**COMPARE, "cases": [{"name": "lqr", "gear": {"type": "lqr"}}]})
    assert activegear.linearise(lqr, as_record=True).A.shape == (12, 12)
    with pytest.raises(activegear.StudyError, match=r"^linearise: loop: case 'lqr' is a sampled law .*allowed: plant\)$"):
        activegear.linearise(lqr, loop="closed")


def test_margins_are_python_controls_on_the_independent_loop():
    from activegear.models.margins import MARGIN_OMEGA, loop_margins

    params, settings, built = pid_loop()
    amplitude = np.array([0.05, 0.85, 0.6])
    model = loop_model(built.system, built.parameters, loop="open", gear="left", valve_amplitude=amplitude)
    ours = loop_margins(model)
    a, b, c, d = independent_open_loop(params, settings, _gains(), amplitude, "left")
    reference = control.stability_margins(control.FRD(control.ss(a, b, c, d), MARGIN_OMEGA, smooth=True))
    gm, pm, sm, wpc, wgc, wms = map(float, reference)
    assert np.isinf(gm) and np.isinf(ours["gain_margin"]) and np.isnan(wpc) and np.isnan(ours["phase_crossover_rad_s"])
    assert np.isfinite(pm) and 1.0 < wgc < 100.0  # the loop has a gain crossover to compare (≈ 4.7 rad/s)
    # the error estimate (module docstring) at the crossover
    delta = float(response_bound(a, b, c, *rounding_bounds(params, a, b, c), [wgc])[0])
    h = 1e-6 * wgc
    resp = lambda w: complex(model.select(["force_in_left"], ["loop_return_left"]).frequency_response([w])[0, 0, 0])
    slope = abs(abs(resp(wgc + h)) - abs(resp(wgc - h))) / (2 * h)
    phase_slope = abs(np.angle(resp(wgc + h) / resp(wgc - h))) / (2 * h)
    d_w = 2 * delta / slope + 2e-12
    d_pm = np.degrees(2 * delta / abs(resp(wgc)) + phase_slope * d_w)
    assert abs(ours["gain_crossover_rad_s"] - wgc) <= 10 * d_w
    assert abs(ours["phase_margin_deg"] - pm) <= 10 * d_pm
    # minimize_scalar stops within √ε relative in ω of the minimum: its value moves by O(ε), below 1e-9 of it
    assert abs(ours["stability_margin"] - sm) <= 10 * 2 * delta + 1e-9 * sm
    assert ours["open_loop_unstable_poles"] == 0


def _gains():
    from activegear.models.controllers import PidGains

    return PidGains.preset("zn_paper")


@pytest.mark.slow
def test_closed_loop_eigenvalues_are_the_verdicts_of_a_run():
    """The verdict of a simulated PID case (metrics.json `stability`): its eigenvalues at equilibrium
    and of the describing-function loop at the record's valve peak, against linearise's closed loop,
    within each eigenvalue's κ_i·(‖A − A_verdict‖ + 2nε‖A‖) × 10 (A_verdict: the verdict's own
    Jacobian, models.stability.linearisation, at its point)."""
    from activegear.models.controllers import describing_function_twin
    from activegear.models.stability import linearisation
    from tests.models.test_linearise import assert_same_spectrum

    data = {"name": "pid_verdict", "kind": "simulate", "aircraft": {"preset": "fokker_paper"},
            "gear": {"type": "pid", "gains": "zn_paper"}, "runway": {"type": "paper_bumps", "speed": 55.5},
            "simulation": {"duration": 6.0, "output_dt": 0.001}}
    study = activegear.load(data)
    gear = study.built["gear"]
    verdict = activegear.run(study).metrics["stability"]
    peaks = [d for d in verdict["describing_function"] if d["at"] == "record peak"]
    assert len(peaks) == 1
    for entry, amplitude in ((verdict["linearised"], None),
                             (peaks[0], np.array([peaks[0]["amplitude"][g] for g in ("nose", "left", "right")]))):
        record = activegear.linearise(study, loop="closed", valve_amplitude=amplitude, as_record=True)
        system, vector = ((gear.system, gear.parameters) if amplitude is None
                          else describing_function_twin(gear.system, gear.parameters, amplitude))
        a_verdict = np.array(linearisation(system)(np.zeros(system.n_states), np.zeros(system.n_inputs), vector)[0])
        stored = np.array([complex(*e) for e in entry["eigenvalues"]])
        assert_same_spectrum(record.A, a_verdict, stored)


@pytest.mark.slow
def test_main_jobs_report_has_margins_and_a_bode_plot_per_active_gear(tmp_path):
    """studies/paper_reproduction.yaml through the API, shortened (6 s, one seed, no sweep, no bound):
    the compare report writer of the main job shows the margins and a Bode plot per active gear."""
    import yaml


    path = "studies/paper_reproduction.yaml"
    with open(path) as handle:
        data = yaml.safe_load(handle)
    data["simulation"]["duration"] = 6.0
    data["scenarios"][1]["variability"] = {"seeds": 1}
    data["servo_gain_sweep"]["enabled"] = False
    data["optimal_control"] = {"enabled": False}
    result = activegear.run(activegear.load(data, base_dir="studies"))
    out = result.save(tmp_path / "run")
    report = (out / "report.md").read_text()
    assert report.count("### Loop margins at each gear's actuator") == 2  # one per scenario
    for folder, metrics in result.metrics["cases"].items():  # computed by the kind, stored per case
        assert ("loop_margins" in metrics) == (metrics["gear"]["type"] != "passive"), folder
    for scenario in ("bump", "random"):  # one figure per active case: a curve per gear
        assert (out / "figures" / f"{scenario}_pid_zn_bode.png").stat().st_size > 1000
        assert f"figures/{scenario}_pid_zn_bode.png" in report
        for g in ("nose", "left", "right"):
            assert f"| pid_zn | {g} | describing function at A = " in report
    assert "describing function at A = " in report
    from tests.markdown_tables import check_report, gfm_tables

    check_report(report)  # every table well formed, the margins' among them
    margins = [t for t in gfm_tables(report) if "phase margin (deg)" in t["header"]]
    assert len(margins) == 2 and all(len(t["rows"]) == 3 for t in margins)


def test_report_section_without_python_control_says_how_to_install(monkeypatch, tmp_path):
    """Without python-control the kind writes the short entry naming the extra; the report shows it."""
    from activegear.models.margins import case_loop_margins
    from activegear.report_margins import margins_section

    study = activegear.load(COMPARE)
    gear = dict((n, g) for n, _, g in study.built["cases"])["sky"]
    monkeypatch.setitem(sys.modules, "control", None)
    record, bode = case_loop_margins(gear, None)
    assert bode is None and not record.linearised
    metrics = {"sky": {"gear": {"type": "skyhook"}, "loop_margins": record.to_dict()},
               "passive": {"gear": {"type": "passive"}}}
    lines = margins_section(tmp_path, metrics)
    assert any("python-control is not installed" in line and "activegear[control]" in line for line in lines)
    assert margins_section(tmp_path, {"passive": metrics["passive"]}) == []  # no active case: no section


SIMULATE_PID = {"name": "pid_margins", "kind": "simulate", "aircraft": {"preset": "fokker_paper"},
                "gear": {"type": "pid", "gains": "zn_paper"}, "runway": {"type": "random", "speed": 55.5},
                "simulation": {"duration": 1.0, "output_dt": 0.001}}


def test_the_kinds_entry_is_linearises_margins_and_the_report_renders_it(study, tmp_path):
    """Fast: the entry the kinds store (kinds.simulate.loop_margins_entry, given a verdict's valve
    amplitudes) is loop_margins of activegear.linearise on the same study and case, exactly; the
    report renders it and draws the Bode figure from the context's data."""
    from activegear.kinds.simulate import loop_margins_entry
    from activegear.models.margins import GearLoopMargins, loop_margins
    from activegear.report_margins import margins_section

    gear = dict((n, g) for n, _, g in study.built["cases"])["pid_zn"]
    amplitude = {"nose": 0.05, "left": 0.85, "right": 0.6}
    metrics = {"gear": gear.description, "stability": {"describing_function": [{"at": "record peak", "amplitude": amplitude}]}}
    entry, bode = loop_margins_entry(gear, metrics, study.built["scenarios"][0].runway)
    for g in ("nose", "left", "right"):
        record = activegear.linearise(study, case="pid_zn", loop="open", gear=g,
                                      valve_amplitude=[amplitude[k] for k in ("nose", "left", "right")], as_record=True)
        assert entry["gears"][g] == GearLoopMargins.of(loop_margins(record)).to_dict()
    lines = margins_section(tmp_path, {"pid_zn": {**metrics, "loop_margins": entry}}, {"pid_zn": bode}, "main_")
    left = GearLoopMargins.from_dict(entry["gears"]["left"])
    assert (f"| pid_zn | left | describing function at A = 0.85 | ∞ | – | {left.phase_margin_deg:.1f} | "
            f"{left.gain_crossover_rad_s:.3g} | {left.stability_margin:.3g} |") in lines[4].splitlines()
    assert (tmp_path / "figures" / "main_pid_zn_bode.png").stat().st_size > 1000


@pytest.fixture(scope="module")
def pid_run(tmp_path_factory):
    """A short simulate study with the paper's PID (random runway: the main gears' valves reach their
    limit), run and saved once."""
    study = activegear.load(SIMULATE_PID)
    result = activegear.run(study)
    return study, result, result.save(tmp_path_factory.mktemp("pid") / "run")


@pytest.mark.slow  # a build and a run (≈ 5–9 s)
def test_simulate_writes_the_margins_linearise_gives_on_the_same_study(pid_run):
    """metrics.json `loop_margins` of a PID run are loop_margins of activegear.linearise's broken loop at
    the valve amplitude the verdict took: the same computation, so equal exactly (null for ∞ and nan)."""
    import json

    from activegear.models.margins import GearLoopMargins, loop_margins, record_amplitude

    study, result, out = pid_run
    stored = json.loads((out / "metrics.json").read_text())["loop_margins"]
    assert stored == result.metrics["loop_margins"] and stored["linearised"] is True
    amplitude = record_amplitude(result.metrics["stability"])
    assert amplitude is not None and stored["valve_amplitude"] == dict(zip(("nose", "left", "right"), amplitude))
    for g in ("nose", "left", "right"):
        record = activegear.linearise(study, loop="open", gear=g, valve_amplitude=amplitude, as_record=True)
        assert stored["gears"][g] == GearLoopMargins.of(loop_margins(record)).to_dict()
    left = stored["gears"]["left"]
    assert left["gain_margin"] is None and 1.0 < left["gain_crossover_rad_s"] < 100.0  # relative degree 2: GM ∞
    # the Bode data are in the result's context, not in the JSON
    bode = result.context["bode"]
    assert set(bode) == {"nose", "left", "right"} and bode["left"][1].dtype.kind == "c"
    assert "omega" not in json.dumps(stored) and "response" not in json.dumps(stored)


@pytest.mark.slow  # a build and a run (≈ 5–9 s)
def test_simulate_report_shows_the_stored_margins_and_a_bode_figure(pid_run):
    from activegear.models.margins import GearLoopMargins

    _, result, out = pid_run
    report = (out / "report.md").read_text()
    assert "## Loop margins at each gear's actuator" in report
    stored = result.metrics["loop_margins"]
    for g in ("nose", "left", "right"):
        m = GearLoopMargins.from_dict(stored["gears"][g])
        a = stored["valve_amplitude"][g]
        pm = "∞" if np.isinf(m.phase_margin_deg) else f"{m.phase_margin_deg:.1f}"
        wgc = "–" if np.isnan(m.gain_crossover_rad_s) else f"{m.gain_crossover_rad_s:.3g}"
        assert f"| pid | {g} | describing function at A = {a:.3g} | ∞ | – | {pm} | {wgc} | {m.stability_margin:.3g} |" in report
    assert (out / "figures" / "pid_bode.png").stat().st_size > 1000 and "figures/pid_bode.png" in report


@pytest.mark.slow  # a build and a run (≈ 5–9 s)
def test_the_report_renders_from_the_metrics_without_linearising(pid_run, monkeypatch, tmp_path):
    """margins_section rebuilds no gear and linearises nothing: with models.linearise's loop_model
    broken it still renders the stored numbers (and, without the context's Bode data, no figure)."""
    import activegear.models.linearise as L
    import activegear.models.margins as M
    from activegear.report_margins import margins_section

    def refuse(*args, **kwargs):
        raise AssertionError("the report linearised a loop")

    monkeypatch.setattr(L, "loop_model", refuse)
    monkeypatch.setattr(M, "loop_model", refuse)
    _, result, out = pid_run
    lines = margins_section(tmp_path, {"pid": result.metrics}, level="##")
    rows = [line for line in "\n".join(lines).splitlines() if line.startswith("| pid |")]
    report = (out / "report.md").read_text()
    assert len(rows) == 3 and all(row in report for row in rows)  # the run's own report, from the same numbers
    assert not (tmp_path / "figures").exists()


@pytest.mark.slow  # a build and a run (≈ 5–9 s)
def test_passive_has_no_key_and_compare_stores_every_active_case(tmp_path):
    """compare: each active case's metrics carry `loop_margins` (a linear sky-hook: no servo amplitude;
    a sampled LQR: the one short entry), the passive case none; a passive simulate has none either."""
    data = {"name": "cmp_margins", "kind": "compare", "aircraft": {"preset": "fokker_paper"},
            "cases": [{"name": "passive", "gear": {"type": "passive"}},
                      {"name": "sky", "gear": {"type": "skyhook", "c_sky": {"nose": 7.6e4, "main": 8.4e4}}},
                      {"name": "lqr", "gear": {"type": "lqr"}}],
            "runway": {"type": "random", "speed": 55.5}, "simulation": {"duration": 1.0, "output_dt": 0.001}}
    study = activegear.load(data)
    result = activegear.run(study)
    cases = result.metrics["cases"]
    assert "loop_margins" not in cases["passive"]
    assert cases["lqr"]["loop_margins"] == {"linearised": False,
                                            "reason": "a sampled (discrete) law: its loop is discrete and is not linearised"}
    sky = cases["sky"]["loop_margins"]
    assert sky["linearised"] and sky["valve_amplitude"] is None and sky["servo"].startswith("linear law")
    from activegear.models.margins import GearLoopMargins, loop_margins

    record = activegear.linearise(study, case="sky", loop="open", gear="nose", as_record=True)
    assert sky["gears"]["nose"] == GearLoopMargins.of(loop_margins(record)).to_dict()
    assert set(result.context["bode"]) == {("main", "sky"), ("main", "lqr")} and result.context["bode"][("main", "lqr")] is None
    out = result.save(tmp_path / "run")
    report = (out / "report.md").read_text()
    assert "| lqr | all | not linearised: a sampled (discrete) law" in report and "| sky | left | linear |" in report
    assert (out / "figures" / "main_sky_bode.png").exists() and not (out / "figures" / "main_lqr_bode.png").exists()
    passive = activegear.run(activegear.load({**SIMULATE_PID, "gear": {"type": "passive"}}))
    assert "loop_margins" not in passive.metrics and "bode" not in passive.context


def test_a_one_gear_study_takes_no_case_and_a_sweep_has_no_gear():
    simulate = activegear.load("studies/paper_bump_passive.yaml")
    assert activegear.linearise(simulate, as_record=True).A.shape == (12, 12)
    with pytest.raises(activegear.StudyError, match=r"^linearise: case: a simulate study has one gear, no cases \(allowed: None\)$"):
        activegear.linearise(simulate, case="passive")
    sweep = activegear.load("studies/sweep_speed.yaml")
    with pytest.raises(activegear.StudyError, match=r"^linearise: study: a sweep study has no single gear .*allowed: a compare"):
        activegear.linearise(sweep)


def test_the_gain_margin_puts_the_closed_loop_on_the_imaginary_axis_at_the_phase_crossover():
    """What a gain margin means: the left gear's servo gain times the margin gives a closed loop with a
    pole at ±j·ω_pc. An integral-only PID (kp = kd = 0: relative degree 3, so the phase crosses −180°).
    Tolerance: the margin's interpolation error (200 against 2000 frequencies) times the pole's
    sensitivity to ln G (central difference), plus the crossover's own interpolation error and the
    pole's rounding (κ·2nε‖A‖), × 10. And the phase margin against the exact L(jω_gc)."""
    from scipy import linalg

    from activegear.models.actuator import ActuatorSettings, default_servo_gain
    from activegear.models.controllers import DEFAULT_DERIVATIVE_FILTER, DEFAULT_TRACKING_TIME, PidGains
    from activegear.models.controllers import pid as P
    from activegear.models.margins import loop_margins

    params = load_parameters()
    settings = ActuatorSettings(servo_gain=tuple(default_servo_gain(params.static_state()["strut_load"])))
    built = P.build(params, {"gains": PidGains(kp=(0.0,) * 3, ki=(190.0,) * 3, kd=(0.0,) * 3), "actuator": settings,
                             "derivative_filter": DEFAULT_DERIVATIVE_FILTER, "tracking_time": DEFAULT_TRACKING_TIME})
    system = built.system
    model = loop_model(system, built.parameters, loop="open", gear="left", valve_amplitude=1.0)
    coarse, fine = loop_margins(model), loop_margins(model, omega=np.logspace(-2, 5, 2000))
    gm, w_pc = coarse["gain_margin"], coarse["phase_crossover_rad_s"]
    assert 10.0 < gm < 1e4 and 100.0 < w_pc < 1e4  # a finite margin (≈ 520 at ≈ 812 rad/s)
    gain = system.parameter_value(built.parameters, "servo_gain_left")

    def closed(factor):
        vector = system.parameter_vector(built.parameters, servo_gain_left=gain * factor)
        return loop_model(system, vector, loop="closed", valve_amplitude=1.0).A

    def pole(factor):
        eigenvalues = np.linalg.eigvals(closed(factor))
        return eigenvalues[np.argmin(np.abs(eigenvalues - 1j * w_pc))]

    h = 1e-6
    sensitivity = abs(pole(gm * (1 + h)) - pole(gm * (1 - h))) / (2 * h)
    a = closed(gm)
    lam, left, right = linalg.eig(a, left=True, right=True)
    k = np.argmin(np.abs(lam - 1j * w_pc))
    kappa = np.linalg.norm(left[:, k]) * np.linalg.norm(right[:, k]) / abs(left[:, k].conj() @ right[:, k])
    rounding = kappa * 2 * a.shape[0] * np.finfo(float).eps * np.linalg.norm(a, 2)
    interpolation = sensitivity * abs(gm - fine["gain_margin"]) / gm + abs(w_pc - fine["phase_crossover_rad_s"])
    assert abs(pole(gm) - 1j * w_pc) <= 10 * (interpolation + rounding), (pole(gm), w_pc, interpolation, rounding)
    # the phase margin: the exact L at the gain crossover has |L| = 1 and phase −180° + PM
    siso = model.select(["force_in_left"], ["loop_return_left"])
    w_gc = coarse["gain_crossover_rad_s"]
    value = complex(siso.frequency_response([w_gc])[0, 0, 0])
    shift = abs(w_gc - fine["gain_crossover_rad_s"])  # the coarse crossover's interpolation error (rad/s)
    step = 1e-6 * w_gc
    slope = abs(abs(complex(siso.frequency_response([w_gc + step])[0, 0, 0]))
                - abs(complex(siso.frequency_response([w_gc - step])[0, 0, 0]))) / (2 * step)
    spread = abs(coarse["phase_margin_deg"] - fine["phase_margin_deg"])  # the margin's interpolation error (deg)
    assert abs(abs(value) - 1.0) <= 10 * slope * shift + 1e-12  # + round-off of |L| ≈ 1
    assert abs(np.degrees(np.angle(value)) + 180.0 - coarse["phase_margin_deg"]) <= 10 * spread + 1e-9
