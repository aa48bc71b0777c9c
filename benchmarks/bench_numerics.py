"""The run-time numerics against their alternatives, side by side in one process: the comfort
weighting (scipy.signal.sosfilt against the pure-Python biquad loop the project used to carry),
the balanced matrix exponential of the exact path's step generator (SciPy's expm and gebal against
a NumPy Padé-13 and a Python Parlett–Reinsch loop), the Lyapunov solve of the exact-cost model
(SciPy's Bartels–Stewart, balanced, against the dense Kronecker solve), and the Riccati solve of
the exact LQR (the project's doubling, optimize.lqr.solve_dare, against scipy.linalg.solve_discrete_are).
The retired hand-written versions live here only, to keep the decision measurable.

Run from the repository root:  python -m benchmarks.bench_numerics [--repeats N]
Prints JSON: best and median seconds of each, the ratio alternative/project, and the largest
difference between the two results relative to the largest entry (or the residual of each, for the
equations).
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import scipy.linalg as sla

from activegear.models import comfort, exact
from activegear.models.discretise import balanced_expm, lyapunov
from activegear.models.parameters import load_parameters
from activegear.models.simulation import passive_system
from activegear.optimize import exact_cost, laws
from activegear.optimize.lqr import MpcWeights, exact_lqr, solve_dare


def python_sosfilt(sections, x):
    """The retired pure-Python direct form II transposed cascade."""
    y = x.tolist()
    for b0, b1, b2, _, a1, a2 in sections.tolist():
        z1 = z2 = 0.0
        for i, xi in enumerate(y):
            yi = b0 * xi + z1
            z1 = b1 * xi - a1 * yi + z2
            z2 = b2 * xi - a2 * yi
            y[i] = yi
    return np.array(y)


_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)


def numpy_expm(a):
    """The retired NumPy scaling-and-squaring with the degree-13 Padé approximant (Higham 2005)."""
    norm = np.linalg.norm(a, 1)
    s = max(0, int(np.ceil(np.log2(norm / 5.371920351148152)))) if norm > 5.371920351148152 else 0
    a = a / 2.0 ** s
    b, eye = _PADE13, np.eye(a.shape[0])
    a2 = a @ a
    a4, a6 = a2 @ a2, a2 @ a2 @ a2
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * eye)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * eye
    r = np.linalg.solve(v - u, v + u)
    for _ in range(s):
        r = r @ r
    return r


def python_balance(matrix, sweeps=100):
    """The retired Python Parlett–Reinsch loop (gebal's scaling, no permutations)."""
    a = np.array(matrix, dtype=float)
    d = np.ones(a.shape[0])
    off = ~np.eye(a.shape[0], dtype=bool)
    for _ in range(sweeps):
        converged = True
        for i in range(a.shape[0]):
            c, r = np.abs(a[:, i][off[:, i]]).sum(), np.abs(a[i, :][off[i, :]]).sum()
            if c == 0.0 or r == 0.0:
                continue
            total, f = c + r, 1.0
            while c < r / 2.0:
                f, c, r = f * 2.0, c * 2.0, r / 2.0
            while c > r * 2.0:
                f, c, r = f / 2.0, c / 2.0, r * 2.0
            if c + r < 0.95 * total:
                converged = False
                d[i] *= f
                a[:, i] *= f
                a[i, :] /= f
        if converged:
            break
    return d


def retired_balanced_expm(m):
    d = python_balance(m)
    return numpy_expm(m * d[None, :] / d[:, None]) * d[:, None] / d[None, :]


def kronecker_lyapunov(a, q):
    """The retired dense solve of (I ⊗ A + A ⊗ I) vec P = −vec Q."""
    n = a.shape[0]
    k = np.kron(np.eye(n), a) + np.kron(a, np.eye(n))
    p = np.linalg.solve(k, -q.ravel(order="F")).reshape((n, n), order="F")
    return 0.5 * (p + p.T)


def timed(call, repeats):
    call()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return {"best_s": min(times), "median_s": statistics.median(times)}


def pair(name, project, alternative, repeats, compare):
    a, b = timed(project, repeats), timed(alternative, max(3, repeats // 4))
    return {"project": a, "alternative": b, "alternative_over_project_best": b["best_s"] / a["best_s"],
            **compare(project(), alternative())}


def rel_diff(x, y):
    return {"max_difference_of_largest": float(np.abs(x - y).max() / np.abs(y).max())}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=40)
    args = parser.parse_args(argv)
    aircraft = load_parameters()
    p = aircraft.vector()
    out = {"sizes": {}}
    x = np.random.default_rng(0).normal(size=10_001)  # a 10-s record at 1 ms
    sections = comfort.sos("Wk", 0.001)
    out["comfort_weighting_Wk_10001_samples"] = pair(
        "sosfilt", lambda: comfort.weight_signal("Wk", x, 0.001), lambda: python_sosfilt(sections, x),
        args.repeats, rel_diff)
    terms = exact.affine_terms(passive_system(), p)
    generator = exact.step_generator(terms, 0.001)
    out["sizes"]["step_generator"] = generator.shape[0]
    out["balanced_expm_step_generator"] = pair(
        "expm", lambda: balanced_expm(generator), lambda: retired_balanced_expm(generator), args.repeats, rel_diff)
    weights = MpcWeights(strut=laws.bryson_strut_weight(aircraft), force=laws.BRYSON_FORCE_WEIGHT)
    reach = 0.25 * aircraft.static_state()["strut_load"]
    model = exact_cost.continuous_model(p, weights, reach)
    a_t = model.A.T  # the tail's Aᵀ P + P A + Q = 0 is A' P + P A'ᵀ + Q with A' = Aᵀ
    q = sum(model.rows[t][0].T @ model.rows[t][0] for t in exact_cost.TERMS)
    out["sizes"]["exact_cost_states"] = a_t.shape[0]

    def residuals(pp, pk):
        size = np.abs(a_t).max() * np.abs(pk).max()
        return {"residual_project": float(np.abs(a_t @ pp + pp @ a_t.T + q).max() / size),
                "residual_alternative": float(np.abs(a_t @ pk + pk @ a_t.T + q).max() / size),
                **rel_diff(pp, pk)}
    out["lyapunov_exact_cost_tail"] = pair("lyapunov", lambda: lyapunov(a_t, q), lambda: kronecker_lyapunov(a_t, q),
                                           max(3, args.repeats // 4), residuals)
    sol = exact_lqr(p, 0.01, weights, reach)
    c = sol.cost
    args_dare = (c["A"], c["B"], c["Q"], c["R"], c["N"])
    out["sizes"]["lqr_states"] = c["A"].shape[0]

    def dare_residuals(pp, ps):
        a, b, qq, r, s = args_dare

        def res(x):
            k = np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a + s.T)
            return float(np.abs(a.T @ x @ a - (a.T @ x @ b + s) @ k + qq - x).max() / np.abs(x).max())
        return {"residual_project": res(pp), "residual_alternative": res(ps), **rel_diff(pp, ps)}
    out["riccati_exact_lqr"] = pair("dare", lambda: solve_dare(*args_dare),
                                    lambda: sla.solve_discrete_are(c["A"], c["B"], c["Q"], c["R"], s=c["N"]),
                                    args.repeats, dare_residuals)
    out["note"] = ("project: what activegear runs; alternative: the retired hand-written version (or, for the "
                   "Riccati solve, SciPy's). The project keeps its own doubling only because it wins here.")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
