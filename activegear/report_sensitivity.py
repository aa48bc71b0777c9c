"""report.md, sensitivity.csv and figures of the `sensitivity` kind: the elasticities table and
tornado chart (local), or the Sobol indices / Morris measures with their confidence intervals and a
bar chart per metric (global), the rejected samples, and the study's own point (its record and the
gap between the fixed path the sensitivities differentiate and the study's integrator). Reads the
in-memory result only; no physics."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from activegear.optimize.objectives import METRICS

from . import roundoff
from .report import _save, image, record_section, stability_section, subplots, table

CSV_COLUMNS = {
    "local": ["metric", "parameter", "value", "metric_value", "derivative", "elasticity", "how"],
    "sobol": ["metric", "parameter", "lower", "upper", "S1", "S1_conf", "ST", "ST_conf"],
    "morris": ["metric", "parameter", "lower", "upper", "mu", "mu_star", "mu_star_conf", "sigma"],
}


def _g(value, digits: int = 4) -> str:
    return "–" if value is None or (isinstance(value, float) and not np.isfinite(value)) else f"{value:.{digits}g}"


def write_csv(path: Path, method: str, rows: list) -> None:
    columns = CSV_COLUMNS[method]
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([row[c] if isinstance(row[c], str) else repr(float(row[c])) for c in columns])


def write_units(path: Path, s: dict) -> None:
    """sensitivity.units.json beside sensitivity.csv (docs/results.md §4): the units of the columns
    that keep one unit, and those of each metric and parameter for the columns whose unit is the
    row's (`unit_columns`: value, lower, upper in the parameter's; metric_value in the metric's;
    derivative in the metric's over the parameter's)."""
    from activegear.models.records import sensitivity_units
    from activegear.optimize.objectives import METRICS

    from .formats import units_path, write_json

    known = sensitivity_units(s, {m: METRICS[m].unit for m in METRICS}, CSV_COLUMNS[s["method"]])
    write_json(units_path(path), {"file": path.name, "columns": known["columns"], "unit_columns": known["unit_columns"],
                                  "metrics": known["metrics"], "parameters": known["parameters"]})


def tornado(out: Path, s: dict) -> str | None:
    """One horizontal bar chart of elasticities per metric, largest |elasticity| on top."""
    metrics = s["metrics"]
    fig, axes = subplots(1, len(metrics), figsize=(3.6 * len(metrics) + 1.2, 0.28 * len(s["parameters"]) + 1.4),
                             squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        e = s["elasticities"][metric]
        names = sorted(e, key=lambda n: abs(e[n]) if np.isfinite(e[n]) else -1)
        values = [e[n] for n in names]
        ax.barh(range(len(names)), values, color=["tab:red" if v > 0 else "tab:blue" for v in values])
        ax.set_yticks(range(len(names)), names, fontsize=8)
        ax.axvline(0, color="k", lw=0.6)
        ax.set(xlabel="elasticity (p/m)·∂m/∂p", title=metric)
        ax.grid(axis="x", alpha=0.3)
    return _save(fig, out / "figures" / "tornado.png", layout="tight")


def bars(out: Path, s: dict) -> dict:
    """{metric: figure}: S1 and ST (sobol) or μ* (morris) per parameter with their confidence intervals."""
    figures = {}
    names = s["parameters"]
    x = np.arange(len(names))
    for metric, table_ in s["indices"].items():
        fig, ax = subplots(figsize=(1.0 * len(names) + 2.5, 3.2))
        if s["method"] == "sobol":
            for shift, key, label in ((-0.2, "S1", "first order S1"), (0.2, "ST", "total ST")):
                ax.bar(x + shift, [table_[n][key] for n in names], 0.4, yerr=[table_[n][f"{key}_conf"] for n in names],
                       capsize=3, label=label)
            ax.set(ylabel="Sobol index", title=f"{metric}: Sobol indices ({100 * s['confidence']:g} % CI)")
            ax.legend(fontsize=8)
        else:
            ax.bar(x, [table_[n]["mu_star"] for n in names], 0.6, yerr=[table_[n]["mu_star_conf"] for n in names],
                   capsize=3, label="μ*")
            ax.plot(x, [table_[n]["sigma"] for n in names], "ko", label="σ")
            ax.set(ylabel=f"Morris μ*, σ ({METRICS[metric].unit})", title=f"{metric}: Morris screening "
                                                                   f"({100 * s['confidence']:g} % CI of μ*)")
            ax.legend(fontsize=8)
        ax.set_xticks(x, names)
        ax.axhline(0, color="k", lw=0.6)
        ax.grid(axis="y", alpha=0.3)
        figures[metric] = _save(fig, out / "figures" / f"{s['method']}_{metric}.png", layout="tight")
    return figures


def write(out: Path, study: dict, metrics: dict, case) -> None:
    s = metrics["sensitivity"]
    method = s["method"]
    write_csv(out / "sensitivity.csv", method, s["rows"])
    write_units(out / "sensitivity.csv", s)
    nominal = s["nominal"]
    parts = [f"# {study['name']}", "", study.get("description") or "", ""]
    rows = [[m, _g(nominal["fixed_path_metrics"][m], 6), _g(nominal["metrics"][m], 6),
             _g(nominal["relative_gap"][m], 3)] for m in s["metrics"]]
    gap = ["## The study's point", "",
           f"The sensitivities differentiate the fixed-path record (classic RK4, step ≤ "
           f"{study['simulation']['max_step']:g} s) that the NLP uses; the study's own integrator "
           f"({nominal['integrator']}) gives:", "",
           table(["metric", "fixed path", nominal["integrator"], "relative gap"], rows), ""]
    if method == "local":
        how = s["how"]
        parts += ["Local sensitivities at the study's point: ∂m/∂p by reverse-mode AD through the fixed path "
                  "(one adjoint sweep per metric), shown as elasticities (p/m)·∂m/∂p: the % change of the metric "
                  "per % change of the parameter. Speed acts through the runway input: ∂m/∂c from the same sweep "
                  "times the input's exact derivative ∂c/∂V (docs/sensitivity.md).", "",
                  f"Loop at the study's point: spectral abscissa {_g(s['spectral_abscissa'])} 1/s — "
                  + ("stable." if s["stable"] else "**UNSTABLE: the sensitivities describe no usable result.**"), "",
                  "## Elasticities", ""]
        header = ["parameter", "value", *s["metrics"], "how"]
        ordered = sorted(s["parameters"], key=lambda n: -max(abs(s["elasticities"][m][n]) for m in s["metrics"]
                                                             if np.isfinite(s["elasticities"][m][n])) if any(
            np.isfinite(s["elasticities"][m][n]) for m in s["metrics"]) else 0)
        scale = {m: roundoff.scale_of(s["elasticities"][m].values()) for m in s["metrics"]}
        rows = [[n, _g(s["values"][n], 5), *[_g(roundoff.clean(s["elasticities"][m][n], scale[m])) for m in s["metrics"]],
                 how[n]] for n in ordered]
        parts += [table(header, rows), "",
                  "Entries ≤ 1e-9 × the column's largest are round-off, shown as 0 (a parameter the metric cannot "
                  "depend on by symmetry, e.g. Ixx for bounce and pitch while d = e). Full values in sensitivity.csv.", "",
                  "Metric values at the point (fixed path): " + ", ".join(
                      f"{m} = {_g(v, 6)}" for m, v in s["metric_values"].items()) + ".", ""]
        parts += image("tornado chart of the elasticities", tornado(out, s), "## Tornado chart")
    else:
        what = ("first-order (S1) and total (ST) Sobol indices, Saltelli sampling and estimators of SALib"
                if method == "sobol" else f"Morris screening (μ*: mean |elementary effect|, σ its spread), "
                                          f"{s.get('levels')} levels, SALib")
        parts += [f"Global sensitivities: {what}; {s['cases']} cases (N = {s['samples']}, seed {s['seed']}) "
                  f"evaluated by one batched Function in {s['evaluation_wall_s']:.1f} s of wall time "
                  f"({s['cases_per_s']:.0f} cases/s); confidence intervals at {100 * s['confidence']:g} %.", "",
                  "## Bounds", "", table(["parameter", "lower", "upper"],
                                         [[n, _g(lo, 5), _g(hi, 5)] for n, (lo, hi) in s["bounds"].items()]), "",
                  "## Stability of the samples", "",
                  f"{s['rejected']} of {s['cases']} samples rejected (unstable loop at equilibrium or a non-finite "
                  f"metric); the largest spectral abscissa over the samples is "
                  f"{_g(s['largest_spectral_abscissa'])} 1/s.", ""]
        if s["rejected"]:
            rows = [[r["case"], r["reason"], ", ".join(f"{k} {_g(v)}" for k, v in r["values"].items())]
                    for r in s["rejected_cases"]]
            parts += [table(["sample", "reason", "values"], rows), "",
                      "**No indices: a rejected sample has no metric to attribute.** Narrow the bounds.", ""]
        figures = bars(out, s)
        for metric, table_ in s["indices"].items():
            lo, hi = s["metric_range"][metric]
            if method == "sobol":
                rows = [[n, _g(v["S1"], 3), f"± {_g(v['S1_conf'], 2)}", _g(v["ST"], 3), f"± {_g(v['ST_conf'], 2)}"]
                        for n, v in table_.items()]
                header = ["parameter", "S1", "S1 CI", "ST", "ST CI"]
            else:
                rows = [[n, _g(v["mu_star"], 3), f"± {_g(v['mu_star_conf'], 2)}", _g(v["mu"], 3), _g(v["sigma"], 3)]
                        for n, v in table_.items()]
                header = ["parameter", "μ*", "μ* CI", "μ", "σ"]
            parts += [f"## {metric}", "", f"Range over the samples: {_g(lo, 5)} … {_g(hi, 5)}.", "",
                      table(header, rows), ""]
            parts += image(f"{metric} indices", figures.get(metric))
    verdict = s["verdict"]
    gap += [f"Stability verdict of the study's record (models.stability): "
            + ("accepted." if verdict["stable"] else "**rejected**: " + "; ".join(verdict["reasons"])
               + " — the sensitivities above describe no usable result."), ""]
    parts += gap
    parts += record_section(metrics)
    parts += stability_section({"study": metrics.get("stability")})
    (out / "report.md").write_text("\n".join(parts))
