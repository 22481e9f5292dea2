"""Cost terms of the per-cycle QP, one per file; the QP is their sum (pink's solve_ik)."""

from drfctl.scaling.terms.base import CycleContext, Objective, Term
from drfctl.scaling.terms.damping import Damping
from drfctl.scaling.terms.posture import Posture
from drfctl.scaling.terms.speed_ratio import SpeedRatio
from drfctl.scaling.terms.tracking import Residual, Tracking

__all__ = [
    "CycleContext",
    "Damping",
    "Objective",
    "Posture",
    "Residual",
    "SpeedRatio",
    "Term",
    "Tracking",
]
