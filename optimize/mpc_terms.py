"""The MPC's own objective terms (issue 23, item 3): a weighted square of any named output of the
forced plant, or of an ISO 2631 weighted acceleration, added to the built-in cost of optimize.lqr
(MpcWeights) — e.g. the raw pitch acceleration beside the We-weighted one.

A term (`OutputTerm`) is w·(y − y_eq)², y one of OUTPUT_TERM_NAMES, w ≥ 0 in (m/s²)² per unit of y²
(the cost's unit, optimize.exact_cost), y_eq its value at the runway-following equilibrium (the plant
at rest at X r on the runway r under the wheels): in the deviation coordinates of the exact model,
δ = x − X r, the term's row is y − y_eq = C δ + D_ṙ ṙ + D_F F (the forced plant's output rows,
models.exact.affine_terms), linear in the state and inputs, so its integral over a control interval
is exact by Van Loan (optimize.lqr.deviation_interval), with the runway's ramp ṙ and the held force
as the interval's inputs, as the built-in terms are. For an acceleration, a strut deflection or a
force y_eq = 0 (they vanish at rest); for a tyre force it is the static load; for the bounce, pitch,
roll and wheel positions it is the rigid runway-following position. `a_w_bounce`, `a_w_pitch`,
`a_w_roll` are the analogue Wk/We-weighted accelerations (the built-in cost's, without the seated
factor: the built-in term `bounce` is `a_w_bounce` with weight weight_bounce·1.0², `pitch` is
`a_w_pitch` with weight_pitch·0.40², `roll` `a_w_roll` with weight_roll·0.63²).

The terms are carried as extra cost rows of the ContinuousModel (optimize.exact_cost): its `rows`
hold one entry per term, beside the built-in ones, and everything that integrates the rows (the
interval's Q_d, the free response's tail) integrates them too. The exact model only: the lifted
model's cost is a sum over its output samples of OUTPUT_ROWS, which has no row for most outputs.

What not: no constraints (optimize.mpc), no simulation, no file I/O, no study logic; models.* and
optimize.* only.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from activegear.models.controllers.sampled import forced_plant_system
from activegear.models.exact import affine_terms

from .bound import N_PLANT, N_RUNWAY
from .lqr import N_FORCE, ExactLqr, deviation_interval, exact_lqr, exact_step_model, solve_dare

WEIGHTED_OUTPUTS = ("a_w_bounce", "a_w_pitch", "a_w_roll")  # the analogue ISO-weighted accelerations (filters)


def output_term_names(coupling: str = "consistent") -> tuple:
    """Every output a term may name: the forced plant's outputs, then the ISO-weighted accelerations."""
    return tuple(forced_plant_system(coupling).output_names) + WEIGHTED_OUTPUTS


OUTPUT_TERM_NAMES = output_term_names()


@dataclass(frozen=True)
class OutputTerm:
    """w·(y − y_eq)² on the output `output` (OUTPUT_TERM_NAMES), weight w ≥ 0 in (m/s²)² per unit of
    the output² (module docstring)."""

    output: str
    weight: float

    def __post_init__(self):
        if self.output not in OUTPUT_TERM_NAMES:
            raise ValueError(f"objective: unknown output {self.output!r} (allowed: {', '.join(OUTPUT_TERM_NAMES)})")
        w = self.weight
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not np.isfinite(w) or w < 0:
            raise ValueError(f"objective: the weight of {self.output} must be a finite number >= 0, got {w!r}")
        object.__setattr__(self, "weight", float(w))


def as_terms(terms) -> tuple:
    """A tuple of OutputTerm from OutputTerms, {output, weight} mappings or (output, weight) pairs
    (ValueError naming the entry otherwise)."""
    out = []
    for i, term in enumerate(terms or ()):
        if isinstance(term, OutputTerm):
            out.append(term)
        elif isinstance(term, dict):
            unknown = set(term) - {"output", "weight"}
            if unknown or "output" not in term or "weight" not in term:
                raise ValueError(f"objective[{i}]: expected the keys output and weight, got {', '.join(map(str, term))}")
            out.append(OutputTerm(term["output"], term["weight"]))
        elif isinstance(term, (tuple, list)) and len(term) == 2:
            out.append(OutputTerm(*term))
        else:
            raise ValueError(f"objective[{i}]: expected {{output, weight}}, got {term!r}")
    return tuple(out)


