"""The matrix functions the linear analyses need, from SciPy: the matrix exponential (and its
balanced form), diagonal balancing, the continuous Lyapunov and Sylvester equations, and the exact discretisation
of ẋ = A x + B u with u held over each step (zero-order hold): x_{k+1} = Φ x_k + Γ u_k, Φ = e^{AΔt},
Γ = ∫₀^Δt e^{Aτ} dτ B, both read off one exponential of [[A, B], [0, 0]]·Δt (Van Loan 1978).

Why SciPy and not our own: benchmarks/bench_numerics.py measures both side by side. On the exact
path's 25-square step generator, scipy.linalg.expm takes 0.09 ms against 0.21 ms for the degree-13
Padé we used to carry, and LAPACK's gebal (scipy.linalg.matrix_balance) 0.1 ms against 3 ms for a
Python Parlett–Reinsch loop; on the 32-state exact-cost model, Bartels–Stewart
(scipy.linalg.solve_continuous_lyapunov) on the balanced matrix takes 0.5 ms against 64 ms for the
dense Kronecker solve, agreeing to 1e-13 of the solution's largest entry.

Why balanced: a loop mixes units (forces of 1e4 N and lags of ms beside displacements of mm:
entries of 1e8 next to 1e-3). The exponential of the balanced matrix needs fewer squarings and keeps
the small entries (on the sky-hook loop with its lag: 7.8e-5 of peak against CVODES unbalanced, 2e-8
balanced), and Bartels–Stewart's residual falls from 1e-7 to 6e-9 of ‖Q‖ on the exact-cost model.

Pure functions of arrays: no CasADi, no I/O. scipy.linalg is imported by each function on first
use (0.4 s), so that `activegear validate` never loads it.
"""
from __future__ import annotations

import numpy as np


def _square_finite(matrix, what: str) -> np.ndarray:
    a = np.asarray(matrix, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"{what} needs a square matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} needs a finite matrix")
    return a


def expm(matrix: np.ndarray) -> np.ndarray:
    """e^M of a real square matrix M (scipy.linalg.expm: scaling and squaring, Al-Mohy & Higham 2009)."""
    import scipy.linalg as sla

    return sla.expm(_square_finite(matrix, "expm"))


def balance(matrix: np.ndarray) -> np.ndarray:
    """Diagonal d (powers of 2) such that diag(d)⁻¹ M diag(d) has rows and columns of comparable
    1-norms: LAPACK's gebal scaling without permutations (scipy.linalg.matrix_balance)."""
    import scipy.linalg as sla

    a = _square_finite(matrix, "balance")
    _, (scale, _) = sla.matrix_balance(a, permute=False, separate=True)
    return np.asarray(scale, dtype=float)


def balanced_expm(matrix: np.ndarray) -> np.ndarray:
    """e^M as diag(d) e^{diag(d)⁻¹ M diag(d)} diag(d)⁻¹ (d: `balance`; exact in floating point,
    powers of 2)."""
    import scipy.linalg as sla

    a = _square_finite(matrix, "expm")
    d = balance(a)
    return sla.expm(a * d[None, :] / d[:, None]) * d[:, None] / d[None, :]


def lyapunov(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """P of A P + P Aᵀ + Q = 0 (Q symmetric; P = ∫₀^∞ e^{At} Q e^{Aᵀt} dt when A is stable: no check
    here, callers check) by Bartels–Stewart on the balanced A, symmetrised. With A = D Ã D⁻¹
    (D = diag(d)): Ã P̃ + P̃ Ãᵀ + D⁻¹ Q D⁻¹ = 0 and P = D P̃ D."""
    import scipy.linalg as sla

    a = _square_finite(a, "lyapunov")
    q = np.asarray(q, dtype=float)
    d = balance(a)
    p = sla.solve_continuous_lyapunov(a * d[None, :] / d[:, None], -q / np.outer(d, d))
    p = 0.5 * (p + p.T)
    return p * np.outer(d, d)


def sylvester(a: np.ndarray, b: np.ndarray, q: np.ndarray) -> np.ndarray:
    """X of A X + X Bᵀ + Q = 0 by Bartels–Stewart (scipy.linalg.solve_sylvester) on the balanced A and
    B: with A = D_a Ã D_a⁻¹ and B = D_b B̃ D_b⁻¹, Ã X̃ + X̃ B̃ᵀ + D_a⁻¹ Q D_b⁻¹ = 0 and X = D_a X̃ D_b."""
    import scipy.linalg as sla

    a, b = _square_finite(a, "sylvester"), _square_finite(b, "sylvester")
    da, db = balance(a), balance(b)
    x = sla.solve_sylvester(a * da[None, :] / da[:, None], (b * db[None, :] / db[:, None]).T,
                            -np.asarray(q, dtype=float) / np.outer(da, db))
    return x * np.outer(da, db)


def zero_order_hold(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Γ) of ẋ = A x + B u with u constant over each step of dt (s)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n, m = a.shape[0], b.shape[1]
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = a, b
    e = expm(augmented * float(dt))
    return e[:n, :n], e[:n, n:]
