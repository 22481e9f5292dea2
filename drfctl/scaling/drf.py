"""DRF: delay-recovering loop with saturation fly-wheel, around any scaler (eqs. 6-7)."""

from __future__ import annotations

import numpy as np

from drfctl.override import gamma_dot_cap
from drfctl.scaling.base import Command, CycleState, Scaler
from drfctl.scaling.feedforward import GAMMA_DOT_REF

try:  # numpy's sum compiled (drfctl/_kernels.c): 2 us -> 0.3 us for Ff = 500
    from drfctl._kernels import window_sum as _window_sum
except ImportError:  # pragma: no cover - a source tree without the build step
    _window_sum = None


class PID:
    """Discrete PID on e [s]: C = K e + Ki T sum(e) + Kd (e - e_prev) / T."""

    def __init__(self, K: float, Ki: float, Kd: float, T: float) -> None:
        self.K, self.Ki, self.Kd, self.T = K, Ki, Kd, T
        self.integral = 0.0
        self.e_prev: float | None = None

    def __call__(self, e: float) -> float:
        self.integral += e * self.T
        de = 0.0 if self.e_prev is None else (e - self.e_prev) / self.T
        self.e_prev = e
        return self.K * e + self.Ki * self.integral + self.Kd * de


class FlyWheel:
    """Saturation fly-wheel (7): u_f = Kf T sum_{i=1..Ff} (gamma_dot - u)(t0 - i T)."""

    def __init__(self, Kf: float, Ff: int, T: float) -> None:
        self.gain = Kf * T
        self.window = np.zeros(Ff)  # the last Ff values of gamma_dot - u, a ring buffer
        self.head = 0

    def value(self) -> float:
        if _window_sum is not None:  # numpy's pairwise sum, compiled: the same bits
            return self.gain * _window_sum(self.window)
        return self.gain * float(self.window.sum())

    def push(self, gamma_dot: float, u: float) -> None:
        self.window[self.head] = gamma_dot - u
        self.head = (self.head + 1) % len(self.window)


class DelayRecovery:
    """The DRF outer loop of Fig. 3: u = gamma_dot_ref + C(e_gamma) + u_f (6).

    The reference is the nominal time: gamma_ref = t, gamma_dot_ref = 1, so e_gamma is the
    delay [s] of the scaled trajectory behind the nominal one. Knows nothing of the scaler.
    A speed override (``state.override``) slows the path without changing the reference,
    so the delay it causes is recovered after it is lifted. ``wind_on_cap``: the fly-wheel
    winds on gamma_dot below the scaler's total cap (saturation by the joint limits) rather
    than below u and the override.
    """

    def __init__(
        self,
        scaler: Scaler,
        K: float,
        Ki: float,
        Kd: float,
        Kf: float,
        Ff: int,
        T: float,
        wind_on_cap: bool = False,
        setup_s: float = 0.0,
    ) -> None:
        self.scaler = scaler
        self.controller = PID(K, Ki, Kd, T)
        self.flywheel = FlyWheel(Kf, Ff, T)
        self.wind_on_cap = wind_on_cap
        self.setup_s = setup_s  # [s] what the scaler computed before the first cycle

    def step(self, state: CycleState) -> Command:
        gamma_ref = state.t
        e_gamma = gamma_ref - state.gamma
        u_f = self.flywheel.value()
        u = GAMMA_DOT_REF + self.controller(e_gamma) + u_f
        step = self.scaler.step(state, u)
        # the fly-wheel winds on saturation by the limits only: the speed override is a
        # known cap, and the delay it causes is the PID's to recover once it is lifted;
        # with ``wind_on_cap`` every cap the scaler put on gamma_dot counts as known (the
        # look-ahead envelope's braking is planned, not a saturation)
        if self.wind_on_cap:
            # a lift above u (the envelope keeping the path) is not a saturation either
            known = min(u, step.gamma_dot_cap)
            self.flywheel.push(min(step.gamma_dot, known), known)
        else:
            self.flywheel.push(step.gamma_dot, min(u, gamma_dot_cap(state.override)))
        return Command(step, u, u_f, e_gamma, gamma_ref, GAMMA_DOT_REF)
