"""drfctl/scaling/caps.py: each cap's bounds, and their combination with and without lifts."""

import math

import numpy as np
import pytest

from drfctl.scaling.base import CycleState
from drfctl.scaling.caps import (
    BelowRequest,
    CapSet,
    EndOfPath,
    GammaDotMax,
    SpeedBounds,
    SpeedOverrideCap,
    combine,
)


class Lift:
    """A cap of one's own with a lift (the look-ahead envelope's shape)."""

    name = "lift"
    hard = True

    def __init__(self, lower: float, upper: float) -> None:
        self.lower, self.upper = lower, upper

    def bounds(self, state, u):
        return SpeedBounds(self.lower, self.upper)


class LiftingGammaDotMax(GammaDotMax):
    """A default cap's subclass whose bounds add a lift: not combined from uppers alone."""

    def bounds(self, state, u):
        return SpeedBounds(0.25, self.gamma_dot_max)


def _state(gamma: float, override: float) -> CycleState:
    return CycleState(3, 0.006, np.zeros(6), np.zeros(6), gamma, 0.9, None, override)


def _default_caps(rng) -> list:
    caps = [GammaDotMax(float(rng.choice([1.0, 1.5, np.inf]))), EndOfPath(0.85, 0.002)]
    if rng.random() < 0.7:
        caps.append(BelowRequest())
    caps.append(SpeedOverrideCap(hard=bool(rng.random() < 0.5)))
    rng.shuffle(caps)
    return caps


def test_the_default_caps_combined_from_their_uppers_equal_the_generic_combination():
    """CapSet of upper-only caps against combine: the same lift, the same upper (bit for
    bit, NaN where combine gives NaN) and the same bounds by name, in random orders, with
    u and gamma about the end of the path, the override below, at and above 1, NaN."""
    rng = np.random.default_rng(3)
    specials = [0.0, -0.0, 1.0, math.inf, -math.inf, math.nan]
    for _ in range(2000):
        caps = _default_caps(rng)
        u = float(rng.choice(specials)) if rng.random() < 0.2 else float(rng.normal(1.0, 0.7))
        gamma = float(rng.choice([0.0, 0.84, 0.849, 0.85, 0.9, math.nan]))
        override = float(rng.choice([0.0, 0.3, 1.0, 1.2, math.nan]))
        state = _state(gamma, override)
        got, ref = CapSet(caps).combine(state, u), combine(caps, state, u)
        assert CapSet(caps).upper_only
        assert got.lift == ref.lift == -math.inf
        assert (math.isnan(got.upper) and math.isnan(ref.upper)) or got.upper == ref.upper
        assert math.copysign(1.0, got.upper) == math.copysign(1.0, ref.upper)
        assert dict(got.each) == ref.each or any(math.isnan(b.upper) for b in ref.each.values())
        assert list(got.each) == list(ref.each)


def test_a_cap_with_a_lift_takes_the_generic_combination():
    state = _state(0.5, 1.0)
    for caps in ([BelowRequest(), Lift(0.4, 1.2)], [BelowRequest(), LiftingGammaDotMax(1.5)]):
        cap_set = CapSet(caps)
        assert not cap_set.upper_only
        got = cap_set.combine(state, 0.1)
        assert got == combine(caps, state, 0.1)
        assert got.lift in (0.4, 0.25) and got.upper == got.lift  # u = 0.1 yields to the lift


def test_the_bounds_by_name_are_formed_only_when_read():
    calls = []

    class Counted(BelowRequest):
        def upper(self, state, u):
            calls.append(u)
            return super().upper(state, u)

    cap_set = CapSet([GammaDotMax(1.5), Counted()])
    combined = cap_set.combine(_state(0.1, 1.0), 0.8)
    assert calls == [0.8] and combined.upper == 0.8
    assert combined.each.get("envelope") is None and "envelope" not in combined.each
    assert calls == [0.8]  # looking for a cap it does not have forms nothing
    assert combined.each["below_u"] == SpeedBounds(-math.inf, 0.8)
    assert combined.each.get("gamma_dot_max") == SpeedBounds(-math.inf, 1.5)
    assert len(combined.each) == 2 and calls == [0.8, 0.8]
    with pytest.raises(KeyError):
        combined.each["override"]


def test_the_caps_of_a_scaler_are_fixed_once_it_is_built(robot, circle, params):
    from drfctl.scaling.qp import QPScaler
    from drfctl.stream import SimulatedStream

    scaler = QPScaler(robot, SimulatedStream(robot, circle, params, 0.85), params)
    assert isinstance(scaler.caps, tuple)
    assert [cap.name for cap in scaler.caps] == [
        "gamma_dot_max",
        "end_of_path",
        "below_u",
        "override",
    ]


def test_an_upper_cap_says_its_upper_bound():
    from drfctl.scaling.caps import UpperCap

    class NoUpper(UpperCap):
        name, hard = "none", True

    with pytest.raises(TypeError, match="upper"):
        NoUpper()

    class Half(UpperCap):
        name, hard = "half", True

        def upper(self, state, u):
            return 0.5 * u

    assert Half().bounds(_state(0.1, 1.0), 0.8) == SpeedBounds(-math.inf, 0.4)
    assert CapSet([Half()]).combine(_state(0.1, 1.0), 0.8).upper == 0.4


def test_a_mapping_formed_when_read_says_how_it_is_formed():
    from drfctl.scaling.base import FormedWhenRead

    class Unformed(FormedWhenRead):
        pass

    with pytest.raises(TypeError, match="_form"):
        Unformed()

    class Squares(FormedWhenRead):
        __slots__ = ("formed",)

        def __init__(self):
            self._values, self.formed = None, 0

        def _form(self):
            self.formed += 1
            return {"two": 4, "three": 9}

    squares = Squares()
    assert squares.formed == 0
    assert squares["three"] == 9 and dict(squares) == {"two": 4, "three": 9}
    assert squares.formed == 1  # formed once, on the first read
