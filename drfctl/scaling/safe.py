"""A scaler wrapper that never emits a failed solution: safe deceleration along the path.

When the wrapped scaler raises :class:`~drfctl.errors.SolverError` (piqp failure,
infeasible problem, non-finite result, time budget exceeded), the cycle's command is a
deceleration along the path instead: the previous joint velocity scaled down as fast as the
acceleration limits allow (same direction, so the tool keeps to the path to first order),
then clipped into the joint limit box, and gamma_dot scaled by the same factor. The cycle is
marked ``fallback: <reason>``; the next cycle tries the wrapped scaler again. If it keeps
failing once the robot has stopped, the run ends with the solver error.
"""

from __future__ import annotations

import numpy as np

from drfctl.errors import SolverError
from drfctl.limits import JointBox
from drfctl.override import gamma_dot_cap
from drfctl.scaling.base import CycleState, Scaler, ScalerStep

FALLBACK = "fallback"


class SafeScaler:
    """Wraps any scaler; on its failure commands the fastest proportional stop."""

    def __init__(
        self,
        inner: Scaler,
        box: JointBox,
        qddot_max: np.ndarray,
        T: float,
        max_stopped_failures: int = 50,
    ) -> None:
        self.inner = inner
        self.box = box
        self.step_size = qddot_max * T  # [rad/s] largest velocity change of one cycle
        self.T = T
        self.max_stopped_failures = max_stopped_failures
        self.failures = 0  # consecutive failed cycles
        self.stopped_failures = 0  # of those, at rest

    def step(self, state: CycleState, u: float) -> ScalerStep:
        try:
            step = self.inner.step(state, u)
        except SolverError as exc:
            return self._fallback(state, exc)
        self.failures = self.stopped_failures = 0
        return step

    def _fallback(self, state: CycleState, exc: SolverError) -> ScalerStep:
        self.failures += 1
        prev = state.qdot_prev
        speed = np.abs(prev)
        moving = speed > 0.0
        # the largest s in [0, 1) with |prev (1 - s)| <= qddot_max T on every joint
        s = (
            max(0.0, 1.0 - float(np.min(self.step_size[moving] / speed[moving])))
            if (moving.any())
            else 0.0
        )
        box = self.box.velocity_box(state.q, prev, self.T, state.qddot_prev)
        qdot = np.clip(s * prev, box.lower, box.upper)
        if not moving.any():
            self.stopped_failures += 1
            if self.stopped_failures > self.max_stopped_failures:
                raise SolverError(
                    state.k,
                    f"{exc.status}; still failing with the robot "
                    f"stopped after {self.failures} cycles",
                ) from None
        gamma_dot = min(s * state.gamma_dot_prev, gamma_dot_cap(state.override))
        return ScalerStep(
            qdot, gamma_dot, f"{FALLBACK}: {exc.status}", 0.0, gamma_dot_cap=gamma_dot
        )
