"""Every headline number of the README is the one the shipped study produces now, to the digits
printed: each claim is formatted from a fresh run's metrics and must stand in the README. (Table 4's
rows and the comfort line are checked in tests/test_reproduction.py.) A number that moves with the
code fails here until the README says the new one."""
from pathlib import Path

import pytest

from activegear.models.reference import TABLE6

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def normalised(text: str) -> str:
    """U+2212 minus as '-', every run of white space (line breaks included) as one space."""
    return " ".join(text.replace("−", "-").split())


def readme() -> str:
    return normalised(README.read_text())


def metrics(shipped_run, stem):
    import json

    code, out = shipped_run(stem)
    return code, json.loads((out / "metrics.json").read_text()), (out / "optimization.json")


def assert_in_readme(*phrases):
    text = readme()
    for phrase in phrases:
        assert normalised(phrase) in text, f"README does not say {normalised(phrase)!r}"


def pct(value) -> str:
    return f"{value:+.1f} %"


@pytest.mark.slow
def test_table6_random_passive_numbers(shipped_run):
    code, m, _ = metrics(shipped_run, "paper_random_passive")
    assert code == 0
    var = m["variability"]["mappings"]
    same = var["same"]["summary"]
    seed1 = m["rms"]
    assert_in_readme(
        f"{seed1['bounce_acc'] / TABLE6['passive']['bounce_acc']:.1f} × the\npaper's 1.0126 m/s²",
        f"seed 1: {seed1['bounce_acc']:.3f}; 20-seed mean {same['bounce_acc']['mean']:.2f} ± "
        f"{same['bounce_acc']['std']:.2f} under `same`",
        f"{seed1['bounce'] / TABLE6['passive']['bounce']:.1f} × ({seed1['bounce']:.4f} against 0.014 m)",
        f"lifts off in {var['same']['lift_off_seeds']} of 20 seeds under\n`same` "
        f"({var['delayed']['lift_off_seeds']} under `delayed`, {var['independent']['lift_off_seeds']} under "
        "`independent`)",
    )
    sigma = m["reproduction"]["sigma_equivalent_m"]["same"]
    assert_in_readme(f"σ of {1e3 * sigma['bounce_acc']:.1f} mm (acceleration) and {1e3 * sigma['bounce']:.1f} mm "
                     "(bounce) under `same`")
    assert all(e["unstable_seeds"] == 0 for e in var.values())  # a passive gear is never rejected


