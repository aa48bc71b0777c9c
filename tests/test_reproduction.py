"""The paper's passive cases, through the shipped studies: Table 4 within 3 % (or the printed
rounding), the README's Table 4 and comfort statements, and the honest statements the report makes
about Table 4's strut column and Table 6 — read from the written report, with the σ-equivalence
checked by rerunning the runway at that σ."""
import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from activegear.cli import main
from activegear.scenario import case_metrics, run_case, seed_spread, strut_travel_evidence, table4_comparison
from activegear.progress import Progress
from activegear.loader import load_study
from activegear.models.reference import TABLE6

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "studies"


@pytest.fixture(scope="module")
def bump_case():
    study = load_study(STUDIES / "paper_bump_passive.yaml")
    result = run_case(study.scenario(), study.built["gear"])
    return study, result, case_metrics(study.scenario(), result, study.parameters, study.name, "simulate")


def test_table4_passive_bounce_within_3_percent_or_rounding(bump_case):
    study, result, metrics = bump_case
    rows = table4_comparison(metrics["windows"])
    assert len(rows) == 6
    for key, row in rows.items():
        assert row["within_tolerance"], (key, row)
    # the tolerance really is 3 % except where the printed rounding is wider (0.012 m, 0.9 m/s²)
    assert rows["bounce_p2p.nose"]["tolerance"] == pytest.approx(0.0005)
    assert rows["bounce_acc_p2p.left"]["tolerance"] == pytest.approx(0.03 * 4.72)


def test_table4_strut_column_is_not_the_strut_deflection(bump_case):
    """docs/model.md §9: the struts deflect a few mm; the paper's column is ≈ 1.9 × its bounce column."""
    study, result, metrics = bump_case
    evidence = strut_travel_evidence(result, study.data["windows"])
    for window, e in evidence.items():
        assert e["strut_deflection_p2p"] < 0.5 * e["paper"]
        assert 1.9 < e["paper_over_paper_bounce"] < 1.95
        assert 0.003 < e["strut_deflection_p2p"] < 0.010  # the bumped gear's strut: 4.1, 5.4, 9.1 mm
    assert all(metrics["windows"][w]["strut_p2p"][g] < 0.012
               for w in ("nose", "right", "left") for g in ("nose", "left", "right"))


def test_bump_case_keeps_tyre_contact_and_settles(bump_case):
    study, result, metrics = bump_case
    assert not any(metrics["lift_off"].values())
    for name, window in metrics["windows"].items():
        assert 0 < window["settling_time"] < window["t"][1] - window["t"][0]


def test_roll_sign_follows_the_bumped_side(bump_case):
    """Roll positive right side up (docs/model.md §1): the right-main bump first rolls right side up."""
    study, result, metrics = bump_case
    in_right = result.window(2.6, 3.0)
    in_left = result.window(5.0, 5.4)
    roll = result["roll"]
    assert roll[in_right][np.argmax(np.abs(roll[in_right]))] > 0
    assert roll[in_left][np.argmax(np.abs(roll[in_left]))] < 0


# ---------------------------------------------------------------- the README's Table 4 and comfort lines

def readme_table4_rows() -> list[tuple[str, str, str, str, str]]:
    """(quantity, window, paper, model, difference) of the README's Table 4 table, as printed."""
    text = (ROOT / "README.md").read_text()
    block = text[text.index("`activegear run studies/paper_bump_passive.yaml`"):]
    rows, quantity = [], None
    for line in block.splitlines()[1:]:
        if not line.startswith("|"):
            if rows:
                break
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == "quantity" or set(cells[0]) <= {"-"} and cells[0]:
            continue
        quantity = cells[0] or quantity
        rows.append((quantity, *cells[1:5]))
    return rows


def half_unit(text: str) -> float:
    return 0.5 * 10.0 ** -(len(text.split(".")[1]) if "." in text else 0)


def test_readme_table4_numbers_are_the_models(bump_case):
    """Every model number of the README's Table 4 is this run's, to the digits printed, and every
    printed difference is (model − paper)/paper of this run (to 0.05 %, its last digit)."""
    _, _, metrics = bump_case
    rows = readme_table4_rows()
    assert len(rows) == 6, rows
    key = {"bounce acceleration (m/s²)": "bounce_acc_p2p", "bounce (m)": "bounce_p2p"}
    for quantity, window, paper, model, difference in rows:
        value = metrics["windows"][window][key[quantity]]
        assert abs(value - float(model)) <= half_unit(model), (quantity, window, model, value)
        number = re.match(r"([+−-][0-9.]+) %", difference)
        if number:  # 'within rounding (…)' for the nose bounce
            printed = float(number.group(1).replace("−", "-"))
            assert abs(100 * (value - float(paper)) / float(paper) - printed) <= 0.05 + 1e-9, (window, difference)


