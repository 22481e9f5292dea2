"""Dense linear algebra of the per-cycle QP, without numpy.linalg's per-call overhead.

The QP's matrices are tiny (n + 1 <= 8 rows): ``np.linalg.solve`` and ``svd`` spend more
time on argument checks and error-state handling than in LAPACK. These call the same
LAPACK kernels (numpy's own gufuncs, so the results are bit-identical) directly, and
return NaN instead of raising where a matrix is singular: the caller's checks reject
non-finite results. Where numpy does not expose the kernels, the public functions are
used. The smallest singular value is drfctl's compiled Jacobi SVD where it is built.
"""

from __future__ import annotations

import numpy as np

try:  # numpy's LAPACK gufuncs, behind np.linalg since numpy 1.8
    from numpy.linalg import _umath_linalg as _kernels

    _solve1 = _kernels.solve1
    _svd = _kernels.svd
except (ImportError, AttributeError):  # pragma: no cover - a numpy without them
    _solve1 = _svd = None

#: what a compiled kernel raises for arguments it does not take (not float64, not contiguous,
#: a list): the caller's numpy implementation serves them instead
KERNEL_ARGUMENT_ERRORS = (BufferError, TypeError, ValueError)

try:  # one-sided Jacobi, compiled (drfctl/_kernels.c): a third of LAPACK's call here
    from drfctl._kernels import smallest_singular_value as _sigma_min
except ImportError:  # pragma: no cover - a source tree without the build step
    _sigma_min = None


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
    """The smallest singular value of a float64 matrix (NaN if the SVD does not converge):
    by the compiled Jacobi SVD for a C-contiguous matrix of at most 16 x 16 (to within
    ~1e-15 of the largest singular value of LAPACK's), else by LAPACK's."""
    if _sigma_min is not None and a.flags.c_contiguous and max(a.shape) <= 16:
        try:
            return _sigma_min(a)
        except KERNEL_ARGUMENT_ERRORS:
            pass
    if _svd is None:  # pragma: no cover
        return float(np.linalg.svd(a, compute_uv=False)[-1])
    return float(_svd(a, signature="d->d")[-1])