@pytest.mark.slow
def test_main_job_numbers(shipped_run):
    code, m, _ = metrics(shipped_run, "paper_reproduction")
    assert code == 0
    bump, random = m["scenarios"]["bump"], m["scenarios"]["random"]
    claims = bump["reproduction"]["claims"]["pid_zn"]
    random_claim = random["reproduction"]["claims"]["pid_zn"]["acceleration_rms_change_pct"]
    assert_in_readme(
        f"active vs passive | -49.7 % | {pct(claims['acceleration_p2p_change_pct'])} | accepted",
        f"peak-to-peak bounce | -21 % | {pct(claims['displacement_p2p_change_pct'])} | accepted",
        f"settling time (2 % band) | -33 % | {pct(claims['settling_time_change_pct'])} | accepted",
        f"RMS bounce acceleration | -47.6 % | {pct(random_claim)} | accepted")
    assert m["cases"]["bump-pid_zn"]["stability"]["stable"] and m["cases"]["random-pid_zn"]["stability"]["stable"]

    def curve(entry, coupling, sign):
        return next(c for c in entry["servo_gain_sweep"]["curves"]
                    if c["coupling"] == coupling and c["valve_sign"] == sign)

    # consistent coupling: the best accepted point is worse than passive; sign -1 is all rejected
    for entry, text in ((bump, "no point improves (G × {f:g}: {v} %"), (random, "no point improves ({v} % at G × {f:g})")):
        best = curve(entry, "consistent", 1)["best"]
        assert best["change_pct"] > 0
        assert_in_readme(text.format(f=best["factor"], v=f"{best['change_pct']:+.1f}"))
        minus = curve(entry, "consistent", -1)
        assert minus["best"] is None and all(not p["accepted"] for p in minus["points"] if p["factor"] > 0)
    latch = next(p for p in curve(bump, "consistent", -1)["points"] if p["factor"] == 2.0)
    assert not latch["accepted"]
    assert_in_readme(f"at G × 2 is {latch['score']:.1f} % on this metric, and rejected")
    # paper coupling, the strut-extending sign: the best accepted points
    for entry in (bump, random):
        best = curve(entry, "paper", -1)["best"]
        assert_in_readme(f"**{best['change_pct']:.1f} %** at G × {best['factor']:g}")
    # the coupling audit: the net external force and the replay with the reaction
    audit_bump, audit_random = bump["coupling_audit"]["audited"], random["coupling_audit"]["audited"]
    assert audit_bump["net_force_if_consistent"]["peak_N"] == pytest.approx(0.0, abs=1e-6)
    assert_in_readme(
        f"up to {audit_bump['net_force']['peak_N'] / 1e3:.1f} kN on the bumps, "
        f"{100 * audit_bump['net_force']['peak_over_weight']:.0f} % of the total weight, and "
        f"{audit_random['net_force']['peak_N'] / 1e3:.1f} kN on the random runway",
        f"give {audit_bump['replay_consistent']['score']:.1f} %\non the bumps instead of "
        f"{audit_bump['closed_loop_score']:.1f} %, and {audit_random['replay_consistent']['score']:+.1f} % on the "
        f"random runway instead of {audit_random['closed_loop_score']:.1f} %",
        f"supplies {audit_bump['reduction_from_missing_reaction_pct_points']:.1f} of the "
        f"{-audit_bump['closed_loop_score']:.1f} points")


