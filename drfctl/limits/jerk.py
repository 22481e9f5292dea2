"""Joint jerk limits, and the velocity and position limits made to respect them.

With a jerk limit J the acceleration cannot jump: it moves by at most J T per cycle. A
joint at its velocity limit must have brought its acceleration to zero in advance, and a
joint approaching its position limit must start braking while its deceleration can still
ramp up. The plain limits (4) and (3) with braking at qddot_max then ask for commands the
jerk box does not contain, so with a jerk limit they are replaced by the look-ahead forms
below. The acceleration and jerk boxes are the hard ones; they always meet, since the
previous acceleration lies inside [-qddot_max, qddot_max].
"""

from __future__ import annotations

import numpy as np

from drfctl.limits.base import VelocityBox

# margin on the braking capability assumed by the look-ahead of the position limit: the
# continuous-time stop below is planned with 90 % of qddot_max and qdddot_max, leaving the
# rest to absorb the difference between it and the sampled (zero-order hold) motion
BRAKING_MARGIN = 0.9
BISECTIONS = 16  # halvings of the admissible command range when braking at a limit


def _prev_accel(qdot_prev: np.ndarray, qddot_prev: np.ndarray | None) -> np.ndarray:
    return np.zeros_like(qdot_prev) if qddot_prev is None else qddot_prev


