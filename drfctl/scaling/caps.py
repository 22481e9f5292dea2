"""Bounds on v = gamma_dot in the per-cycle QP, composable: each cap is one small object.

A cap gives an upper bound on v and, optionally, a lower bound (a *lift*: a speed below
which the path cannot be kept, e.g. where the nominal timing law brakes a joint harder
than its limit). Hard caps (end of path, gamma_dot_max, the safety system's override)
always hold; soft caps (v <= u) yield to a lift. See :func:`combine`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import NamedTuple, Protocol

from drfctl.override import gamma_dot_cap
from drfctl.scaling.base import CycleState, FormedWhenRead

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


class UpperCap(ABC):
    """A cap without a lift: only an upper bound on v, :meth:`upper`, a function of the
    cycle's state and u alone (it may be asked twice a cycle: its bounds by name are formed
    again where read). Where every cap of a QP is one, :class:`CapSet` combines their uppers
    without forming each one's :class:`SpeedBounds` (2.3 us a cycle against 3.9 us for the
    four default caps, timeit)."""

    name: str
    hard: bool

    @abstractmethod
    def upper(self, state: CycleState, u: float) -> float:
        """The upper bound on v [-] for the cycle."""

    def bounds(self, state: CycleState, u: float) -> SpeedBounds:
        return SpeedBounds(_NO_LIFT, self.upper(state, u))


class GammaDotMax(UpperCap):
    """v <= gamma_dot_max [-] (3)."""

    name = "gamma_dot_max"
    hard = True

    def __init__(self, gamma_dot_max: float) -> None:
        self.gamma_dot_max = gamma_dot_max

    def upper(self, state: CycleState, u: float) -> float:
        return self.gamma_dot_max


class EndOfPath(UpperCap):
    """gamma + v T <= t_end: the path parameter stops at the end of the path."""

    name = "end_of_path"
    hard = True

    def __init__(self, t_end: float, T: float) -> None:
        self.t_end = t_end  # [s]
        self.T = T  # [s]

    def upper(self, state: CycleState, u: float) -> float:
        return max((self.t_end - state.gamma) / self.T, 0.0)


class BelowRequest(UpperCap):
    """v <= u (``gamma_dot_below_u``): the QP is the saturation block between u and
    gamma_dot of Fig. 2; it may slow the path, not run it ahead of the requested rate."""

    name = "below_u"
    hard = False

    def upper(self, state: CycleState, u: float) -> float:
        return max(u, 0.0)


class SpeedOverrideCap(UpperCap):
    """v <= the safety system's speed override, from the cycle it drops (none at 1).

    Soft (``hard=False``): a lift holds v above a lower override while the path decelerates
    at a feasible rate (the look-ahead envelope's option).
    """

    name = "override"

    def __init__(self, hard: bool = True) -> None:
        self.hard = hard

    def upper(self, state: CycleState, u: float) -> float:
        return gamma_dot_cap(state.override)


class CombinedBounds(NamedTuple):
    """The caps combined: lift <= v <= upper [-], and each cap's own bounds by name."""

    lift: float
    upper: float
    each: Mapping[str, SpeedBounds]


class CapBounds(FormedWhenRead[SpeedBounds]):
    """Each cap's bounds of one cycle by name, as :func:`combine`'s dict (the last cap of a
    name where two share it), formed when first read: :class:`CapSet` combines uppers
    alone, and a cycle reads its caps' bounds only to look for one (``get``, ``in``: the
    names alone) or for an inspection."""

    __slots__ = ("_caps", "_names", "_state", "_u")

    def __init__(
        self,
        caps: Sequence[Cap],
        state: CycleState,
        u: float,
        names: frozenset[str] | None = None,
    ) -> None:
        self._caps, self._state, self._u = caps, state, u
        self._names = frozenset(cap.name for cap in caps) if names is None else names
        self._values = None

    def _form(self) -> dict[str, SpeedBounds]:
        return {cap.name: cap.bounds(self._state, self._u) for cap in self._caps}

    def __contains__(self, name: object) -> bool:
        return name in self._names

    def get(self, name: str, default: SpeedBounds | None = None) -> SpeedBounds | None:
        # not Mapping.get's __getitem__ first: that would form every cap's bounds
        return self[name] if name in self else default  # noqa: SIM401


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


class CapSet:
    """A QP's caps, fixed, combined each cycle as :func:`combine` does (the same numbers):
    where every cap is an :class:`UpperCap` (no lift: FB's and DRF's defaults), from their
    uppers alone, with the bounds by name formed only if read (:class:`CapBounds`)."""

    def __init__(self, caps: Sequence[Cap]) -> None:
        self.caps: tuple[Cap, ...] = tuple(caps)
        self.names = frozenset(cap.name for cap in self.caps)
        # an UpperCap's own bounds (not a subclass's that adds a lift)
        self.upper_only = all(
            isinstance(cap, UpperCap) and type(cap).bounds is UpperCap.bounds for cap in self.caps
        )

    def combine(self, state: CycleState, u: float) -> CombinedBounds:
        if not self.upper_only:
            return combine(self.caps, state, u)
        hard_up = soft_up = math.inf
        for cap in self.caps:
            upper = cap.upper(state, u)
            if cap.hard:  # combine's comparisons: the first of equals, NaN never taken
                if upper < hard_up:
                    hard_up = upper
            elif upper < soft_up:
                soft_up = upper
        return CombinedBounds(
            _NO_LIFT,
            min(hard_up, max(soft_up, _NO_LIFT)),
            CapBounds(self.caps, state, u, self.names),
        )
