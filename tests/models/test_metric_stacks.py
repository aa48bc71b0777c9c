"""The metrics of K records computed in one batch (models.metrics.RecordStack, the `*_rows` and
`*_stack` forms; activegear.scenario.case_metrics_batch) are, case by case, the numbers of each
case computed alone: every reduction runs row by row, so the floats are identical, except the end
window's mean and slope (one matrix product for all rows), held to the round-off of a sum of the
window's samples."""
import numpy as np
import pytest

from activegear.loader import load_study
from activegear.scenario import case_metrics, case_metrics_batch, run_case
from activegear.models.metrics import RecordStack

BASE = {"kind": "simulate", "gear": {"type": "passive"}, "simulation": {"duration": 4.0},
        "runway": {"type": "paper_bumps", "bumps": [{"gear": "nose", "height": 0.02, "start": 0.3, "duration": 0.2},
                                                     {"gear": "left", "height": 0.015, "start": 1.2, "duration": 0.3}]}}
KS = [2.5e5, 4.08e5, 7.0e5]


def _leaves(value, path=""):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, f"{path}.{k}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{path}[{i}]")
    elif isinstance(value, np.ndarray):
        yield from _leaves(value.tolist(), path)
    else:
        yield path, value


@pytest.fixture(scope="module")
def cases():
    studies = [load_study(BASE, overrides={"aircraft.overrides.ks2": k, "aircraft.overrides.cs3": 3e5 + k},
                          base_dir=".") for k in KS]
    results = [run_case(s.scenario(), s.built["gear"]) for s in studies]
    return studies, results


def test_a_batch_gives_each_case_its_own_numbers(cases):
    studies, results = cases
    alone = [case_metrics(s.scenario(), r, s.parameters, "x", "simulate", s.built["gear"])
             for s, r in zip(studies, results)]
    batch = case_metrics_batch(studies[0].scenario(), results, [s.parameters for s in studies], "x", "simulate",
                               [s.built["gear"] for s in studies])
    assert len(batch) == len(alone)
    n_end = int(np.count_nonzero(results[0].t >= results[0].t[-1] - 0.8 - 1e-12))
    for k, (one, many) in enumerate(zip(alone, batch)):
        a, b = dict(_leaves(one)), dict(_leaves(many))
        assert a.keys() == b.keys()
        for path, value in a.items():
            if "solver" in path:
                continue
            if path.startswith(".stability") and ("offset" in path or "drift_rate" in path):
                # a mean and a slope over the window's n samples: each a sum, its order may differ
                scale = max(np.max(np.abs(results[k][c])) for c in results[k].columns if c.startswith("strut_")) + \
                    np.max(np.abs(results[k]["bounce"]))
                assert abs(b[path] - value) <= n_end * np.finfo(float).eps * scale / 0.8, path
            else:
                assert b[path] == value, (k, path)
    # the cases differ (a batch that mixed its rows would not be caught otherwise)
    assert len({m["comfort"]["total"]["a_v"] for m in batch}) == len(KS)


def test_a_stack_needs_one_time_grid(cases):
    _, results = cases
    short = type(results[0])(results[0].t[:-1], {k: v[:-1] for k, v in results[0].columns.items()})
    with pytest.raises(ValueError, match="one time grid"):
        RecordStack([results[0], short])


@pytest.mark.parametrize("n", [300, 1000, 1001, 4000])
def test_the_rows_mtvv_is_the_running_rms_formula(n):
    """axis_metrics_rows' running sums by slices against comfort.running_rms (index arrays), for a
    record shorter than τ = 1 s, exactly τ, one sample more, and longer (1 ms sampling)."""
    from activegear.models import comfort as C

    rng = np.random.default_rng(n)
    x = rng.standard_normal((2, n))
    rows = C.axis_metrics_rows("z", x, 1e-3)
    for k in range(2):
        weighted = C.weight_signal("Wk", x[k], 1e-3)
        assert rows[k]["mtvv"] == C.mtvv(weighted, 1e-3)
        assert rows[k]["vdv"] == C.vdv(weighted, 1e-3) and rows[k]["a_w"] == C.weighted_rms(weighted)
