"""The LQR baseline on the studies' runways (issue 20, item 3's criteria): J, the bound's objective,
below passive on the main job's bump case, on `mpc_bump` and on `mpc_random`; the verdict accepts it;
its force is clipped in ≤ 5 % of the steps per gear; and the force weight each study uses is the
smallest of the rule's grid (optimize.laws: 0.315²·10^(k/4)) that keeps the clip share there. The
studies' MPCs (with their default return term, item 5) alike: J below passive, accepted, and the
struts back within 1 mm of static at the end (the verdict's end offset) where the runway ends flat
(the bump cases). On `mpc_random`, whose runway still excites at the end, only the LQR is held to
1 mm (measured 0.6 mm, passive 0.3 mm); the MPCs, on the exact LQR's deviation state and cost,
with Bryson's default strut weight, to the verdict's end limit (measured 1.7 and 1.4 mm off)."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from activegear.loader import load_study
from activegear.models.parameters import GEARS
from activegear.optimize import bound as B
from activegear.optimize import laws as L
from activegear.scenario import case_metrics, run_case

STUDIES = Path(__file__).resolve().parents[2] / "studies"
CLIP_SHARE_LIMIT = 0.05


def _cases(stem: str, scenario: str | None = None) -> dict:
    """{case name: (J, metrics, clip share)} of the study's passive and lqr cases (or the main job's
    bound controllers) on its runway, simulated as the app does."""
    data = yaml.safe_load((STUDIES / f"{stem}.yaml").read_text())
    if "scenarios" not in data:
        cases = [c for c in data["cases"] if c["gear"]["type"] in ("passive", "lqr", "mpc")]
        runway = data["runway"]
    else:  # the main job: its bump scenario, the passive gear and the bound's LQR
        runway = next(s["runway"] for s in data["scenarios"] if s["name"] == scenario)
        cases = [{"name": "passive", "gear": {"type": "passive"}}] + [
            c for c in data["optimal_control"]["controllers"] if c["gear"]["type"] in ("lqr", "mpc")]
    study = load_study({"name": "lqr_baseline", "kind": "compare", "aircraft": data["aircraft"], "runway": runway,
                        "simulation": {k: data["simulation"][k] for k in ("duration", "output_dt")}, "cases": cases})
    return _run(study)


def _run(study) -> dict:
    sc = study.scenario()
    f_lim = 0.25 * study.parameters.static_state()["strut_load"]
    out = {}
    for name, _, gear in study.built["cases"]:
        result = run_case(sc, gear)
        metrics = case_metrics(sc, result, study.parameters, study.name, "compare", gear)
        j = B.objective_terms(result.columns, sc.grid.output_dt, B.Weights(), f_lim)["total"]
        share = gear.sampled.record().get("clip_share") if gear.sampled is not None else None
        out[name] = (j, metrics, share)
    return out


def _check(out: dict, flat_end: bool = True):
    j_passive = out["passive"][0]
    for name, (j, metrics, share) in out.items():
        if name == "passive":
            continue
        assert j < j_passive, (name, j, j_passive)
        assert metrics["stability"]["accepted"], (name, metrics["stability"]["reasons"])
        offsets = metrics["stability"]["end_offset"]["strut"]
        if flat_end or share is not None:
            assert max(abs(v) for v in offsets.values()) < 1e-3, (name, offsets)
        if share is not None:  # the LQR's: the MPC keeps the limit as a constraint
            assert max(share[g] for g in GEARS) <= CLIP_SHARE_LIMIT, (name, share)


def test_lqr_on_the_main_jobs_bump_case():
    _check(_cases("paper_reproduction", "bump"))


@pytest.mark.parametrize("stem", ["mpc_bump", "mpc_random"])
def test_lqr_on_the_mpc_studies(stem):
    _check(_cases(stem), flat_end=stem != "mpc_random")


def test_the_random_studys_force_weight_is_the_smallest_of_the_rules_grid():
    """mpc_random's LQR weight is 0.315²·10^(1/4): k = 1 keeps the clip share ≤ 5 %, k = 0 does not."""
    data = yaml.safe_load((STUDIES / "mpc_random.yaml").read_text())
    (lqr,) = [c for c in data["cases"] if c["gear"]["type"] == "lqr"]
    assert lqr["gear"]["weight_force"] == pytest.approx(L.BRYSON_FORCE_WEIGHT * 10 ** 0.25, rel=1e-4)
    study = load_study({"name": "lqr_rule", "kind": "compare", "aircraft": data["aircraft"], "runway": data["runway"],
                        "simulation": data["simulation"],
                        "cases": [{"name": "k0", "gear": {"type": "lqr"}}, {"name": "k1", "gear": lqr["gear"]}]})
    out = _run(study)
    assert max(out["k0"][2].values()) > CLIP_SHARE_LIMIT >= max(out["k1"][2].values())


def test_the_random_studys_mpcs_take_brysons_strut_weight_and_return():
    """mpc_random's MPCs set no strut weight (Bryson's default, k = 0 of the rule): with the exact
    LQR's deviation state and cost their records return — accepted by the verdict, the struts
    ending within its end limit (measured: 1.7 and 1.4 mm off against ≈ 3.9 mm; the lifted,
    absolute model ended 5.9 mm off and needed 4× Bryson's weight)."""
    data = yaml.safe_load((STUDIES / "mpc_random.yaml").read_text())
    mpcs = [c for c in data["cases"] if c["gear"]["type"] == "mpc"]
    assert len(mpcs) == 2 and all("weight_strut" not in c["gear"] and "model" not in c["gear"] for c in mpcs)
    study = load_study({"name": "mpc_rule", "kind": "compare", "aircraft": data["aircraft"], "runway": data["runway"],
                        "simulation": data["simulation"], "cases": mpcs})
    out = _run(study)
    for case in mpcs:
        stability = out[case["name"]][1]["stability"]
        assert stability["accepted"], (case["name"], stability["reasons"])
        signals = stability["return_to_equilibrium"]["signals"]
        assert all(abs(v["offset"]) <= v["limit"] for k, v in signals.items() if k.startswith("strut_"))
