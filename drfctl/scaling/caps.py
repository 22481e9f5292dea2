"""Bounds on v = gamma_dot in the per-cycle QP, composable: each cap is one small object.

A cap gives an upper bound on v and, optionally, a lower bound (a *lift*: a speed below
which the path cannot be kept, e.g. where the nominal timing law brakes a joint harder
than its limit). Hard caps (end of path, gamma_dot_max, the safety system's override)
always hold; soft caps (v <= u) yield to a lift. See :func:`combine`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple, Protocol

from drfctl.override import gamma_dot_cap
from drfctl.scaling.base import CycleState

_NO_LIFT = -math.inf


class SpeedBounds(NamedTuple):
    """One cap's bounds on v [-]: lower (-inf: none) <= v <= upper (inf: none)."""

    lower: float = -math.inf
    upper: float = math.inf


class Cap(Protocol):
    """A bound on gamma_dot for the cycle, given the state and the requested u."""

    name: str
    hard: bool

    def bounds(self, state: CycleState, u: float) -> SpeedBounds: ...


class GammaDotMax:
    """v <= gamma_dot_max [-] (3)."""

    name = "gamma_dot_max"
    hard = True

    def __init__(self, gamma_dot_max: float) -> None:
        self.gamma_dot_max = gamma_dot_max

    def bounds(self, state: CycleState, u: float) -> SpeedBounds:
        return SpeedBounds(_NO_LIFT, self.gamma_dot_max)


class EndOfPath:
    """gamma + v T <= t_end: the path parameter stops at the end of the path."""

    name = "end_of_path"
    hard = True

    def __init__(self, t_end: float, T: float) -> None:
        self.t_end = t_end  # [s]
        self.T = T  # [s]

    def bounds(self, state: CycleState, u: float) -> SpeedBounds:
        return SpeedBounds(_NO_LIFT, max((self.t_end - state.gamma) / self.T, 0.0))


class BelowRequest:
    """v <= u (``gamma_dot_below_u``): the QP is the saturation block between u and
    gamma_dot of Fig. 2; it may slow the path, not run it ahead of the requested rate."""

    name = "below_u"
    hard = False

    def bounds(self, state: CycleState, u: float) -> SpeedBounds:
        return SpeedBounds(_NO_LIFT, max(u, 0.0))


class SpeedOverrideCap:
    """v <= the safety system's speed override, from the cycle it drops (none at 1).

    Soft (``hard=False``): a lift holds v above a lower override while the path decelerates
    at a feasible rate (the look-ahead envelope's option).
    """

    name = "override"

    def __init__(self, hard: bool = True) -> None:
        self.hard = hard

    def bounds(self, state: CycleState, u: float) -> SpeedBounds:
        return SpeedBounds(_NO_LIFT, gamma_dot_cap(state.override))


class CombinedBounds(NamedTuple):
    """The caps combined: lift <= v <= upper [-], and each cap's own bounds by name."""

    lift: float
    upper: float
    each: dict[str, SpeedBounds]


def combine(caps: Sequence[Cap], state: CycleState, u: float) -> CombinedBounds:
    """upper = min(hard uppers, max(soft uppers, lift)), lift = the largest lower bound.

    A lift may raise v above a soft cap (v <= u) but never above a hard one.
    """
    each: dict[str, SpeedBounds] = {}
    hard_up = soft_up = math.inf
    lift = -math.inf
    for cap in caps:
        lower, upper = each[cap.name] = cap.bounds(state, u)
        if lower > lift:
            lift = lower
        # min() without its call: the same choice (the first of equals, NaN never taken)
        if cap.hard:
            if upper < hard_up:
                hard_up = upper
        elif upper < soft_up:
            soft_up = upper
    return CombinedBounds(lift, min(hard_up, max(soft_up, lift)), each)
