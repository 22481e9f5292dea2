"""The default terms' sum in one compiled call: tracking (2), speed ratio and damping.

:class:`~drfctl.scaling.qp.QPScaler` sums its terms' objectives every cycle; for the terms
FB, DRF and the envelope use (exactly :class:`Tracking`, then :class:`SpeedRatio` and
:class:`Damping` first among the terms) the tracking residual, its weighted gram and the
two sums are one call of ``qp_objective`` (drfctl/_kernels.c) that gives the same bits as
the generic sum (tested): the residual's and the gram's own kernels, then each sum element
by element with the zeros of the terms' arrays; the QP adds any further term (a redundant
robot's posture) after them, in the generic sum's order. Any other first terms (a term of
one's own, a subclass, another order), or arrays the kernel refuses, take the generic sum.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from drfctl.linalg import KERNEL_ARGUMENT_ERRORS
from drfctl.scaling.terms.base import CycleContext, Term
from drfctl.scaling.terms.damping import Damping
from drfctl.scaling.terms.speed_ratio import SpeedRatio
from drfctl.scaling.terms.tracking import Residual, Tracking

try:  # built at install (hatch_build.py); the generic sum without it
    from drfctl._kernels import qp_objective as _qp_objective
except ImportError:  # pragma: no cover - a source tree without the build step
    _qp_objective = None


def default_objective(
    tracking: Tracking, terms: Sequence[Term], ctx: CycleContext
) -> tuple[Residual, np.ndarray, np.ndarray] | None:
    """The tracking's residual and the QP's P, c (the sum of ``tracking`` and ``terms``) in
    one compiled call, or None where that call does not apply (then sum them generically):
    ``terms`` other than exactly [SpeedRatio, Damping], no compiled kernels, or arrays it
    refuses."""
    if _qp_objective is None or len(terms) != 2 or type(tracking) is not Tracking:
        return None
    ratio, damping = terms
    if type(ratio) is not SpeedRatio or type(damping) is not Damping:
        return None
    m = ctx.n + 1
    A, b, P, c = np.empty((6, m)), np.empty(6), np.empty((m, m)), np.empty(m)
    try:
        _qp_objective(
            *tracking.kernel_inputs(ctx), tracking.w, ratio.R, ctx.u,
            damping.weight(ctx.sigma_min), ctx.state.qdot_prev, A, b, P, c,
        )  # fmt: skip
    except KERNEL_ARGUMENT_ERRORS:  # a stream's setpoint as lists, float32, > 15 joints
        return None
    return Residual(A, b), P, c
