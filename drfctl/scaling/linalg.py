"""Dense linear algebra of the per-cycle QP, without numpy.linalg's per-call overhead.

The QP's matrices are tiny (n + 1 <= 8 rows): ``np.linalg.solve`` and ``svd`` spend more
time on argument checks and error-state handling than in LAPACK. These call the same
LAPACK kernels (numpy's own gufuncs, so the results are bit-identical) directly, and
return NaN instead of raising where a matrix is singular: the caller's checks reject
non-finite results. Where numpy does not expose the kernels, the public functions are
used.
"""

from __future__ import annotations

import numpy as np

try:  # numpy's LAPACK gufuncs, behind np.linalg since numpy 1.8
    from numpy.linalg import _umath_linalg as _kernels

    _solve1 = _kernels.solve1
    _svd = _kernels.svd
except (ImportError, AttributeError):  # pragma: no cover - a numpy without them
    _solve1 = _svd = None


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with a x = b for a square float64 ``a`` and a vector ``b`` (NaN if singular, with
    numpy's "invalid value" warning unless the caller is inside ``np.errstate``)."""
    if _solve1 is None:  # pragma: no cover
        try:
            return np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            return np.full(len(b), np.nan)
    return _solve1(a, b, signature="dd->d")


def smallest_singular_value(a: np.ndarray) -> float:
    """The smallest singular value of a float64 matrix (NaN if the SVD does not converge)."""
    if _svd is None:  # pragma: no cover
        return float(np.linalg.svd(a, compute_uv=False)[-1])
    return float(_svd(a, signature="d->d")[-1])
