"""Exact discretisation of a linear time-invariant system ẋ = A x + B u with u held over each step
(zero-order hold): x_{k+1} = Φ x_k + Γ u_k, Φ = e^{AΔt}, Γ = ∫₀^Δt e^{Aτ} dτ B, both read off one
matrix exponential of the augmented matrix [[A, B], [0, 0]]·Δt (Van Loan 1978).

The matrix exponential is scaling and squaring with a degree-13 Padé approximant (Higham 2005, the
algorithm behind scipy.linalg.expm, which the tests use as the independent oracle): NumPy only, so
that the model needs no SciPy at run time. Pure functions of arrays: no CasADi, no I/O.
"""
from __future__ import annotations

import numpy as np

# Higham (2005), Table 2.3: the degree-13 Padé coefficients and the 1-norm up to which it is
# accurate to double precision without scaling.
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def expm(matrix: np.ndarray) -> np.ndarray:
    """e^M of a real square matrix M."""
    a = np.asarray(matrix, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"expm needs a square matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("expm needs a finite matrix")
    norm = np.linalg.norm(a, 1)
    squarings = max(0, int(np.ceil(np.log2(norm / _THETA13)))) if norm > _THETA13 else 0
    a = a / 2.0 ** squarings
    b = _PADE13
    eye = np.eye(a.shape[0])
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * eye)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * eye
    result = np.linalg.solve(v - u, v + u)
    for _ in range(squarings):
        result = result @ result
    return result


def zero_order_hold(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Γ) of ẋ = A x + B u with u constant over each step of dt (s)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n, m = a.shape[0], b.shape[1]
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = a, b
    e = expm(augmented * float(dt))
    return e[:n, :n], e[:n, n:]
