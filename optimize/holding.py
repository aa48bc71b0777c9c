"""What holds an optimum: the decisions at a bound and the constraints at their limit after an
IPOPT solve, each with its multiplier and the objective's derivative, in physical units. Typed
records (models.records.Record, a unit per field), no wording and no I/O (the app layer words them: activegear/optimization.py).

Conventions (CasADi's nlpsol, verified in tests/optimize/test_holding.py):
- nlpsol's `lam_x`, `lam_g` are the multipliers of the problem as CasADi states it, i.e. of the
  objective J as given, *not* of IPOPT's internally scaled one (obj_scaling_factor is undone: the
  same multipliers for factors 1e-3, 1 and 1e3). Stationarity reads ∇_z J + lam_x + J_gᵀ lam_g = 0,
  lam_x < 0 at an active lower bound, > 0 at an upper one, lam_g > 0 at an active g ≤ ubg.
- The NLP's variable is z = value / scale, so in the decision's unit ∂J/∂value = (∂J/∂z) / scale and
  the bound's multiplier is μ = side · lam_x / scale (side = −1 lower, +1 upper): μ ≥ 0 at a KKT point,
  the rate at which the optimal J falls per unit of the bound relaxed (J's unit per decision unit).
  With no active constraint, ∂J/∂value = −side · μ.
- A constraint g ≤ limit (in g's own unit) has μ = lam_g: J falls by μ per unit of the limit relaxed.

A bound is *active* when the decision is within BOUND_TOL of it in z (i.e. BOUND_TOL of the
decision's scale); a constraint when its value is within CONSTRAINT_TOL[name] of its limit. An
active bound is classified:
    "physical limit"  the study names it as one (a reason is given);
    "limiting"        otherwise, when μ exceeds the stationarity IPOPT guaranteed (`flat`): the
                      objective still falls beyond it, so the point is bound-limited;
    "flat"            otherwise: at the bound, but J does not fall beyond it to IPOPT's tolerance;
    "not stationary"  μ below −`flat`: J falls into the box, the solve ended short of a KKT point.
A constraint at its limit is "holding" when its term in the stationarity, max |μ ∂g/∂z|, exceeds
`flat` (without ∂g/∂z: when μ > 0), else "flat".
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activegear.models.records import NOT_A_QUANTITY, Record, quantity

# In z (order one by construction: each decision's scale is its study value or a hundredth of its
# range): IPOPT ends an interior-point distance mu/μ inside a bound (mu ≈ tol/10 at the end, and
# bound_relax_factor 1e-8 lets it a hair outside), 1e-9–1e-6 on these problems; 1e-4 of the scale
# is far above that and far below any move the report would call a change.
BOUND_TOL = 1e-4
# Per constraint, in its unit: a thousandth of optimize.nlp.NEAR (the margin under which a constraint
# enters the NLP at all): stroke and tyre fractions 1e-4, end offset 5e-7 m, spectral abscissa 1e-4 1/s.
CONSTRAINT_TOL = {"stroke": 1e-4, "tyre_contact": 1e-4, "valve": 1e-4, "end_offset": 5e-7, "stability": 1e-4}
DEFAULT_CONSTRAINT_TOL = 1e-4
# The constraints' units (optimize.objectives.CONSTRAINTS, and nlp's spectral abscissa).
CONSTRAINT_UNITS = {"stroke": "", "tyre_contact": "", "valve": "", "end_offset": "m", "stability": "1/s"}

# A field in the unit the record's own `unit` field names (optimize.records.OWN_UNIT).
OWN_UNIT = "unit of the record's `unit` field"

PHYSICAL, LIMITING, FLAT, HOLDING, NOT_STATIONARY = "physical limit", "limiting", "flat", "holding", "not stationary"


@dataclass(frozen=True)
class Holding(Record):
    """One active item. `kind` "bound" (a decision at its bound) or "constraint"; `name` the
    decision's or constraint's; `side` "lower" (value ≥ limit) or "upper" (value ≤ limit); `value`
    and `limit` in the decision's unit `unit` (a constraint: its own unit); `multiplier` μ (J's unit
    per unit of `limit`; ≥ 0 at a KKT point); `gradient` ∂J/∂value at the point (a bound; None for a
    constraint); `classification` (module docstring); `reason` the study's, for a physical limit."""

    kind: str = quantity(NOT_A_QUANTITY, "bound or constraint")
    name: str = quantity(NOT_A_QUANTITY, "the decision's or constraint's name")
    side: str = quantity(NOT_A_QUANTITY, "lower (value ≥ limit) or upper (value ≤ limit)")
    value: float = quantity(OWN_UNIT, "in `unit`")
    limit: float = quantity(OWN_UNIT, "in `unit`")
    multiplier: float = quantity("J's unit per `unit`", "μ: the rate J falls per unit of the limit relaxed")
    gradient: float | None = quantity("J's unit per `unit`", "∂J/∂value (a bound; None for a constraint)")
    classification: str = quantity(NOT_A_QUANTITY, "physical limit, limiting, flat, holding, not stationary")
    reason: str | None = quantity(NOT_A_QUANTITY, "the study's, for a physical limit", default=None)
    unit: str = quantity(NOT_A_QUANTITY, "the unit of value and limit", default="")

    def record(self) -> dict:
        return self.to_dict()