def term_rows(model, parameters, terms, coupling: str = "consistent") -> dict:
    """The terms' cost rows (L_z, L_r, L_ṙ, L_v, l) on the ContinuousModel `model` (as its own rows:
    × √w), keyed `term<i>:<output>`: on the absolute state z the row is C x − C X r + D_ṙ ṙ + D_F F,
    zero at the equilibrium z_eq(r); in deviation coordinates C δ + D_ṙ ṙ + D_F F."""
    system = forced_plant_system(coupling)
    t = affine_terms(system, parameters)
    names = list(system.output_names)
    r_cols, v_cols = slice(0, N_RUNWAY), slice(N_RUNWAY, N_RUNWAY + N_FORCE)
    rows = {}
    for i, term in enumerate(as_terms(terms)):
        s = np.sqrt(term.weight)
        l_z, l_r = np.zeros((1, model.n_z)), np.zeros((1, N_RUNWAY))
        l_rd, l_v = np.zeros((1, N_RUNWAY)), np.zeros((1, N_FORCE))
        if term.output in WEIGHTED_OUTPUTS:
            l_z[0] = model.a_w_rows[WEIGHTED_OUTPUTS.index(term.output)]
        else:
            j = names.index(term.output)
            l_z[0, :N_PLANT] = t["C"][j]
            l_r[0] = -t["C"][j] @ model.X
            l_rd[0] = t["D_wdot"][j, r_cols]
            l_v[0] = t["D"][j, v_cols] * model.force_limit
        rows[f"term{i}:{term.output}"] = (s * l_z, s * l_r, s * l_rd, s * l_v, np.zeros(1))
    return rows


def with_terms(model, parameters, terms, coupling: str = "consistent"):
    """The ContinuousModel with the terms' rows beside its own (no terms: the model itself)."""
    terms = as_terms(terms)
    if not terms:
        return model
    return replace(model, rows={**model.rows, **term_rows(model, parameters, terms, coupling)})


def exact_step_with_terms(parameters, output_dt: float, m: int, weights, force_limit, coupling: str = "consistent",
                          terms=()):
    """optimize.lqr.exact_step_model with the terms in its cost: the same model (its output rows G, H,
    J, c do not depend on the weights), the interval's Van Loan cost q_d of every row, and the
    ContinuousModel with the terms' rows (the tail terminal integrates them too)."""
    step = exact_step_model(parameters, output_dt, m, weights, force_limit, coupling)
    terms = as_terms(terms)
    if not terms:
        return step
    model = with_terms(step.continuous, parameters, terms, coupling)
    _, q_d, _ = deviation_interval(model, m * float(output_dt), rate_rows=True)
    return replace(step, q_d=q_d, continuous=model)


def exact_lqr_with_terms(parameters, control_dt: float, weights, force_limit, coupling: str = "consistent",
                         terms=()) -> ExactLqr:
    """optimize.lqr.exact_lqr with the terms in its stage cost (the same construction: the interval's
    Van Loan cost on [δ; v], the state extended by v⁻ with a force-rate weight, the DARE)."""
    base = exact_lqr(parameters, control_dt, weights, force_limit, coupling)
    terms = as_terms(terms)
    if not terms:
        return base
    h = float(control_dt)
    model = with_terms(base.model, parameters, terms, coupling)
    n = model.n_z
    _, q_d, _ = deviation_interval(model, h)
    q, cross, r = q_d[:n, :n], q_d[:n, n:n + N_FORCE], q_d[n:n + N_FORCE, n:n + N_FORCE]
    a, b, br = base.A, base.B_v, base.B_rdot
    if weights.force_rate:  # as exact_lqr: h·w_Ḟ |v − v⁻|², the state carries v⁻ (A, B, B_ṙ already extended)
        wr = h * weights.force_rate
        qq = np.zeros((n + N_FORCE, n + N_FORCE))
        qq[:n, :n] = q
        qq[n:, n:] = wr * np.eye(N_FORCE)
        q, cross, r = qq, np.vstack([cross, -wr * np.eye(N_FORCE)]), r + wr * np.eye(N_FORCE)
    q, r = 0.5 * (q + q.T), 0.5 * (r + r.T)
    p = solve_dare(a, b, q, r, cross)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a + cross.T)
    rho = float(np.max(np.abs(np.linalg.eigvals(a - b @ k))))
    return ExactLqr(h, a, b, br, {"A": a, "B": b, "Q": q, "N": cross, "R": r}, p, k, model.force_limit[:, None] * k,
                    rho, model, n)


def terms_description(terms) -> list:
    """The terms as JSON-able [{output, weight}]."""
    return [{"output": t.output, "weight": t.weight} for t in as_terms(terms)]


__all__ = ["OUTPUT_TERM_NAMES", "WEIGHTED_OUTPUTS", "OutputTerm", "as_terms", "exact_lqr_with_terms",
           "exact_step_with_terms", "output_term_names", "term_rows", "terms_description", "with_terms"]


# -- output bounds: soft constraints on any output of the forced plant (the exact model's rows) ----------------
BOUND_OUTPUT_NAMES = tuple(forced_plant_system("consistent").output_names)


