"""Wording of the optimal-control bound's comparison in the units users compare (issue 20, item 4):
every case and the bound in a_v (the ISO 2631 point vibration total value, an RMS in m/s²) and the
weighted RMS per axis, each with its change against the reference case, and J beside them labelled
as the mean square it is. The headline reduction is a_v's, never J's. The numbers come from
optimize.bound.comfort_comparison (in optimization.json / metrics.json); no computation here."""
from __future__ import annotations

from activegear.optimize.records import ExactObjective

from .report import table


def _value(x, digits: int = 4) -> str:
    return "–" if x is None else f"{x:.{digits}g}"


def _pct(x) -> str:
    return "–" if x is None else f"{x:+.1f} %"


def headline(comparison: dict) -> str:
    """The sentence that states the bound's reduction: in a_v, against the reference case."""
    ref = comparison["reference_case"]
    cases = comparison["cases"]
    bound, base = cases["bound"], cases[ref]
    change = bound["a_v_change_pct"]
    side = "below" if change is not None and change < 0 else "above"
    return (f"In a_v (ISO 2631 point vibration total value, m/s² RMS) the bound is "
            f"**{abs(change):.1f} % {side} `{ref}`**: a_v {bound['a_v_m_s2']:.4g} against "
            f"{base['a_v_m_s2']:.4g} m/s².")


def comfort_table(comparison: dict, share: bool = True) -> str:
    """One row per case: a_v and its change, a_w,z / a_w,pitch / a_w,roll and their changes, the
    share of the bound's a_v reduction reached (with a bound), and J (mean square) with its change."""
    ref = comparison["reference_case"]
    shares = comparison.get("share_of_bound_a_v_reduction") if share else None
    header = ["case", "a_v (m/s²)", f"a_v vs {ref}", "a_w,z (m/s²)", "vs " + ref, "a_w,pitch (rad/s²)", "vs " + ref,
              "a_w,roll (rad/s²)", "vs " + ref]
    if shares is not None:
        header.append("share of the bound's a_v reduction")
    header += ["J (mean square, (m/s²)²)", f"J (mean square) vs {ref}"]
    motion = all("pitch_acc_rms_rad_s2" in row for row in comparison["cases"].values())
    if motion:  # what the weightings hardly see: a trade bought with slow motion shows here
        header += ["pitch acc. RMS, unweighted (rad/s²)", "vs " + ref, "largest strut RMS (mm)", "vs " + ref]
    rows = []
    for name, row in comparison["cases"].items():
        cells = [name, _value(row["a_v_m_s2"]), "–" if name == ref else _pct(row["a_v_change_pct"])]
        for axis, key in (("z", "a_w_z_m_s2"), ("pitch", "a_w_pitch_rad_s2"), ("roll", "a_w_roll_rad_s2")):
            cells += [_value(row[key]), "–" if name == ref else _pct(row[f"a_w_{axis}_change_pct"])]
        if shares is not None:
            s = shares.get(name)
            cells.append("–" if name in ("bound", ref) or s is None else f"{100 * s:.0f} %")
        cells += [_value(row["J_mean_square_m2_s4"]), "–" if name == ref else _pct(row["J_mean_square_change_pct"])]
        if motion:
            cells += [_value(row["pitch_acc_rms_rad_s2"]), "–" if name == ref else _pct(row["pitch_acc_rms_rad_s2_change_pct"]),
                      _value(1e3 * row["strut_rms_max_m"], 3), "–" if name == ref else _pct(row["strut_rms_max_m_change_pct"])]
        rows.append(cells)
    return table(header, rows)


def section(comparison: dict) -> list[str]:
    """The headline sentence in a_v, the table, and what J is beside it."""
    parts = []
    if "bound" in comparison["cases"]:
        parts += [headline(comparison), ""]
    parts += [comfort_table(comparison), "",
              "a_v = (Σ (k·a_w)²)^½ over bounce, pitch and roll (k = 1, 0.40 m/rad, 0.63 m/rad) and the weighted "
              "RMS a_w per axis are RMS values, as every other reduction in these reports. J is a mean square "
              "((m/s²)², about a_v² plus the force price): its change is shown for the objective the QP minimises, "
              "not as the comfort reduction."
              + (" The unweighted pitch acceleration and the struts' RMS deflection are beside them: the Wk and We "
                 "weightings hardly see slow motion, so a controller that buys J with quasi-static pitch or strut "
                 "travel shows there." if all("pitch_acc_rms_rad_s2" in r for r in comparison["cases"].values()) else ""),
              ""]
    if "bound" in comparison["cases"]:
        bound = comparison["cases"]["bound"]
        parts[-2] += (f" For the bound: J (mean square) {_pct(bound['J_mean_square_change_pct'])}, "
                      f"a_v {_pct(bound['a_v_change_pct'])}.")
    return parts


def exact_section(exact: dict | None) -> list[str]:
    """The exact J (issue 20 item 4) of the exact bound and of every record, with the tail's share."""
    if not exact:
        return []
    record = ExactObjective.from_dict(exact)
    b = record.bound
    rows = [["bound (exact QP)", b.J, b.J_record, f"{100 * b.tail_share:.2g} %", "–"]]
    rows += [[name, c.J, c.J_record, f"{100 * c.tail_share:.2g} %", c.J_sampled] for name, c in record.cases.items()]
    return ["## Objective J scored exactly ((m/s²)²)", "",
            f"{record.definition}. The bound solved for this J (the exact QP) beside every record scored by it; "
            "J over the record alone and the tail's share of J; J (sampled) the table above's.", "",
            table(["case", "J (exact, with tail)", "J (record only)", "tail share", "J (sampled)"], rows), "",
            ("The exact bound's J is below every record's." if record.bound_not_above else
             "**A record is below the exact bound's J.**"), ""]
