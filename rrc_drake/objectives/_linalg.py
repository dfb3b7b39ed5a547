"""Small linear-algebra helpers shared by the objectives and the null-space bases (read-only caches)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=64)
def _eye(n: int) -> np.ndarray:
    eye = np.eye(n)
    eye.setflags(write=False)
    return eye


def _inv_det(Q: np.ndarray) -> tuple[np.ndarray, float]:
    """(Q⁻¹, det Q) of a small square matrix (closed form for 1×1 and 2×2, the hot path for m ≤ 2)."""
    m = Q.shape[0]
    if m == 2:
        a, b, c, d = Q.ravel().tolist()
        det = a * d - b * c
        if det == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        return np.array([[d, -b], [-c, a]]) / det, det
    if m == 1:
        det = float(Q[0, 0])
        if det == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        return np.array([[1.0 / det]]), det
    return np.linalg.inv(Q), float(np.linalg.det(Q))
