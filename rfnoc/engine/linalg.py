"""Small dense linear algebra for the estimators' innovation covariances (n = number heard)."""

from __future__ import annotations

import math

import numpy as np

from .jit import step


@step
def cholesky(A: np.ndarray, n: int) -> bool:
    """Overwrite the lower triangle of A[:n, :n] with its Cholesky factor; False if not positive definite."""
    for j in range(n):
        s = A[j, j]
        for c in range(j):
            s -= A[j, c] * A[j, c]
        if not s > 0.0:
            return False
        A[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            t = A[i, j]
            for c in range(j):
                t -= A[i, c] * A[j, c]
            A[i, j] = t / A[j, j]
    return True


@step
def forward_solve(L: np.ndarray, v: np.ndarray, n: int) -> None:
    """v[:n] <- L^-1 v[:n] for the lower-triangular L[:n, :n]."""
    for i in range(n):
        t = v[i]
        for c in range(i):
            t -= L[i, c] * v[c]
        v[i] = t / L[i, i]