class JerkLimit:
    """-qdddot_max <= ((qdot - qdot_prev) / T - qddot_prev) / T <= qdddot_max [rad/s^3]."""

    name = "jerk"
    hard = True

    def __init__(self, qdddot_max: np.ndarray) -> None:
        self.qdddot_max = qdddot_max

    def velocity_box(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> VelocityBox:
        a = _prev_accel(qdot_prev, qddot_prev)
        step = self.qdddot_max * T
        return VelocityBox(qdot_prev + T * (a - step), qdot_prev + T * (a + step))


class JerkVelocityLimit:
    """|qdot| <= qdot_max now and while the acceleration ramps to zero at the jerk limit.

    With a = (qdot - qdot_prev) / T the joint speeds up by at most a^2 / (2 J) more before
    its acceleration is back to zero, so qdot + max(a, 0)^2 / (2 J) <= qdot_max (and the
    mirror image). Invariant: ramping a down by J T keeps it true, since
    v + T (a - J T) + (a - J T)^2 / (2 J) = v + a^2 / (2 J) - J T^2 / 2.
    """

    name = "velocity"
    hard = False

    def __init__(self, qdot_max: np.ndarray, qdddot_max: np.ndarray) -> None:
        self.qdot_max = qdot_max
        self.J = qdddot_max

    def velocity_box(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> VelocityBox:
        V, c = self.qdot_max, 1.0 / (2.0 * self.J * T * T)
        # largest x = qdot - qdot_prev > 0 with c x^2 + x <= V -+ qdot_prev
        room_up = np.maximum(V - qdot_prev, 0.0)
        room_down = np.maximum(V + qdot_prev, 0.0)
        up = (np.sqrt(1.0 + 4.0 * c * room_up) - 1.0) / (2.0 * c)
        down = (np.sqrt(1.0 + 4.0 * c * room_down) - 1.0) / (2.0 * c)
        return VelocityBox(np.maximum(qdot_prev - down, -V), np.minimum(qdot_prev + up, V))


def anticipate(
    lower: np.ndarray,
    upper: np.ndarray,
    qdot_prev: np.ndarray,
    wanted: np.ndarray,
    qdddot_max: np.ndarray,
    T: float,
) -> tuple[np.ndarray, np.ndarray]:
    """A velocity box narrowed so that ``wanted`` [rad/s] is approached with an acceleration
    that can ramp back to zero on arrival, |a| <= sqrt(2 J |dv|), dv = wanted - qdot_prev.

    A command clipped into the jerk box alone heads for its velocity at full acceleration
    and overshoots it by a^2 / (2 J); the property test found runs that kept cycling so at
    rest. Only the bound on the side of ``wanted`` moves, and never past the other one, so
    the box stays non-empty.
    """
    dv = wanted - qdot_prev
    reach = T * np.sqrt(2.0 * qdddot_max * np.abs(dv))  # [rad/s] this cycle
    upper = np.where(dv > 0.0, np.maximum(np.minimum(upper, qdot_prev + reach), lower), upper)
    lower = np.where(dv < 0.0, np.minimum(np.maximum(lower, qdot_prev - reach), upper), lower)
    return lower, upper


def stop_distance(v: np.ndarray, a: np.ndarray, A: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Distance [rad] a joint still travels in the + direction before it stops (v = 0).

    Time-optimal continuous braking from velocity ``v`` [rad/s] and acceleration ``a``
    [rad/s^2] with |qddot| <= A, |qdddot| <= J: the acceleration ramps down at J to at most
    -A, holds, and ramps back to zero as the velocity reaches zero. Zero when the joint
    does not move in the + direction any more.
    """
    v = np.asarray(v, dtype=float)
    a = np.asarray(a, dtype=float)

    def from_rest_accel(v0: np.ndarray) -> np.ndarray:  # stop from (v0 >= 0, a = 0)
        v0 = np.maximum(v0, 0.0)
        trapezoid = v0 * v0 / (2.0 * A) + v0 * A / (2.0 * J)
        triangle = v0 * np.sqrt(v0 / J)
        return np.where(v0 >= A * A / J, trapezoid, triangle)

    ap = np.maximum(a, 0.0)
    an = np.maximum(-a, 0.0)
    v0 = v + a * a / (2.0 * J)  # velocity once the acceleration has ramped (or had) to zero
    # a >= 0: ramp the acceleration down to zero first (t1 = a / J), then stop
    t1 = ap / J
    ramp = v * t1 + ap * t1 * t1 / 2.0 - J * t1**3 / 6.0
    speeding = ramp + from_rest_accel(v0)
    # a < 0 on the optimal stop from (v0, 0): what is left of that stop
    t0 = an / J
    braking = from_rest_accel(v0) - (v0 * t0 - J * t0**3 / 6.0)
    # a < 0 harder than needed (v < a^2 / (2 J)): v reaches zero while a ramps back up
    disc = np.maximum(a * a - 2.0 * J * v, 0.0)
    ts = np.maximum((an - np.sqrt(disc)) / J, 0.0)
    over = v * ts - an * ts * ts / 2.0 + J * ts**3 / 6.0
    hard_braking = np.where(v < a * a / (2.0 * J), over, braking)
    d = np.where(a >= 0.0, speeding, hard_braking)
    return np.maximum(d, 0.0)


class JerkPositionLimit:
    """q_min <= q <= q_max, with a jerk-limited stop always still possible.

    A command qdot is admitted if, from the state it leads to (q + qdot T, qdot,
    a = (qdot - qdot_prev) / T), the joint can stop before the limit with the braking of
    :func:`stop_distance` at BRAKING_MARGIN of its acceleration and jerk limits. The
    admitted commands form an interval; its end is found by bisection among the commands
    the acceleration and jerk limits allow (the end returned is admitted, so the bound errs
    on the safe side by at most (box width) / 2^BISECTIONS). Joints farther from the limit
    than any command could take them skip the search.
    """

    name = "position"
    hard = False

    def __init__(
        self,
        q_min: np.ndarray,
        q_max: np.ndarray,
        qdot_max: np.ndarray,
        qddot_max: np.ndarray,
        qdddot_max: np.ndarray,
    ) -> None:
        self.q_min = q_min
        self.q_max = q_max
        self.A = qddot_max
        self.J = qdddot_max
        self._v_max = qdot_max
        self._worst: dict[float, np.ndarray] = {}

    def velocity_box(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> VelocityBox:
        a_prev = _prev_accel(qdot_prev, qddot_prev)
        step = self.J * T
        lo = qdot_prev + T * np.maximum(-self.A, a_prev - step)
        hi = qdot_prev + T * np.minimum(self.A, a_prev + step)
        upper = self._end(q, qdot_prev, T, lo, hi, +1.0)
        lower = -self._end(-q, -qdot_prev, T, -hi, -lo, -1.0)
        return VelocityBox(lower, upper)

    def _worst_travel(self, T: float) -> np.ndarray:
        """[rad] the farthest any admitted command can still take the joint: one cycle at
        qdot_max + qddot_max T, then the stop from there at full acceleration."""
        if T not in self._worst:
            A, J = BRAKING_MARGIN * self.A, BRAKING_MARGIN * self.J
            v = np.asarray(self._v_max, dtype=float) + self.A * T
            self._worst[T] = v * T + stop_distance(v, self.A, A, J)
        return self._worst[T]

    def _end(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        lo: np.ndarray,
        hi: np.ndarray,
        sign: float,
    ) -> np.ndarray:
        """Largest admitted command in [lo, hi] toward the limit on the ``sign`` side
        (all arguments mirrored for the lower side); ``lo`` if none is admitted.

        Joints farther from the limit than any command could take them keep ``hi``, and so
        do those where ``hi`` is admitted; the others are braking against the limit and are
        bisected (BISECTIONS halvings of [lo, hi], ending on an admitted command).
        """
        limit = self.q_max if sign > 0 else -self.q_min
        # one cycle's joints (every array of their shape) need no broadcasting: the same
        # values without its views (a third of a redundant robot's jerk-limited box)
        one = q.ndim == 1 and q.shape == qdot_prev.shape == lo.shape == hi.shape == limit.shape
        shape = q.shape if one else np.broadcast(q, qdot_prev, lo, hi).shape

        def spread(x: np.ndarray) -> np.ndarray:
            return x if one and np.shape(x) == shape else np.broadcast_to(x, shape)

        room = spread(limit - q)
        near = room <= spread(self._worst_travel(T))
        best = np.array(spread(hi), dtype=float)
        if not near.any():
            return best
        A, J = BRAKING_MARGIN * self.A, BRAKING_MARGIN * self.J

        def admitted(v, prev, q_, lim, A_, J_):
            acc = (v - prev) / T
            return q_ + v * T + stop_distance(v, acc, A_, J_) <= lim

        args = [spread(x) for x in (qdot_prev, q, limit, A, J)]
        hi_ok = admitted(best, *args)
        search = near & ~hi_ok  # braking against the limit: bisect
        if not search.any():
            return best
        prev_s, q_s, lim_s, A_s, J_s = (x[search] for x in args)
        a = spread(lo)[search].astype(float)
        b = best[search]
        for _ in range(BISECTIONS):
            mid = 0.5 * (a + b)
            ok = admitted(mid, prev_s, q_s, lim_s, A_s, J_s)
            a = np.where(ok, mid, a)
            b = np.where(ok, b, mid)
        # the largest admitted command found, or lo (the hardest braking) when none is:
        # the admitted commands form an interval from below
        best[search] = a
        return best