# ISO 2631:1978 vertical fatigue-decreased-proficiency lines (Griffin 1990): flat 4–8 Hz level by
# exposure, ·(4/f)^½ below 4 Hz, ·f/8 above 8 Hz, defined 1–80 Hz.
FLAT_LEVEL = {1: 1.18, 4: 0.53, 8: 0.315, 24: 0.14}


def longest_exposure_below(acceleration, dt) -> int | None:
    """The longest exposure whose line every 1/3-octave band (base ten, centres 10^(n/10) Hz from
    1 to 80 Hz, edges centre·10^(±1/20)) of the record stays below: band power from SciPy's
    periodogram (rectangular window, no detrending), not from models.comfort."""
    f, power = signal.periodogram(acceleration, fs=1.0 / dt, window="boxcar", detrend=False, scaling="spectrum")
    centres = 10.0 ** (np.arange(0, 20) / 10)  # 1 … 79.4 Hz
    bands = np.array([np.sqrt(power[(f >= c / 10 ** 0.05) & (f < c * 10 ** 0.05)].sum()) for c in centres])
    shape = np.where(centres < 4, np.sqrt(4 / centres), np.where(centres > 8, centres / 8, 1.0))
    met = [h for h, level in FLAT_LEVEL.items() if np.all(bands <= level * shape)]
    return max(met) if met else None


def test_readme_comfort_statement(bump_case):
    """README: 'the passive bump case stays below the 8 h fatigue line (as the paper's Fig. 18), the
    PID case too, not below the 24 h line'."""
    study, result, metrics = bump_case
    pid_study = load_study(STUDIES / "paper_bump_passive.yaml", ["gear.type=pid"])
    pid = run_case(pid_study.scenario(), pid_study.built["gear"])
    pid_metrics = case_metrics(pid_study.scenario(), pid, pid_study.parameters, pid_study.name, "simulate")
    for record, case in ((result, metrics), (pid, pid_metrics)):
        independent = longest_exposure_below(record["bounce_acc"], record.t[1] - record.t[0])
        assert independent == 8
        assert case["comfort"]["third_octave"]["longest_exposure_met_h"] == independent
        assert case["comfort"]["third_octave"]["below_fatigue_line"] == {"1h": True, "4h": True, "8h": True,
                                                                        "24h": False}


# ---------------------------------------------------------------- Table 6: what the report says

@pytest.fixture(scope="module")
def random_run(tmp_path_factory):
    """paper_random_passive through the CLI (8 seeds, its own mapping only): metrics.json, report.md."""
    out = tmp_path_factory.mktemp("table6") / "out"
    code = main(["run", str(STUDIES / "paper_random_passive.yaml"), "--out", str(out), "--quiet",
                 "--set", "variability.seeds=8", "--set", "variability.mappings=[]"])
    assert code in (0, 1)  # 1 only if contact were required; it is not in this study
    return json.loads((out / "metrics.json").read_text()), (out / "report.md").read_text()


@pytest.mark.slow
def test_table6_random_case_is_stated_with_its_spread(random_run):
    """The class-E case at σ = 32 mm over-predicts Table 6 by more than the seed spread: the report
    must say 'not reproduced', with the σ that would match — and that σ must be the one at which
    the model, rerun on the same seeds, gives the paper's RMS (the passive model is linear in σ)."""
    metrics, report = random_run
    reproduction = metrics["reproduction"]
    assert reproduction["kind"] == "table6" and reproduction["column"] == "passive"
    spread = metrics["variability"]["summary"]["bounce_acc"]
    assert spread["mean"] - 3 * spread["std"] > TABLE6["passive"]["bounce_acc"]
    assert reproduction["rows"]["suspension_travel"]["model"] < 0.25 * TABLE6["passive"]["suspension_travel"]
    # the report reads the numbers it was given, and gives the verdict they call for
    assert "**The paper's random case is not reproduced at σ = 32 mm.**" in report
    equivalent = reproduction["sigma_equivalent_m"][reproduction["mapping"]]
    stated = re.search(r"point to σ ≈ ([0-9.]+) and ([0-9.]+) mm", report)
    assert stated, "σ-equivalence sentence missing from the report"
    assert float(stated.group(1)) == pytest.approx(1e3 * equivalent["bounce_acc"], abs=0.05)
    assert float(stated.group(2)) == pytest.approx(1e3 * equivalent["bounce"], abs=0.05)
    # the oracle: rerun the same seeds at the stated σ; the seed-mean RMS is then the paper's
    for quantity in ("bounce_acc", "bounce"):
        study = load_study(STUDIES / "paper_random_passive.yaml",
                           ["variability.seeds=8", "variability.mappings=[]", "runway.class=null",
                            f"runway.sigma={equivalent[quantity]!r}"])
        rerun = seed_spread(study.scenario(), study.built["gear"], Progress(quiet=True))
        assert rerun["seeds"] == metrics["variability"]["seeds"]
        assert rerun["summary"][quantity]["mean"] == pytest.approx(TABLE6["passive"][quantity], rel=1e-9)