@dataclass(frozen=True)
class OutputBound:
    """lower ≤ y ≤ upper on the plant output `output` (BOUND_OUTPUT_NAMES, its own unit; the absolute
    value, as the strut and tyre rows: a strut deflection from static, a total tyre force), soft at
    the MPC's constraint samples with one slack per bound and stage, in units of `scale` (the
    larger finite side's magnitude, 1 if both are 0), so the slack penalty ρ is per unit of it."""

    output: str
    lower: float = -np.inf
    upper: float = np.inf

    def __post_init__(self):
        if self.output not in BOUND_OUTPUT_NAMES:
            raise ValueError(f"output_bounds: unknown output {self.output!r} (allowed: {', '.join(BOUND_OUTPUT_NAMES)})")
        lo, up = (float(v) for v in (self.lower, self.upper))
        if np.isnan(lo) or np.isnan(up) or lo == np.inf or up == -np.inf:
            raise ValueError(f"output_bounds: the bounds of {self.output} must be numbers, got {self.lower!r}, {self.upper!r}")
        if not (np.isfinite(lo) or np.isfinite(up)):
            raise ValueError(f"output_bounds: {self.output} needs a finite min or max")
        if lo >= up:
            raise ValueError(f"output_bounds: the min of {self.output} must be below its max, got {lo:g} >= {up:g}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", up)

    @property
    def scale(self) -> float:
        sides = [abs(v) for v in (self.lower, self.upper) if np.isfinite(v) and v != 0]
        return max(sides) if sides else 1.0


def as_bounds(bounds) -> tuple:
    """A tuple of OutputBound from OutputBounds, {output, min, max} mappings (min or max may be
    missing or None) or (output, min, max) triples."""
    out = []
    for i, b in enumerate(bounds or ()):
        if isinstance(b, OutputBound):
            out.append(b)
        elif isinstance(b, dict):
            unknown = set(b) - {"output", "min", "max"}
            if unknown or "output" not in b:
                raise ValueError(f"output_bounds[{i}]: expected the keys output, min, max, got {', '.join(map(str, b))}")
            lo, up = b.get("min"), b.get("max")
            out.append(OutputBound(b["output"], -np.inf if lo is None else lo, np.inf if up is None else up))
        elif isinstance(b, (tuple, list)) and len(b) == 3:
            out.append(OutputBound(b[0], -np.inf if b[1] is None else b[1], np.inf if b[2] is None else b[2]))
        else:
            raise ValueError(f"output_bounds[{i}]: expected {{output, min, max}}, got {b!r}")
    return tuple(out)


def with_output_rows(step, parameters, bounds, coupling: str = "consistent"):
    """The ExactStep with the bounded outputs' rows appended to its G, H, J, c (after OUTPUT_ROWS, in
    the order of `bounds`), built as its strut and tyre rows are: y = C x + D_r r + D_ṙ ṙ + D_F F + y0 at
    the interval's samples i·output_dt with x = δ(i·output_dt) + X (r + i·output_dt·ṙ), δ from the
    interval's generator's exponential over i·output_dt (optimize.lqr.deviation_generator): exact."""
    from activegear.models.discretise import balanced_expm

    from .lqr import deviation_generator

    bounds = as_bounds(bounds)
    if not bounds:
        return step
    system = forced_plant_system(coupling)
    t = affine_terms(system, parameters)
    names = list(system.output_names)
    idx = [names.index(b.output) for b in bounds]
    c_y, d_r = t["C"][idx], t["D"][idx][:, :N_RUNWAY]
    d_rdot, d_f, y0 = t["D_wdot"][idx][:, :N_RUNWAY], t["D"][idx][:, N_RUNWAY:], t["y0"][idx]
    at_r = c_y @ step.X + d_r
    m, n, dt = step.m, step.n_z, step.output_dt
    g = deviation_generator(step.continuous, m * dt)
    nb = len(bounds)
    G, H = np.zeros((m, nb, n)), np.zeros((m, nb, N_FORCE))
    J, c = np.zeros((m, nb, step.J.shape[2])), np.zeros((m, nb))
    for i in range(m):
        e_i = balanced_expm(g * (i / m)) if i else np.eye(g.shape[0])
        G[i] = c_y @ e_i[:N_PLANT, :n]
        H[i] = c_y @ e_i[:N_PLANT, n:n + N_FORCE] + d_f * step.force_limit[None, :]
        J[i, :, :N_RUNWAY] = at_r
        J[i, :, N_RUNWAY:] = c_y @ e_i[:N_PLANT, n + N_FORCE:] + i * dt * at_r + d_rdot
        c[i] = y0
    return replace(step, G=np.concatenate([step.G, G], axis=1), H=np.concatenate([step.H, H], axis=1),
                   J=np.concatenate([step.J, J], axis=1), c=np.concatenate([step.c, c], axis=1))


def bounds_description(bounds) -> list:
    """The bounds as JSON-able [{output, min, max}] (None: no bound on that side)."""
    return [{"output": b.output, "min": b.lower if np.isfinite(b.lower) else None,
             "max": b.upper if np.isfinite(b.upper) else None} for b in as_bounds(bounds)]


__all__ += ["BOUND_OUTPUT_NAMES", "OutputBound", "as_bounds", "bounds_description", "with_output_rows"]
