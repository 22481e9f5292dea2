"""DRF: delay-recovering loop with saturation fly-wheel, around any scaler (eqs. 6-7)."""

from __future__ import annotations

import numpy as np

from drfctl.override import gamma_dot_cap
from drfctl.scaling.base import Command, CycleState, Scaler
from drfctl.scaling.feedforward import GAMMA_DOT_REF

try:  # numpy's sum compiled (drfctl/_kernels.c): 2 us -> 0.3 us for Ff = 500; the whole
    # input of the scaler (fly-wheel, PID, u) in one call, and the fly-wheel's push after
    # the scaler's step in another, the same bits
    from drfctl._kernels import drf_input as _drf_input
    from drfctl._kernels import flywheel_wind as _flywheel_wind
    from drfctl._kernels import window_sum as _window_sum
except ImportError:  # pragma: no cover - a source tree without the build step
    _window_sum = _drf_input = _flywheel_wind = None


class PID:
    """Discrete PID on e [s]: C = K e + Ki T sum(e) + Kd (e - e_prev) / T.

    ``memory``: [K, Ki, Kd, T, integral, e_prev, started], one float64 array, so that the
    compiled input of :class:`DelayRecovery` (``drf_input``) works on it as this does.
    """

    def __init__(self, K: float, Ki: float, Kd: float, T: float) -> None:
        self.memory = np.array([K, Ki, Kd, T, 0.0, 0.0, 0.0])

    @property
    def integral(self) -> float:
        """T sum(e) [s^2] so far."""
        return float(self.memory[4])

    @property
    def e_prev(self) -> float | None:
        """The last e [s], None before the first call."""
        return float(self.memory[5]) if self.memory[6] else None

    def __call__(self, e: float) -> float:
        K, Ki, Kd, T = (float(x) for x in self.memory[:4])
        integral = float(self.memory[4]) + e * T
        de = 0.0 if self.memory[6] == 0.0 else (e - float(self.memory[5])) / T
        self.memory[4:] = integral, e, 1.0
        return K * e + Ki * integral + Kd * de


class FlyWheel:
    """Saturation fly-wheel (7): u_f = Kf T sum_{i=1..Ff} (gamma_dot - u)(t0 - i T)."""

    def __init__(self, Kf: float, Ff: int, T: float) -> None:
        self.gain = Kf * T
        self.window = np.zeros(Ff)  # the last Ff values of gamma_dot - u, a ring buffer
        self.at = np.zeros(1)  # [head]: the next slot, an array for the compiled push

    @property
    def head(self) -> int:
        """The window's next slot."""
        return int(self.at[0])

    def value(self) -> float:
        if _window_sum is not None:  # numpy's pairwise sum, compiled: the same bits
            return self.gain * _window_sum(self.window)
        return self.gain * float(self.window.sum())

    def push(self, gamma_dot: float, u: float) -> None:
        head = self.head
        self.window[head] = gamma_dot - u
        self.at[0] = (head + 1) % len(self.window)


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
        if _drf_input is not None:  # the three lines below in one compiled call
            flywheel = self.flywheel
            u, u_f, e_gamma = _drf_input(
                self.controller.memory,
                flywheel.window,
                flywheel.gain,
                gamma_ref,
                state.gamma,
                GAMMA_DOT_REF,
            )
        else:
            e_gamma = gamma_ref - state.gamma
            u_f = self.flywheel.value()
            u = GAMMA_DOT_REF + self.controller(e_gamma) + u_f
        step = self.scaler.step(state, u)
        # the fly-wheel winds on saturation by the limits only: the speed override is a
        # known cap, and the delay it causes is the PID's to recover once it is lifted;
        # with ``wind_on_cap`` every cap the scaler put on gamma_dot counts as known (the
        # look-ahead envelope's braking is planned, not a saturation)
        if _flywheel_wind is not None:  # the lines below in one compiled call
            flywheel = self.flywheel
            _flywheel_wind(
                flywheel.window,
                flywheel.at,
                step.gamma_dot,
                u,
                state.override,
                step.gamma_dot_cap,
                self.wind_on_cap,
            )
        elif self.wind_on_cap:
            # a lift above u (the envelope keeping the path) is not a saturation either
            known = min(u, step.gamma_dot_cap)
            self.flywheel.push(min(step.gamma_dot, known), known)
        else:
            self.flywheel.push(step.gamma_dot, min(u, gamma_dot_cap(state.override)))
        return Command(step, u, u_f, e_gamma, gamma_ref, GAMMA_DOT_REF)