def flat_threshold(tol: float, obj_scaling: float = 1.0) -> float:
    """The multiplier in z below which a bound is flat: IPOPT's stationarity tolerance `tol` is on the
    scaled objective obj_scaling·J, so in J per unit of z it is tol / obj_scaling."""
    return float(tol) / float(obj_scaling or 1.0)


def stationarity_tolerance(ipopt: dict, status: str) -> float:
    """The stationarity IPOPT guaranteed on its scaled problem: `tol` when it solved to it, else
    `acceptable_tol` (Solved_To_Acceptable_Level, or a failed solve: the looser one); IPOPT's own
    defaults (1e-8, 1e-6) where the options do not set them."""
    return float(ipopt.get("tol", 1e-8) if status == "Solve_Succeeded" else ipopt.get("acceptable_tol", 1e-6))


def active_set(names, units, values, lower, upper, scale, gradient_z, lam_x, constraint_names=(), g=(), limits=(),
               lam_g=(), reasons=None, flat_z: float = 0.0, constraint_gradients_z=None) -> tuple:
    """The Holding records of one solution. Decisions: `names`, `units`, their `values` (physical),
    `lower`/`upper` bounds (physical), `scale` (value = z·scale), ∂J/∂z `gradient_z` and nlpsol's
    `lam_x` (both in z). Constraints: `constraint_names`, values `g`, `limits` (each g ≤ limit) and
    nlpsol's `lam_g` per constraint (0 for one left out of the NLP). `reasons`: {decision: {side:
    reason}} of the bounds the study calls physical limits. `flat_z`: the multiplier in z below which
    a bound or constraint is flat (flat_threshold); `constraint_gradients_z`: {constraint: ∂g/∂z}, for
    the constraints at their limit (without it a constraint at its limit holds when its μ > 0)."""
    values, lower, upper, scale = (np.asarray(a, float).ravel() for a in (values, lower, upper, scale))
    gradient_z, lam_x = np.asarray(gradient_z, float).ravel(), np.asarray(lam_x, float).ravel()
    reasons = reasons or {}
    out = []
    for i, name in enumerate(names):
        z, s = values[i] / scale[i], scale[i]
        for side, bound, sign in (("lower", lower[i], -1.0), ("upper", upper[i], 1.0)):
            if not np.isfinite(bound) or abs(z - bound / s) > BOUND_TOL * max(1.0, abs(bound / s)):
                continue
            mu_z = sign * lam_x[i]
            reason = (reasons.get(name) or {}).get(side)
            kind = PHYSICAL if reason else (LIMITING if mu_z > flat_z else NOT_STATIONARY if mu_z < -flat_z else FLAT)
            out.append(Holding("bound", name, side, float(values[i]), float(bound), float(mu_z / s),
                               float(gradient_z[i] / s), kind, reason, units[i] if units else ""))
    for name, value, limit, lam in zip(constraint_names, g, limits, lam_g):
        tol = CONSTRAINT_TOL.get(name, DEFAULT_CONSTRAINT_TOL)
        if np.isfinite(limit) and value >= limit - tol:
            gradient = (constraint_gradients_z or {}).get(name)
            term = lam * np.max(np.abs(gradient)) if gradient is not None and np.size(gradient) else lam
            threshold = flat_z if gradient is not None else 0.0
            out.append(Holding("constraint", name, "upper", float(value), float(limit), float(lam), None,
                               HOLDING if term > threshold else FLAT, None, CONSTRAINT_UNITS.get(name, "")))
    return tuple(out)


def bound_limited(items) -> bool:
    """True when some bound is limiting (not a physical limit, the objective still falls beyond it)."""
    return any((h.kind if isinstance(h, Holding) else h["kind"]) == "bound"
               and (h.classification if isinstance(h, Holding) else h["classification"]) == LIMITING for h in items)
