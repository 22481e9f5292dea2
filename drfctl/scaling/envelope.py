"""The look-ahead speed envelope: how fast gamma may run so the joints can still brake.

Before a run, TOPP-RA computes on the nominal joint path q(gamma), parametrised by
drfctl's own gamma (the nominal time, so TOPP-RA's path velocity *is* gamma_dot:
qdot = q' gamma_dot, qddot = q' gamma_ddot + q'' gamma_dot^2), the upper bound K_hi(gamma)
of the controllable set of gamma_dot^2 within the joint velocity and acceleration limits:
the largest speed from which the robot can still brake within its limits all the way to
the end of the path. Every cycle :class:`EnvelopeCap` turns it into bounds on v:

- a braking cap v <= sqrt(min K_hi) over the span the cycle can reach;
- a one-cycle reachability row v0 + T gdd_lo <= v <= v0 + T gdd_hi, with [gdd_lo, gdd_hi]
  the path accelerations the acceleration rows allow at the current speed v0; its lower end
  is a *lift*: where the nominal timing law brakes a joint harder than its limit, keeping
  the path needs gamma to run faster than u for a moment. Where no gamma_ddot meets the rows
  (at the stops, where q' = 0), only the braking cap applies.

The envelope is computed from exactly the limits the QP enforces, times (1 - margin).
The planner's timing law is self-similar in t_end (eq. 9): q_lambda(gamma) =
q_1(gamma / lambda), so one computation at unit duration serves every t_end,
cap_lambda(gamma) = lambda cap_1(gamma / lambda); it is cached per robot, task and limits.
TOPP-RA knows no jerk: with a jerk limit the envelope's accelerations are further reduced
by :data:`JERK_FACTOR` (a conservative margin; the joint box keeps the jerk limit itself).
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from drfctl.errors import EnvelopeError
from drfctl.linalg import KERNEL_ARGUMENT_ERRORS
from drfctl.planner import JointTrajectory, Planner, plan_grid, unit_joint_path
from drfctl.robot import JointLimits, Robot
from drfctl.scaling.base import CycleState
from drfctl.scaling.caps import SpeedBounds
from drfctl.stream import ControllerStream, SimulatedStream

try:  # the same scalar arithmetic compiled (drfctl/_kernels.c: the same bits)
    from drfctl._kernels import envelope_bounds as _envelope_bounds
    from drfctl._kernels import min_cap as _min_cap
    from drfctl._kernels import path_accel_range as _path_accel_range
except ImportError:  # pragma: no cover - a source tree without the build step
    _path_accel_range = _min_cap = _envelope_bounds = None

JERK_FACTOR = 0.8  # with a jerk limit: the envelope plans with 80 % of qddot_max
_FLAT = 1e-9  # [rad] |q'| below which a joint does not move with gamma (at the stops)


class _SampledPath:
    """A joint path given by samples of q, q', q'' (toppra's geometric-path interface).

    Evaluated only at its samples (the TOPP-RA grid), where it is exact; linear between.
    """

    def __init__(self, traj: JointTrajectory) -> None:
        self.s = traj.gamma
        self.values = (traj.q, traj.qdot, traj.qddot)

    @property
    def dof(self) -> int:
        return self.values[0].shape[1]

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.s[0], self.s[-1]])

    @property
    def waypoints(self) -> tuple[np.ndarray, np.ndarray]:
        return self.s, self.values[0]

    def __call__(self, ss: float | np.ndarray, order: int = 0) -> np.ndarray:
        ss = np.atleast_1d(np.asarray(ss, dtype=float))
        v = self.values[order]
        return np.column_stack([np.interp(ss, self.s, v[:, j]) for j in range(v.shape[1])])


@dataclass(frozen=True)
class SpeedEnvelope:
    """The envelope of one joint path of duration t_end [s].

    gamma (N,) [s]: grid; v_max (N,) [-]: sqrt(K_hi), the largest gamma_dot from which the
    path can still be braked within the limits; dq (N, n) [rad/s], ddq (N, n) [rad/s^2]:
    q' and q'' there; qdot_max, qddot_max: the limits it was built for (margin included);
    build_s [s]: the time its computation took (IK along the path where the envelope
    computed it, and TOPP-RA; toppra's import excluded), or its reading from the disk
    cache; 0 when scaled from the process's own.
    """

    t_end: float
    gamma: np.ndarray
    v_max: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    qdot_max: np.ndarray
    qddot_max: np.ndarray
    build_s: float = 0.0

    def scaled(self, t_end: float) -> SpeedEnvelope:
        """The envelope of the same path lasting ``t_end`` [s] (eq. 9 self-similarity)."""
        lam = t_end / self.t_end
        return SpeedEnvelope(
            t_end,
            self.gamma * lam,
            self.v_max * lam,
            self.dq / lam,
            self.ddq / lam**2,
            self.qdot_max,
            self.qddot_max,
        )

    # the per-cycle queries below run every control cycle: plain-Python bisection on lists
    # keeps them at a few microseconds (numpy on these short rows cost 4 times as much)
    @cached_property
    def _grid(self) -> list[float]:
        return self.gamma.tolist()

    @cached_property
    def _caps(self) -> list[float]:
        return self.v_max.tolist()

    @cached_property
    def _rows(self) -> list[list[float]]:
        return self.dq.tolist()

    @cached_property
    def _rows2(self) -> list[list[float]]:
        return self.ddq.tolist()

    @cached_property
    def _accel(self) -> list[float]:
        return self.qddot_max.tolist()

    @cached_property
    def _arrays(self) -> tuple[np.ndarray, ...]:
        """gamma, v_max, dq, ddq, qddot_max as the compiled kernels take them (C-contiguous
        float64)."""
        fields = (self.gamma, self.v_max, self.dq, self.ddq, self.qddot_max)
        return tuple(np.ascontiguousarray(a, dtype=float) for a in fields)

    def _index(self, gamma: float) -> tuple[int, float]:
        grid = self._grid
        i = min(max(bisect.bisect_right(grid, gamma) - 1, 0), len(grid) - 2)
        tau = (gamma - grid[i]) / (grid[i + 1] - grid[i])
        return i, min(max(tau, 0.0), 1.0)

    def cap_at(self, gamma: float) -> float:
        """sqrt(K_hi) [-] at ``gamma`` [s], linear between grid points, held at the ends."""
        i, tau = self._index(gamma)
        caps = self._caps
        return caps[i] + tau * (caps[i + 1] - caps[i])

    def min_cap(self, g0: float, g1: float) -> float:
        """The smallest sqrt(K_hi) [-] over [g0, g1] [s]."""
        if _min_cap is not None:  # the same scalar steps compiled (the same bits)
            grid, caps = self._arrays[:2]
            return _min_cap(grid, caps, g0, g1)
        grid = self._grid
        i0, i1 = bisect.bisect_right(grid, g0), bisect.bisect_right(grid, g1)
        ends = min(self.cap_at(g0), self.cap_at(g1))
        return min(ends, min(self._caps[i0:i1])) if i1 > i0 else ends

    def derivatives(self, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """q' [rad/s] and q'' [rad/s^2] at ``gamma`` [s] (linear between grid points)."""
        i, tau = self._index(gamma)
        dq, ddq = self.dq, self.ddq
        return dq[i] + tau * (dq[i + 1] - dq[i]), ddq[i] + tau * (ddq[i + 1] - ddq[i])

    def path_accel_range(self, gamma: float, v0: float) -> tuple[float, float]:
        """[gdd_lo, gdd_hi] [1/s]: the gamma_ddot that the acceleration rows
        |q' gdd + q'' v0^2| <= qddot_max allow at ``gamma`` and speed ``v0``; lo > hi when
        none does (a joint with q' = 0 whose q'' v0^2 exceeds its limit)."""
        i, tau = self._index(gamma)
        if _path_accel_range is not None:
            try:
                dq, ddq, qddot_max = self._arrays[2:]
                return _path_accel_range(dq, ddq, qddot_max, i, tau, v0, _FLAT)
            except KERNEL_ARGUMENT_ERRORS:  # more than 15 joints: Python
                pass
        dq0, dq1, ddq0, ddq1 = self._rows[i], self._rows[i + 1], self._rows2[i], self._rows2[i + 1]
        v2 = v0 * v0
        lo, hi = -math.inf, math.inf
        for a0, a1, b0, b1, A in zip(dq0, dq1, ddq0, ddq1, self._accel, strict=True):
            a = a0 + tau * (a1 - a0)  # q'_j
            b = (b0 + tau * (b1 - b0)) * v2  # q''_j v0^2
            if abs(a) > _FLAT:
                r1, r2 = (-A - b) / a, (A - b) / a
                if r1 > r2:
                    r1, r2 = r2, r1
                lo, hi = max(lo, r1), min(hi, r2)
            elif abs(b) > A:
                return math.inf, -math.inf
        return lo, hi


def envelope_limits(limits: JointLimits, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The velocity and acceleration limits the envelope plans with [rad/s, rad/s^2]."""
    scale = 1.0 - margin
    accel = limits.qddot_max * scale
    if limits.qdddot_max is not None:
        accel = accel * JERK_FACTOR
    return limits.qdot_max * scale, accel


def compute_envelope(
    traj: JointTrajectory, qdot_max: np.ndarray, qddot_max: np.ndarray, t_end: float
) -> SpeedEnvelope:
    """TOPP-RA's controllable sets on the sampled joint path ``traj`` (gamma grid [s]) of a
    path lasting ``t_end`` [s] (the grid may stop short of its ends).

    The end state is bounded from the acceleration rows (gamma_dot^2 <= qddot_max / |q''|
    where the path ends at rest, q' = 0), not padded to zero.
    """
    import toppra
    import toppra.algorithm
    import toppra.constraint

    toppra.setup_logging("WARNING")
    t0 = time.perf_counter()
    path = _SampledPath(traj)
    vel = toppra.constraint.JointVelocityConstraint(np.column_stack([-qdot_max, qdot_max]))
    acc = toppra.constraint.JointAccelerationConstraint(np.column_stack([-qddot_max, qddot_max]))
    instance = toppra.algorithm.TOPPRA([vel, acc], path, gridpoints=traj.gamma)
    ddq_end = np.abs(traj.qddot[-1])
    dq_end = np.abs(traj.qdot[-1])
    with np.errstate(divide="ignore"):
        sd_end = float(
            min(
                np.min(np.sqrt(qddot_max / np.maximum(ddq_end, 1e-12))),
                np.min(qdot_max / np.maximum(dq_end, 1e-12)),
            )
        )
    K = instance.compute_controllable_sets(0.0, sd_end)
    if not np.all(np.isfinite(K)) or np.any(K[:, 1] < 0):
        bad = int(np.flatnonzero(~np.isfinite(K[:, 1]) | (K[:, 1] < 0))[0])
        raise EnvelopeError(f"no controllable set at gamma = {traj.gamma[bad]:.4f} s")
    return SpeedEnvelope(
        t_end,
        traj.gamma.copy(),
        np.sqrt(K[:, 1]),
        traj.qdot.copy(),
        traj.qddot.copy(),
        qdot_max,
        qddot_max,
        time.perf_counter() - t0,
    )


_CACHE: dict[tuple, tuple[tuple[object, ...], SpeedEnvelope]] = {}
CACHE_SIZE = 16  # envelopes kept per process (a paper worker needs 2)
ENVELOPE_ENTRY = "envelope"  # the unit envelopes' kind in the disk cache (their v_max)


def planner_envelope(
    robot: Robot,
    planner: Planner,
    q_start: np.ndarray,
    margin: float,
    key: tuple,
    owners: tuple[object, ...] = (),
    digest: str | None = None,
) -> SpeedEnvelope:
    """The envelope of a planner's task at its t_end, computed once at unit duration per
    ``key`` (robot, task, planner parameters) and scaled (eq. 9). ``owners``: the objects
    whose ids the key holds, kept alive with the cache entry so no id is reused. Kept on
    disk too under ``digest`` (the unit joint path's, see
    :attr:`~drfctl.stream.SimulatedStream.plan_digest`; None: not kept there): its
    controllable sets, the same bits, so that a later run needs neither the IK nor toppra
    (whose import alone is ~1.2 s of CPU)."""
    qdot_max, qddot_max = envelope_limits(robot.limits, margin)
    full_key = (*key, margin, qdot_max.tobytes(), qddot_max.tobytes())
    hit = _CACHE.get(full_key)
    if hit is None:
        t0 = time.perf_counter()
        limits = (margin, qdot_max, qddot_max)
        env = _stored_envelope(robot, planner, q_start, key, owners, digest, limits)
        if env is None:
            import toppra  # noqa: F401  (its import, ~1 s once per process, is not the build)

            t0 = time.perf_counter()
            traj = unit_joint_path(robot, planner, q_start, key, owners, digest)
            env = compute_envelope(traj, qdot_max, qddot_max, 1.0)
            if digest is not None:
                from drfctl import cache

                cache.store(ENVELOPE_ENTRY, _envelope_digest(digest, limits), env.v_max)
        build_s = time.perf_counter() - t0  # IK along the path (unless kept) + TOPP-RA
        if len(_CACHE) >= CACHE_SIZE:
            del _CACHE[next(iter(_CACHE))]  # the oldest
        _CACHE[full_key] = (owners, env)  # kept alive: their ids are in the key
        return dataclasses.replace(env.scaled(planner.t_end), build_s=build_s)
    return hit[1].scaled(planner.t_end)


def _envelope_digest(digest: str, limits: tuple[float, np.ndarray, np.ndarray]) -> str:
    """The envelope's key on disk: the joint path's, the margin and the limits it plans
    with, and toppra's and scipy's versions (what TOPP-RA's numbers depend on beyond this
    package)."""
    from drfctl import cache

    margin, qdot_max, qddot_max = limits
    toppra, scipy = cache.distribution("toppra"), cache.distribution("scipy")
    return cache.digest(digest, float(margin), qdot_max, qddot_max, toppra, scipy)


def _stored_envelope(
    robot: Robot,
    planner: Planner,
    q_start: np.ndarray,
    key: tuple,
    owners: tuple[object, ...],
    digest: str | None,
    limits: tuple[float, np.ndarray, np.ndarray],
) -> SpeedEnvelope | None:
    """The unit envelope from the disk cache: its v_max kept there, q' and q'' from the unit
    joint path (kept, or stored, or computed); None where v_max is not kept."""
    if digest is None:
        return None
    from drfctl import cache

    unit = Planner(planner.path, 1.0, planner.v_max, planner.a_max)
    v_max = cache.load(ENVELOPE_ENTRY, _envelope_digest(digest, limits), len(plan_grid(unit)))
    if v_max is None or (v_max < 0).any():
        return None
    traj = unit_joint_path(robot, planner, q_start, key, owners, digest)
    _, qdot_max, qddot_max = limits
    return SpeedEnvelope(
        1.0,
        traj.gamma.copy(),
        v_max.copy(),
        traj.qdot.copy(),
        traj.qddot.copy(),
        qdot_max,
        qddot_max,
    )


def trajectory_envelope(traj: JointTrajectory, limits: JointLimits, margin: float) -> SpeedEnvelope:
    """The envelope of a recorded stream's joint trajectory (no cache)."""
    qdot_max, qddot_max = envelope_limits(limits, margin)
    return compute_envelope(traj, qdot_max, qddot_max, float(traj.gamma[-1]))


def stream_envelope(robot: Robot, stream: ControllerStream, margin: float) -> SpeedEnvelope:
    """The envelope of a stream's nominal joint path: a simulated RP-1 stream's from its
    planner (cached, scaled to its t_end), any other stream's from its joint trajectory."""
    if isinstance(stream, SimulatedStream):
        owners = (robot, stream.task)
        return planner_envelope(
            robot,
            stream.planner,
            stream.q_start,
            margin,
            stream.plan_key,
            owners,
            stream.plan_digest,
        )
    # q' and q'' by differences of the joint samples, recorded or solved by IK: a recording's
    # interpolated poses have no usable second derivative (slerp's is zero), so the analytic
    # J^-1 (x'' - J' q') of its setpoints would misplace the braking
    traj = stream.joint_trajectory
    g, q = traj.gamma, traj.q
    qdot = np.gradient(q, g, axis=0)
    sampled = JointTrajectory(g, q, qdot, np.gradient(qdot, g, axis=0))
    return trajectory_envelope(sampled, robot.limits, margin)


class EnvelopeCap:
    """The envelope as a cap on v for the QP (see the module docstring).

    Hard: u does not lift it. Its lower bound is the lift v >= v0 + T gdd_lo.
    """

    name = "envelope"
    hard = True

    def __init__(self, envelope: SpeedEnvelope, T: float, gamma_dot_max: float) -> None:
        self.envelope = envelope
        self.T = T  # [s]
        self.gamma_dot_max = gamma_dot_max

    def bounds(self, state: CycleState, u: float) -> SpeedBounds:
        env, T = self.envelope, self.T
        v0, g = state.gamma_dot_prev, state.gamma
        if _envelope_bounds is not None:  # bounds_of in one compiled call
            try:
                grid, caps, dq, ddq, accel = env._arrays
                lift, cap = _envelope_bounds(
                    grid, caps, dq, ddq, accel, g, v0, T, self.gamma_dot_max, _FLAT
                )
                return SpeedBounds(lift, cap)
            except KERNEL_ARGUMENT_ERRORS:  # more than 15 joints: Python
                pass
        return self.bounds_of(g, v0)

    def bounds_of(self, g: float, v0: float) -> SpeedBounds:
        """:meth:`bounds` at gamma ``g`` [s] and gamma_dot_prev ``v0`` [-] through the
        envelope's own queries: the reference of the compiled one."""
        env, T = self.envelope, self.T
        lo, hi = env.path_accel_range(g, v0)
        if lo <= hi:
            upper_reach = v0 + T * hi
            lift = max(v0 + T * lo, 0.0)
        else:  # no gamma_ddot meets the rows: the braking cap alone
            upper_reach, lift = math.inf, -math.inf
        span = T * min(upper_reach, self.gamma_dot_max)
        cap = min(env.min_cap(g, g + max(span, 0.0)), upper_reach)
        return SpeedBounds(min(lift, cap), cap)
