"""FB: the plain feedback scaling of (2)-(5), u = gamma_dot_ref (Section II-A)."""

from __future__ import annotations

from drfctl.scaling.base import Command, CycleState, Scaler

GAMMA_DOT_REF = 1.0  # gamma is the nominal time, so the nominal speed ratio is 1


class Feedforward:
    """Outer loop of FB: the scaler is given the nominal rate, nothing else."""

    setup_s = 0.0  # [s] nothing computed before the first cycle

    def __init__(self, scaler: Scaler) -> None:
        self.scaler = scaler

    def step(self, state: CycleState) -> Command:
        step = self.scaler.step(state, GAMMA_DOT_REF)
        return Command(step, GAMMA_DOT_REF, 0.0, state.t - state.gamma, state.t, GAMMA_DOT_REF)