@pytest.mark.slow
def test_optimize_pid_numbers(shipped_run):
    import json

    code, _, path = metrics(shipped_run, "optimize_pid_right_bump")
    assert code == 0
    opt = json.loads(path.read_text())
    objective, verdicts = opt["objective"], opt["candidate_stability"]
    assert verdicts["optimized"]["stable"] and not verdicts["zn_paper"]["stable"]
    passive = objective["passive"]
    assert_in_readme(
        f"RMS\n  {objective['optimized']:.4f} m/s² against {passive:.4f} passive "
        f"({100 * (objective['optimized'] - passive) / passive:.1f} %)",
        f"the paper's gains give {objective['zn_paper']:.4f} ({100 * (objective['zn_paper'] - passive) / passive:.1f} %)")
    assert opt["solver"]["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@pytest.mark.slow
def test_zn_tune_numbers(shipped_run):
    code, m, _ = metrics(shipped_run, "zn_tune_sign_minus")
    assert code == 0
    gears = m["zn_tune"]["gears"]
    nose, main = gears["nose"], gears["main"]
    assert_in_readme(f"Ku ≈ {nose['ku']:.0f} (nose) and {main['ku']:.0f} (main)")
    n, mn = nose["rules"]["PID"], main["rules"]["PID"]
    assert_in_readme(f"kp {n['kp']:.0f} / ki {n['ki']:.0f} / kd {n['kd']:.2f} (nose) and "
                     f"{mn['kp']:.0f} / {mn['ki']:.0f} / {mn['kd']:.1f} (main)")


@pytest.mark.slow
def test_skyhook_numbers(shipped_run):
    code, m, _ = metrics(shipped_run, "skyhook_bumps")
    assert code == 0
    entry = next(iter(m["scenarios"].values()))
    claims = entry["reproduction"]["claims"]
    free, limited = (claims[c]["acceleration_p2p_change_pct"] for c in ("skyhook", "skyhook_limited"))
    assert free < limited < 0  # the force limit costs some of the reduction, never adds to it
    assert m["cases"]["skyhook"]["stability"]["stable"] and m["cases"]["skyhook_limited"]["stability"]["stable"]
    assert_in_readme(f"gives {free:.1f} % and {limited:.1f} % peak-to-peak bounce acceleration on the paper's metric, "
                     f"both accepted by the stability verdict, against {pct(claims['pid_zn']['acceleration_p2p_change_pct'])} "
                     "for the PID")


def _optimization(shipped_run, stem):
    import json

    code, out = shipped_run(stem)
    return code, json.loads((out / "optimization.json").read_text())


def _pct_of(value, reference) -> str:
    return f"{100 * (value - reference) / reference:+.1f} %"


@pytest.mark.slow
def test_optimize_gains_bump_numbers(shipped_run):
    code, o = _optimization(shipped_run, "optimize_gains_bump")
    assert code == 0
    j, passive, paper = o["objective"]["optimized"], o["objective"]["passive"], o["objective"]["zn_paper"]
    g = o["gains"]
    starts = o["solver"]["starts"]
    converged = [s for s in starts if s["accepted"]]
    assert_in_readme(
        f"a_v {j:.4f} m/s² against {passive:.4f} passive ({_pct_of(j, passive)}) and {paper:.4f} with the "
        f"paper's gains ({_pct_of(j, paper)})",
        f"kp {g['nose']['kp']:.1f} (nose) and {g['main']['kp']:.1f} (main) and ki_main {g['main']['ki']:.1f}",
        f"kd is small ({g['nose']['kd']:.3f} nose, {g['main']['kd']:.3f} main) and ki_nose ({g['nose']['ki']:.1f})",
        f"agrees with the NLP (smooth twin, fixed step) to {100 * abs(o['nlp_relative_gap']):.3f} %",
        "The optimum is **held by physical limits**")
    # "the paper's gains (converged, …), … two seeded random points, which stopped at the 60-iteration cap"
    assert len(converged) == 1 and "zn_paper" in converged[0]["start"]
    # what holds it: the three caps, physical limits with positive multipliers; nothing limiting
    physical = {h["name"] for h in o["holding"] if h["kind"] == "bound" and h["classification"] == "physical limit"
                and h["side"] == "lower" and h["multiplier"] > 0}
    assert physical == {"kp_nose", "kp_main", "ki_main"} and not o["bound_limited"]
    # "widening the bounds to the caps moved a_v by …" against the bound-limited point it replaced
    assert_in_readme(f"a_v 0.2873) was\nbound-limited, and widening the bounds to the caps moved a_v by "
                     f"{_pct_of(j, 0.2873)}")


@pytest.mark.slow
def test_optimal_control_study_uses_the_optimised_gains(shipped_run):
    """studies/optimal_control_bump.yaml's pid_optimised entry is the optimize_gains_bump optimum to
    the 3 digits it is written with."""
    import yaml

    _, o = _optimization(shipped_run, "optimize_gains_bump")
    study = yaml.safe_load((ROOT / "studies" / "optimal_control_bump.yaml").read_text())
    entry = next(c for c in study["controllers"] if c["name"] == "pid_optimised")["gear"]["gains"]
    for group in ("nose", "main"):
        for k in ("kp", "ki", "kd"):
            assert entry[group][k] == pytest.approx(float(f"{o['gains'][group][k]:.3g}"), abs=1e-3)


@pytest.mark.slow
def test_optimize_design_numbers(shipped_run):
    code, o = _optimization(shipped_run, "optimize_design")
    assert code == 0
    j, fokker = o["objective"]["optimized"], o["objective"]["study"]
    p = o["parameters"]
    stroke = next(h for h in o["holding"] if h["kind"] == "constraint" and h["name"] == "stroke")
    assert_in_readme(
        f"a_v {j:.4f} m/s² against {fokker:.4f} for the Fokker 100 ({_pct_of(j, fokker)})",
        f"ks {p['ks_main'] / 1e3:.0f} kN/m and cs {p['cs_main'] / 1e3:.0f}\nkN·s/m per main gear",
        f"multiplier\n{stroke['multiplier']:.2g} m/s² per unit of travel fraction",
        f"ks moved {100 * (p['ks_main'] - 2.5e5) / 2.5e5:+.0f} %",
        "The optimum is **held by the stroke constraint**")
    assert stroke["classification"] == "holding" and not o["bound_limited"]
    assert not any(h["kind"] == "bound" for h in o["holding"])  # "is not active"
    # "sags 94 % of its stroke ... leaves 24 mm of compression travel"
    from activegear.models.parameters import load_parameters

    design = load_parameters(overrides={"ks2": p["ks_main"], "ks3": p["ks_main"], "cs2": p["cs_main"],
                                        "cs3": p["cs_main"]})
    travel = design.strut_travel()
    assert_in_readme(f"sags {100 * travel['extension'][1] / travel['stroke'][1]:.0f} % of its stroke under the static load "
                     f"and leaves {1e3 * travel['compression'][1]:.0f} mm of\ncompression travel")


@pytest.mark.slow
def test_optimize_gains_random_numbers(shipped_run):
    code, o = _optimization(shipped_run, "optimize_gains_random")
    assert code == 0
    design = o["candidate_stability"]["study"]
    assert_in_readme(f"{o['objective']['optimized']:.4f} against {o['objective']['study']:.4f} for the ζ = 0.7 design",
                     "Zero is **held by the law's own limit** c_sky ≥ 0, named in the study")
    assert not design["accepted"] and any("tyre_contact" in r for r in design["reasons"])
    held = {h["name"]: h for h in o["holding"]}
    assert set(held) == {"c_sky_nose", "c_sky_left", "c_sky_right"} and not o["bound_limited"]
    assert all(h["classification"] == "physical limit" and h["side"] == "lower" and h["multiplier"] > 0
               for h in held.values())
    assert all(o["gains"][g]["c_sky"] == 0.0 for g in ("nose", "left", "right"))
    assert_in_readme(f"The multipliers on it are {held['c_sky_nose']['multiplier']:.1e} (nose) and "
                     f"{held['c_sky_left']['multiplier']:.1e} (each main)".replace("e-0", "e-"))
    assert held["c_sky_left"]["multiplier"] == pytest.approx(held["c_sky_right"]["multiplier"], rel=1e-6)


def _change(value) -> str:
    return "–" if value is None else f"{value:+.1f} %"


def _whole_pct(value) -> str:
    return f"{value:+.0f} %".replace("-0 %", "+0 %")


@pytest.mark.slow
def test_optimal_control_numbers(shipped_run):
    """The bound's table: a_v and its change (the headline), J beside it as a mean square, and the
    motion the weightings hardly see; the exact score and its tail."""
    code, o = _optimization(shipped_run, "optimal_control_bump")
    assert code == 0
    assert o["bound_not_above"]["holds"]
    c = o["comfort_comparison"]
    assert c["reference_case"] == "passive"
    rows = c["cases"]
    for name in ("passive", "zn_paper", "pid_optimised", "skyhook", "bound"):
        r = rows[name]
        ref = name == "passive"
        assert r["J_mean_square_m2_s4"] == o["objective"][name]
        assert_in_readme(f"| {name} | {r['a_v_m_s2']:.4f} | {'–' if ref else _change(r['a_v_change_pct'])} | "
                         f"{r['J_mean_square_m2_s4']:.4f} | {'–' if ref else _change(r['J_mean_square_change_pct'])} | "
                         f"{'–' if ref else _whole_pct(r['pitch_acc_rms_rad_s2_change_pct'])} | "
                         f"{1e3 * r['strut_rms_max_m']:.1f} |")
    share = c["share_of_bound_a_v_reduction"]
    assert_in_readme(f"The bound is {abs(c['bound_a_v_change_pct']):.1f} % below passive in a_v; the optimised PID "
                     f"reaches {100 * share['pid_optimised']:.0f} % of that reduction and the\nsky-hook "
                     f"{100 * share['skyhook']:.0f} %.")
    b, p = rows["bound"], rows["passive"]
    assert_in_readme(f"{1e3 * b['strut_rms_max_m']:.1f} mm of strut RMS against {1e3 * p['strut_rms_max_m']:.1f} mm\n"
                     f"passive, and {_whole_pct(b['pitch_acc_rms_rad_s2_change_pct'])} of unweighted pitch acceleration")
    ex = o["exact_objective"]
    sampled_bound = ex["cases"]["bound (sampled QP)"]
    under = 100 * (1 - sampled_bound["J_sampled"] / sampled_bound["J_record"])
    assert_in_readme(f"the bound's forces give J = {sampled_bound['J']:.4f}: the samples under-read the record by "
                     f"{under:.1f} %\n({sampled_bound['J_record']:.4f}), and the tail is "
                     f"{100 * sampled_bound['tail_share']:.1f} % of the whole",
                     f"The exact QP reaches J = {ex['bound']['J']:.5f}, with a tail of {ex['bound']['tail_share']:.0e} of it"
                     .replace("e-06", "e-6"),
                     f"Passive scores {ex['cases']['passive']['J']:.5f} exactly against "
                     f"{ex['cases']['passive']['J_sampled']:.5f} on the samples")
    assert ex["bound_not_above"] and ex["bound"]["J"] <= min(v["J"] for v in ex["cases"].values())


@pytest.mark.slow
def test_main_job_bound_numbers(shipped_run):
    code, m, _ = metrics(shipped_run, "paper_reproduction")
    entry = m["scenarios"]["bump"]["optimal_control"]
    assert entry["bound_not_above"]
    rows = entry["comfort_comparison"]["cases"]
    assert_in_readme(f"bound a_v = {rows['bound']['a_v_m_s2']:.4f}\nm/s² against {rows['passive']['a_v_m_s2']:.4f} "
                     f"passive ({_change(rows['bound']['a_v_change_pct'])}) and {rows['pid_zn']['a_v_m_s2']:.4f} "
                     "for the paper's PID")


MPC_ROWS = ("passive", "pid_zn", "pid_optimised", "skyhook", "lqr", "mpc_none", "mpc_wheelbase", "bound")


@pytest.mark.slow
@pytest.mark.parametrize("stem", ["mpc_bump", "mpc_random"])
def test_mpc_study_numbers(shipped_run, stem):
    """The README's MPC table: a_v, its change and the share of the bound's a_v reduction each
    controller reaches, J, the motion beside them and the verdict; and what the wheelbase preview
    changes (a_v first)."""
    code, m, _ = metrics(shipped_run, stem)
    assert code == 0
    entry = m["scenarios"]["main"]
    oc, (effect,) = entry["optimal_control"], entry["preview_effect"]
    c = oc["comfort_comparison"]
    rows, reach = c["cases"], c["share_of_bound_a_v_reduction"]
    for name in MPC_ROWS:
        r = rows[name]
        share = "–" if name in ("passive", "bound") else f"{100 * reach[name]:.0f} %"
        if name == "bound":
            verdict = "–"
        else:
            st = m["cases"][name]["stability"]
            verdict = "accepted" if st["accepted"] else "rejected: " + ", ".join(st["reason_codes"])
        ref = name == "passive"
        assert_in_readme(f"| {stem} | {name} | {r['a_v_m_s2']:.4f} | {'–' if ref else _change(r['a_v_change_pct'])} | "
                         f"{share} | {r['J_mean_square_m2_s4']:.4f} | "
                         f"{'–' if ref else _whole_pct(r['pitch_acc_rms_rad_s2_change_pct'])} | "
                         f"{1e3 * r['strut_rms_max_m']:.1f} | {verdict} |")
    assert_in_readme(f"`{stem}`: a_v {pct(effect['a_v_change_pct'])} (J, a mean square, {pct(effect['J_change_pct'])})")
    if stem == "mpc_random":
        assert_in_readme(f"the MPC leads: {100 * reach['mpc_none']:.0f} % and {100 * reach['mpc_wheelbase']:.0f} % of "
                         f"the bound's a_v reduction, against {100 * reach['lqr']:.0f} % for\nthe LQR")
        st = m["cases"]["pid_optimised"]["stability"]["return_to_equilibrium"]["signals"]
        worst = max((s for k, s in st.items() if k.startswith("strut_")), key=lambda s: abs(s["offset"]) - s["limit"])
        assert_in_readme(f"(no_return, {1e3 * abs(worst['offset']):.1f} mm off against {1e3 * worst['limit']:.1f} mm)")
    else:
        assert_in_readme(f"the MPC without preview is the LQR: {100 * reach['lqr']:.0f} % of the bound's reduction for "
                         f"both", f"The wheelbase preview\nlifts it to {100 * reach['mpc_wheelbase']:.0f} %, level with the "
                         f"PID tuned on the paper's bumps ({100 * reach['pid_optimised']:.0f} %)",
                         f"pitch (+{rows['bound']['pitch_acc_rms_rad_s2_change_pct']:.0f} % unweighted on the bump) and "
                         f"strut travel\n({1e3 * rows['bound']['strut_rms_max_m']:.1f} mm RMS)")
        # "is the LQR": the same share to the digit shown, its closed loop the LQR's (no constraint active)
        assert abs(reach["lqr"] - reach["mpc_none"]) < 5e-3
    # "in both studies the LQR and the MPCs stay within 3.5 % of passive in pitch"
    assert all(abs(rows[n]["pitch_acc_rms_rad_s2_change_pct"]) <= 3.5 for n in ("lqr", "mpc_none", "mpc_wheelbase"))


@pytest.mark.slow
def test_main_job_mpc_numbers(shipped_run):
    code, m, _ = metrics(shipped_run, "paper_reproduction")
    oc = m["scenarios"]["bump"]["optimal_control"]
    rows = oc["comfort_comparison"]["cases"]
    assert_in_readme(f"the LQR a_v = {rows['lqr']['a_v_m_s2']:.4f} m/s² ({_change(rows['lqr']['a_v_change_pct'])}) and "
                     f"the MPC a_v = {rows['mpc']['a_v_m_s2']:.4f} m/s² ({_change(rows['mpc']['a_v_change_pct'])}) "
                     f"beside\nthe bound ({rows['bound']['a_v_m_s2']:.4f} m/s², {_change(rows['bound']['a_v_change_pct'])})",
                     f"the LQR is {oc['objective']['lqr']:.4f} and the MPC {oc['objective']['mpc']:.4f} (m/s²)² against "
                     f"the bound's {oc['objective']['bound']:.4f}")
    clip = oc["controllers"]["lqr"]["controller"]["clip_share"]
    assert_in_readme(f"clipped in {100 * min(clip.values()):.1f}–{100 * max(clip.values()):.1f} % of the steps")
    for name in ("lqr", "mpc"):
        st = oc["controllers"][name]["stability"]
        assert st["accepted"]
        assert max(abs(v) for v in st["end_offset"]["strut"].values()) < 1e-4  # "their struts back within 0.1 mm"


@pytest.mark.slow
def test_sensitivity_numbers(shipped_run):
    code, m, _ = metrics(shipped_run, "sensitivity_nominal")
    assert code == 0
    e = m["sensitivity"]["elasticities"]["a_w_z"]
    assert_in_readme(f"a_w,z is most sensitive to speed ({e['speed']:.2f}), then M ({e['M']:.2f}) and the main "
                     f"tyres' kt2 ({e['kt2']:.2f})")
    code, m, _ = metrics(shipped_run, "sobol_passive")
    assert code == 0
    s = m["sensitivity"]
    kt, mass = s["indices"]["a_w_z"]["kt_main"], s["indices"]["a_w_z"]["M"]
    assert_in_readme(f"kt_main (S1 {kt['S1']:.2f} ± {kt['S1_conf']:.2f}, ST {kt['ST']:.2f}) and M (S1 "
                     f"{mass['S1']:.2f} ± {mass['S1_conf']:.2f}) carry the variance of a_w,z",
                     f"{s['cases']} cases, {s['rejected']} rejected")


@pytest.mark.slow
def test_sweep_numbers(shipped_run):
    import csv

    code, m, _ = metrics(shipped_run, "sweep_strut_ks_cs")
    assert code == 0
    with open(shipped_run("sweep_strut_ks_cs")[1] / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    grid = [r for r in rows if r["status"] == "ok" and r.get("stage", "grid") == "grid"]
    best = min((r for r in grid if r["accepted"] == "True"), key=lambda r: float(r["comfort.total.a_v"]))
    base = m["base_case"]["comfort.total.a_v"]
    a_v = float(best["comfort.total.a_v"])
    assert_in_readme(f"grid's best is a_v {a_v:.3f} m/s² at ks {float(best['aircraft.overrides.ks2']) / 1e3:.0f} kN/m and "
                     f"cs {float(best['aircraft.overrides.cs2']) / 1e3:.0f} kN·s/m against {base:.3f} for the Fokker "
                     f"({pct(100 * (a_v - base) / base)}), {len(grid)} of {m['sweep']['cases']} cases finished")
    sweep = m["sweep"]
    assert sweep["best"]["on_edge"]["aircraft.overrides.cs2"] == "low" and not sweep["best"]["brackets"]
    ext = sweep["refine"]["extension"]
    stopped = ext["stopped"]
    assert_in_readme(f"beyond the edge in {len(ext['steps'])} steps ({sweep['refine']['extension_cases']} cases)",
                     f"cs stops at {stopped['aircraft.overrides.cs2']['at'] / 1e3:.1f} kN·s/m",
                     f"ks stops at {stopped['aircraft.overrides.ks2']['at'] / 1e3:.1f} kN/m",
                     f"The best extended case is a_v {ext['best']['value']:.3f} at ks "
                     f"{ext['best']['parameters']['aircraft.overrides.ks2'] / 1e3:.0f}, cs "
                     f"{ext['best']['parameters']['aircraft.overrides.cs2'] / 1e3:.0f}")
    assert stopped["aircraft.overrides.cs2"]["reason"] == "inadmissible"
    assert "over-stroke" in stopped["aircraft.overrides.cs2"]["detail"] and "109 %" in stopped["aircraft.overrides.cs2"]["detail"]
    assert stopped["aircraft.overrides.ks2"]["reason"] == "invalid"
    local = sweep["refine"]["local"]
    opt = local["optimum"]
    j = local["resimulated_objective"]
    held = [h for h in local["holding"] if h["classification"] in ("holding", "physical limit")]
    assert local["accepted"] and not local["bound_limited"] and [h["name"] for h in held] == ["stroke"]
    assert not any(h["kind"] == "bound" for h in local["holding"])  # "no bound is active"
    assert_in_readme(f"ends at ks {opt['aircraft.overrides.ks2'] / 1e3:.0f} kN/m and cs "
                     f"{opt['aircraft.overrides.cs2'] / 1e3:.1f} kN·s/m: a_v {j:.3f} m/s² ({pct(100 * (j - base) / base)} "
                     "against the Fokker)",
                     f"multiplier {held[0]['multiplier']:.2g} m/s² per unit",
                     f"a_v moved by {pct(100 * (j - a_v) / a_v)}: cs × "
                     f"{opt['aircraft.overrides.cs2'] / float(best['aircraft.overrides.cs2']):.3f}, ks × "
                     f"{opt['aircraft.overrides.ks2'] / float(best['aircraft.overrides.ks2']):.2f}")


@pytest.mark.slow
def test_mpc_stroke_limited_numbers(shipped_run):
    """The README's stress case of the constrained MPC step: the share of binding steps, no failed
    solve and no cap hit, the stroke used on the 1-ms record and the verdict's rejection."""
    code, m, _ = metrics(shipped_run, "mpc_stroke_limited")
    case = m["cases"]["mpc_stroke"]
    record = case["controller"]
    used = max(v["used"] for v in case["stability"]["stroke"].values())
    assert_in_readme(f"the\n  stroke rows bind in {100 * record['binding_share']:.0f} % of the steps",
                     f"the MPC holds the struts to the cut travel ({100 * used:.0f} % on the 1-ms\n  record")
    assert record["failed_solves"] == 0 and record["iteration_cap_hits"] == 0
    assert not case["stability"]["accepted"]  # "the verdict rejects the case as it should"
