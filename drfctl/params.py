"""The scaling parameters: one frozen value, and the range rule of each key.

Only values here; reading them from a profile is :mod:`drfctl.profiles.scaling`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass(frozen=True)
class ScalingParams:
    """Parameters of the planner, the QP (2)-(5) and the DRF loop (6)-(7).

    Units: T [s]; planner_v_max [m/s]; planner_a_max [m/s^2]; K_track [1/s];
    track_accel [m/s^2]; track_alpha [rad/s^2]; Q_pos [1/m^2];
    Q_rot [1/rad^2]; R [-]; damping [s^2/rad^2]; gamma_dot_min/max [-];
    gamma_dot_below_u: 1 to bound gamma_dot by u (Fig. 2), 0 by gamma_dot_max only;
    K [1/s]; Ki [1/s^2]; Kd [-]; Kf [1/s]; Ff [samples]; rest_qdot [rad/s];
    solve_budget_us [us]: a QP solve slower than this is not used (0: no budget);
    singular_sigma [-]: below this smallest singular value of J a cycle is near singular
    and damped up to singular_damping [s^2/rad^2] more;
    posture_weight [s^2/rad^2], posture_gain [1/s]: for robots with more than six joints,
    the weight of the null-space posture term and its gain per unit of gamma_dot;
    timeout_factor [-];
    envelope_K [1/s]: DRF's proportional gain for method ``envelope``; envelope_margin [-]:
    the envelope plans with (1 - margin) of the velocity and acceleration limits;
    envelope_override_decel: 1 to approach a lower speed override at the path-feasible
    deceleration instead of capping gamma_dot at it from the cycle it drops (0);
    second_order: 1 to include Jdot qdot T^2 / 2 in the QP's one-step prediction;
    exact_qp: 1 to complete the active set piqp's interior point points at with up to
    three primal-dual active-set updates, so that every cycle's command is the QP's exact
    optimum; 0 to keep the interior point (projected onto the bounds) wherever the first
    set fails the KKT check, as drfctl did before the key existed (see LEGACY_VALUES);
    warm_start: 1 to solve each cycle's QP on the previous cycle's active set first (kept
    when it passes the exact KKT check; piqp solves the cycle when it does not), 0 to solve
    every cycle with piqp; only with exact_qp = 1.
    """

    T: float = 0.002
    planner_v_max: float = 0.5
    planner_a_max: float = 2.5
    K_track: float = 50.0
    track_accel: float = 2.0
    track_alpha: float = 20.0
    Q_pos: float = 1.0e8
    Q_rot: float = 1.0e6
    R: float = 1.0
    damping: float = 1.0e-6
    gamma_dot_min: float = 0.0
    gamma_dot_max: float = 2.0
    gamma_dot_below_u: int = 1
    K: float = 0.1  # Section IV
    Ki: float = 0.0
    Kd: float = 0.0
    Kf: float = 100.0  # Section IV
    Ff: int = 125  # Section IV
    rest_qdot: float = 1.0e-4
    solve_budget_us: float = 0.0
    singular_sigma: float = 0.02
    singular_damping: float = 10.0
    posture_weight: float = 1.0
    posture_gain: float = 5.0
    timeout_factor: float = 10.0
    envelope_K: float = 5.0
    envelope_margin: float = 0.02
    envelope_override_decel: int = 0
    second_order: int = 0
    exact_qp: int = 1
    warm_start: int = 1

    def as_dict(self) -> dict[str, float | int]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Rule:
    """The range a scaling parameter must lie in (besides being a finite number)."""

    positive: bool = False
    nonnegative: bool = False
    integer: bool = False


_POS, _NONNEG = Rule(positive=True), Rule(nonnegative=True)

# key -> its rule; every field of ScalingParams has one
SCALING_RULES: dict[str, Rule] = {
    "T": _POS,
    "planner_v_max": _POS,
    "planner_a_max": _POS,
    "K_track": _POS,
    "track_accel": _POS,
    "track_alpha": _POS,
    "Q_pos": _POS,
    "Q_rot": _NONNEG,
    "R": _POS,
    "damping": _NONNEG,
    "gamma_dot_min": _NONNEG,
    "gamma_dot_max": _POS,
    "gamma_dot_below_u": Rule(nonnegative=True, integer=True),
    "K": _NONNEG,
    "Ki": _NONNEG,
    "Kd": _NONNEG,
    "Kf": _NONNEG,
    "Ff": Rule(positive=True, integer=True),
    "rest_qdot": _POS,
    "solve_budget_us": _NONNEG,
    "singular_sigma": _POS,
    "singular_damping": _NONNEG,
    "posture_weight": _NONNEG,
    "posture_gain": _NONNEG,
    "timeout_factor": _POS,
    "envelope_K": _NONNEG,
    "envelope_margin": _NONNEG,
    "envelope_override_decel": Rule(nonnegative=True, integer=True),
    "second_order": Rule(nonnegative=True, integer=True),
    "exact_qp": Rule(nonnegative=True, integer=True),
    "warm_start": Rule(nonnegative=True, integer=True),
}

#: what a run log written before a key existed was run with: its re-run uses these
#: where the log's scaling metadata has no such key
LEGACY_VALUES: dict[str, float | int] = {"exact_qp": 0, "warm_start": 0}


# ------------------------------------------------------------------ work bounds
#: the longest ring buffer of the fly-wheel (7) [samples]: 200 s at T = 2 ms, 800 kB
FF_MAX = 100_000
#: the shortest control period [s]: 10 kHz
T_MIN = 1.0e-4
#: the largest timeout factor: the run budget is timeout_factor x the feasible duration
TIMEOUT_FACTOR_MAX = 100.0
#: the most control cycles one run may be budgeted: 10 000 s at T = 2 ms
MAX_CYCLES = 5_000_000


def _size(n_bytes: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes:.0f} B"


def work_bound_error(key: str, value: float) -> str | None:
    """Why ``value`` of ``key`` asks for too much work (memory, cycles), or None: each
    message says how much was asked."""
    if key == "Ff" and value > FF_MAX:
        return (
            f"{value:.0f} samples is a fly-wheel ring buffer of {_size(8 * value)}; must be "
            f"<= {FF_MAX} ({_size(8 * FF_MAX)})"
        )
    if key == "T" and value < T_MIN:
        return (
            f"{value:g} s is {1 / value:.3g} control cycles per second of motion; must be "
            f">= {T_MIN:g} s ({1 / T_MIN:g} cycles per second)"
        )
    if key == "timeout_factor" and value > TIMEOUT_FACTOR_MAX:
        return (
            f"{value:g} budgets a run {value:g} times its feasible duration; must be "
            f"<= {TIMEOUT_FACTOR_MAX:g}"
        )
    return None
