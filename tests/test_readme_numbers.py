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
    assert all(s["accepted"] for s in starts)
    spread = max(s["resimulated_objective"] for s in starts) / min(s["resimulated_objective"] for s in starts) - 1
    assert_in_readme(
        f"a_v {j:.4f} m/s² against {passive:.4f} passive ({_pct_of(j, passive)}) and {paper:.4f} with the "
        f"paper's gains ({_pct_of(j, paper)})",
        f"kd {g['nose']['kd']:.2f} (nose) and {g['main']['kd']:.2f} (main)",
        f"all {len(starts)} starts end at the same optimum, within 1e-6 of each other",
        "agrees with the NLP to better than 1e-4")
    assert spread < 1e-6 and abs(o["nlp_relative_gap"]) < 1e-4
    assert max(g["nose"]["kp"], g["main"]["kp"], g["nose"]["ki"], g["main"]["ki"]) < 1e-3  # "kp = ki = 0"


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
    assert_in_readme(
        f"a_v {j:.4f} m/s² against {fokker:.4f} for the Fokker 100 ({_pct_of(j, fokker)})",
        f"ks {p['ks_main'] / 1e3:.0f} kN/m and cs {p['cs_main'] / 1e3:.0f} kN·s/m per main gear")


@pytest.mark.slow
def test_optimize_gains_random_numbers(shipped_run):
    code, o = _optimization(shipped_run, "optimize_gains_random")
    assert code == 0
    design = o["candidate_stability"]["study"]
    assert_in_readme(f"{o['objective']['optimized']:.4f} against {o['objective']['study']:.4f} for the ζ = 0.7 design")
    assert not design["accepted"] and any("tyre_contact" in r for r in design["reasons"])


@pytest.mark.slow
def test_optimal_control_numbers(shipped_run):
    code, o = _optimization(shipped_run, "optimal_control_bump")
    assert code == 0
    j = o["objective"]
    passive = j["passive"]
    assert o["bound_not_above"]["holds"]
    assert_in_readme(*(f"| {name} | {j[name]:.4f} | {_pct_of(j[name], passive) if name != 'passive' else '–'} |"
                       for name in ("passive", "zn_paper", "pid_optimised", "skyhook", "bound")))


@pytest.mark.slow
def test_main_job_bound_numbers(shipped_run):
    code, m, _ = metrics(shipped_run, "paper_reproduction")
    entry = m["scenarios"]["bump"]["optimal_control"]
    j = entry["objective"]
    assert entry["bound_not_above"]
    assert_in_readme(f"bound J = {j['bound']:.4f} (m/s²)² against {j['passive']:.4f} passive and "
                     f"{j['pid_zn']:.4f} for the paper's PID")


MPC_ROWS = ("passive", "pid_zn", "pid_optimised", "skyhook", "lqr", "mpc_none", "mpc_wheelbase", "bound")


@pytest.mark.slow
@pytest.mark.parametrize("stem", ["mpc_bump", "mpc_random"])
def test_mpc_study_numbers(shipped_run, stem):
    """The README's MPC table: J and the share of the bound each controller reaches, and what the
    wheelbase preview changes."""
    code, m, _ = metrics(shipped_run, stem)
    assert code == 0
    entry = m["scenarios"]["main"]
    oc, (effect,) = entry["optimal_control"], entry["preview_effect"]
    j, reach = oc["objective"], oc["share_of_bound_reached"]
    for name in MPC_ROWS:
        share = "–" if name in ("passive", "bound") else f"{100 * reach[name]:.0f} %"
        assert_in_readme(f"| {stem} | {name} | {j[name]:.4f} | {share} |")
    assert_in_readme(f"`{stem}`: J {pct(effect['J_change_pct'])}, a_v {pct(effect['a_v_change_pct'])}")


@pytest.mark.slow
def test_main_job_mpc_numbers(shipped_run):
    code, m, _ = metrics(shipped_run, "paper_reproduction")
    entry = m["scenarios"]["bump"]["optimal_control"]
    j = entry["objective"]
    assert_in_readme(f"the LQR J = {j['lqr']:.4f} and the MPC J = {j['mpc']:.4f} (m/s²)² beside the bound")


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
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    best = min(rows, key=lambda r: float(r["comfort.total.a_v"]))
    base = m["base_case"]["comfort.total.a_v"]
    a_v = float(best["comfort.total.a_v"])
    assert_in_readme(f"a_v {a_v:.3f} m/s² at ks {float(best['aircraft.overrides.ks2']) / 1e3:.0f} kN/m and cs "
                     f"{float(best['aircraft.overrides.cs2']) / 1e3:.0f} kN·s/m against {base:.3f} for the Fokker "
                     f"({pct(100 * (a_v - base) / base)}), {len(rows)} of {m['sweep']['cases']} cases")
