"""The words for what holds an optimisation's point, from optimization.json's `holding` records
(optimize.holding: kind, name, side, value, limit, multiplier, gradient, classification, reason,
unit). Every sentence is built from one record, so a changed record changes its sentence. A point
with a limiting bound is "bound-limited" and is never called an optimum. No physics, no I/O."""
from __future__ import annotations

from dataclasses import fields

from activegear.optimize.holding import FLAT, HOLDING, LIMITING, NOT_STATIONARY, PHYSICAL, Holding, bound_limited

_FIELDS = tuple(f.name for f in fields(Holding))


def as_holding(record) -> Holding:
    """A holding item as its record (optimize.holding.Holding): from optimization.json's dict (its
    `reason` and `unit` may be left out: None and "")."""
    return record if isinstance(record, Holding) else Holding(**{k: record[k] for k in _FIELDS if k in record})


def _g(value, digits: int = 3) -> str:
    return "–" if value is None else f"{value:.{digits}g}"


def is_bound_limited(records) -> bool:
    """True when some bound is limiting: the objective still falls beyond a bound the study does not
    name as a physical limit."""
    return bound_limited(records or ())


def point_word(records) -> str:
    """What the report calls the point the solver ended at: "bound-limited point" or "optimum"."""
    return "bound-limited point" if is_bound_limited(records) else "optimum"


def _relation(record) -> str:
    record = as_holding(record)
    sign = "≥" if record.side == "lower" else "≤"
    return f"{record.name} {sign} {_g(record.limit, 6)}"


def _per(record) -> str:
    record = as_holding(record)
    return f"per {record.unit}" if record.unit else f"per unit of {record.name}"


def sentence(record: dict) -> str:
    """One sentence for one active bound or constraint."""
    record = as_holding(record)
    if record.kind == "constraint":
        if record.classification == FLAT:
            return (f"reaches the constraint {_relation(record)} (value {_g(record.value, 6)}), but its multiplier "
                    f"{_g(record.multiplier)} is within IPOPT's tolerance: it does not hold the point")
        return (f"held by the constraint {_relation(record)} (value {_g(record.value, 6)}, multiplier "
                f"{_g(record.multiplier)}: the objective falls by about that per unit of the limit relaxed)")
    numbers = (f"∂J/∂{record.name} = {_g(record.gradient)} {_per(record)}, multiplier "
               f"{_g(record.multiplier)}")
    if record.classification == PHYSICAL:
        return f"at the bound {_relation(record)}, a physical limit: {record.reason} ({numbers})"
    if record.classification == LIMITING:
        return f"set by the bound {_relation(record)}: the objective still falls beyond it ({numbers})"
    if record.classification == NOT_STATIONARY:
        return (f"at the bound {_relation(record)}, but the objective falls into the box ({numbers}): the solve "
                "ended short of a stationary point")
    return (f"touches the bound {_relation(record)}, but the objective is flat across it to IPOPT's tolerance "
            f"({numbers}): this bound does not hold the point")


def headline(records) -> str:
    """The verdict line above the table."""
    if not records:
        return ("Interior optimum: no decision is at a bound and no constraint at its limit; the objective is "
                "stationary there to IPOPT's tolerance.")
    records = [as_holding(r) for r in records]
    limiting = [_relation(r) for r in records if r.kind == "bound" and r.classification == LIMITING]
    if limiting:
        one = len(limiting) == 1
        return (f"**Bound-limited.** The objective still falls beyond {'the bound' if one else 'the bounds'} "
                f"{', '.join(limiting)}, which the study does not name as {'a physical limit' if one else 'physical limits'} "
                f"(`optimize.limit_reasons`): the decisions below are where {'this bound' if one else 'these bounds'} "
                f"stopped the search, not a minimum of the objective. Widen {'it' if one else 'them'}, or state why "
                f"{'it is' if one else 'they are'} physical.")
    held = [r for r in records if r.classification in (PHYSICAL, HOLDING)]
    if not held:
        return ("Optimum: the objective is stationary there to IPOPT's tolerance; what it touches (below) is flat "
                "across and holds nothing.")
    return "Optimum, held by " + "; ".join(
        ("the physical limit " if r.kind == "bound" else "the constraint ") + _relation(r) for r in held) + "."


def section(records, table, tolerances: dict | None = None, where: str = "the NLP's solution") -> list:
    """The report's "What holds the …" section: headline, table (drawn by `table(header, rows)`, the
    report's), one sentence per active item."""
    point = point_word(records)
    parts = [f"## What holds the {point}", "", headline(records), ""]
    if records:
        records = [as_holding(r) for r in records]
        rows = [[r.kind, r.name, r.side, _g(r.value, 6), _g(r.limit, 6), _g(r.multiplier),
                 _g(r.gradient), r.classification] for r in records]
        parts += [table(["kind", "name", "side", "value", "limit", "multiplier", "∂J/∂value", "classification"], rows),
                  ""]
        parts += [f"- {r.name}: {sentence(r)}." for r in records]
        parts += [""]
    note = (f"Computed on {where}. The multiplier is IPOPT's (nlpsol's lam_x, lam_g) in the decision's unit: "
            "J falls by it per unit of the bound or limit relaxed; ∂J/∂value is the objective's derivative by AD.")
    if tolerances:
        note += (f" A decision is at a bound {tolerances.get('bound', '')}; a bound or constraint is flat when its "
                 f"{tolerances.get('flat', '')}.")
    return parts + [note, ""]
