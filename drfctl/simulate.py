"""The closed loop: a constrained kinematic robot model driven by a scaling controller.

The robot model is the paper's simulation model (Section IV-A): it integrates the commanded
joint velocity exactly, q_next = q + qdot T. The run ends at the first cycle after which it
is at rest at the end of the path (:func:`at_rest`: gamma at t_end, every joint's velocity
below ``rest_qdot`` and its acceleration below :data:`REST_QDDOT`, and the tool within
:data:`REST_POSITION_M` and :data:`REST_ANGLE_RAD` of the final pose x_d(t_end)), or fails
after a timeout. (A velocity test alone takes a joint swinging about the last pose, at the
instant it reverses, for a finished run.)

The run budget is timeout_factor x the feasible duration max(t_end, t_plan) + 1 s, t_plan
the stream's planner time at the robot's limits (simulated streams; t_end for the others).
t_plan costs a dense IK of the nominal path, so it is computed only if a run outlives the
budget of t_end alone; a budget above :data:`~drfctl.params.MAX_CYCLES` is refused before
any cycle (or before the extension).
"""

from __future__ import annotations

import gc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from drfctl.errors import DrfctlError, RunTimeoutError
from drfctl.linalg import KERNEL_ARGUMENT_ERRORS
from drfctl.params import MAX_CYCLES, ScalingParams
from drfctl.robot import Robot
from drfctl.rotations import angle_between
from drfctl.scaling.base import Command, Controller, CycleState, stacked_tool_poses
from drfctl.stream import ControllerStream

try:  # built at install (hatch_build.py); numpy without it
    from drfctl._kernels import integrate as _integrate
except ImportError:  # pragma: no cover - a source tree without the build step
    _integrate = None

CycleHook = Callable[[CycleState, Command], None]
#: called every :data:`PROGRESS_EVERY` cycles with (t [s], gamma [s], t_end [s])
ProgressHook = Callable[[float, float, float], None]
PROGRESS_EVERY = 500  # cycles between two calls of a progress hook (1 s of run at T = 2 ms)


#: the per-cycle scalar signals of a :class:`Trace`, in the order they are collected
SIGNALS = (
    "t",
    "gamma",
    "gamma_dot",
    "u",
    "u_f",
    "e_gamma",
    "solve_us",
    "sigma_min",
    "override",
    "gamma_dot_cap",
    "envelope_cap",
)


def _signals(state: CycleState, cmd: Command) -> tuple[float, ...]:
    """One cycle's values of :data:`SIGNALS`."""
    step = cmd.step
    return (
        state.t,
        state.gamma,
        cmd.gamma_dot,
        cmd.u,
        cmd.u_f,
        cmd.e_gamma,
        step.solve_time_us,
        step.sigma_min,
        state.override,
        step.gamma_dot_cap,
        step.envelope_cap,
    )


@dataclass(frozen=True)
class Trace:
    """Every cycle of a run, as arrays over the N cycles (index k, time t = k T).

    t [s], gamma [s] and q [rad] are the state at the start of the cycle; qdot [rad/s],
    gamma_dot [-], u, u_f [-] the command of the cycle; qddot [rad/s^2] = (qdot_k -
    qdot_{k-1}) / T; e_gamma [s] = t - gamma; solve_us [us] the solver time; sigma_min the
    smallest singular value of the tool Jacobian (NaN where the method does not compute it);
    override [-] the stream's speed override and gamma_dot_cap [-] the scaler's upper bound
    on gamma_dot of the cycle; envelope_cap [-] the look-ahead envelope's bound on gamma_dot
    (NaN for methods without it); qdddot [rad/s^3] = (qddot_k - qddot_{k-1}) / T.
    q_final [rad] and gamma_final [s] are the state after the last cycle; t_real [s] = N T.
    tool_positions (N, 3) [m] and tool_rotations (N, 3, 3): the tool poses at q where the
    scaler computed them in every cycle (the kinematics of its step), else None.
    """

    T: float
    t_end: float
    t: np.ndarray
    gamma: np.ndarray
    gamma_dot: np.ndarray
    u: np.ndarray
    u_f: np.ndarray
    e_gamma: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    solve_us: np.ndarray
    sigma_min: np.ndarray
    override: np.ndarray
    gamma_dot_cap: np.ndarray
    q_final: np.ndarray
    gamma_final: float
    envelope_cap: np.ndarray | None = None
    tool_positions: np.ndarray | None = None
    tool_rotations: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.envelope_cap is None:
            object.__setattr__(self, "envelope_cap", np.full(len(self.t), np.nan))

    @property
    def cycles(self) -> int:
        return len(self.t)

    @property
    def t_real(self) -> float:
        return self.cycles * self.T

    @property
    def qdddot(self) -> np.ndarray:
        """Commanded joint jerk (N, n) [rad/s^3], from rest (zero acceleration) before k = 0."""
        return np.diff(np.vstack([np.zeros(self.qddot.shape[1]), self.qddot]), axis=0) / self.T

    @property
    def q_all(self) -> np.ndarray:
        """Configurations q_0 .. q_N (N + 1, n), the final one included."""
        return np.vstack([self.q, self.q_final])


#: the largest joint acceleration [rad/s^2] of a run's last cycle: with |qdot| below
#: rest_qdot it bounds the previous cycle's velocity by rest_qdot + REST_QDDOT T (a joint that
#: reverses has its braking acceleration there, and the run goes on)
REST_QDDOT = 1.0
#: the largest distance [m] and angle [rad] of the tool from the final pose at the run's end
REST_POSITION_M = 1.0e-4
REST_ANGLE_RAD = 1.0e-3


def at_rest(
    robot: Robot,
    q_next: np.ndarray,
    qdot: np.ndarray,
    qddot: np.ndarray,
    rest_qdot: float,
    final: tuple[np.ndarray, np.ndarray],
) -> bool:
    """Whether the robot, commanded ``qdot`` [rad/s] with acceleration ``qddot`` [rad/s^2]
    and so at ``q_next`` [rad], is at rest at the final pose ``final`` (position [m],
    rotation matrix): velocities below ``rest_qdot``, accelerations below
    :data:`REST_QDDOT`, the tool within :data:`REST_POSITION_M` and :data:`REST_ANGLE_RAD`."""
    if np.max(np.abs(qdot)) > rest_qdot or np.max(np.abs(qddot)) > REST_QDDOT:
        return False
    position, rotation = final
    tool = robot.fk(q_next)
    if np.linalg.norm(tool.translation - position) > REST_POSITION_M:
        return False
    return angle_between(tool.rotation, rotation) <= REST_ANGLE_RAD


def feasible_duration(stream: ControllerStream) -> float:
    """max(t_end, t_plan) [s]: t_plan of a simulated stream's plan check, else t_end."""
    plan = getattr(stream, "plan_check", None)
    return max(stream.t_end, plan.t_plan) if plan is not None else stream.t_end


def cycle_budget(params: ScalingParams, duration: float) -> int:
    """The most cycles a run of feasible ``duration`` [s] may take; refused (one line that
    says how many) above :data:`~drfctl.params.MAX_CYCLES`."""
    T = params.T
    cycles = float(np.ceil((params.timeout_factor * duration + 1.0) / T))
    if not cycles <= MAX_CYCLES:
        raise DrfctlError(
            f"run budget of {cycles:.4g} cycles (timeout_factor {params.timeout_factor:g} x "
            f"{duration:g} s + 1 s at T = {T * 1e3:g} ms) is above the cap of {MAX_CYCLES} "
            "cycles; shorten t_end or raise T"
        )
    return int(cycles)


def integrate(
    q: np.ndarray, qdot: np.ndarray, qdot_prev: np.ndarray, T: float
) -> tuple[np.ndarray, np.ndarray]:
    """The robot model's cycle (Section IV-A): q_next = q + qdot T [rad] and the commanded
    acceleration qddot = (qdot - qdot_prev) / T [rad/s^2], as new arrays; in one compiled
    call (``integrate`` of drfctl/_kernels.c, the same bits) where the arrays allow it."""
    if _integrate is not None:
        q_next, qddot = np.empty(len(q)), np.empty(len(q))
        try:
            _integrate(q, qdot, qdot_prev, T, q_next, qddot)
            return q_next, qddot
        except KERNEL_ARGUMENT_ERRORS:  # not float64 (a scaler's own qdot), > 1-D
            pass
    return q + qdot * T, (qdot - qdot_prev) / T


@contextmanager
def collector_frozen() -> Iterator[None]:
    """The objects that exist before the block left out of the garbage collector's passes
    while it runs (``gc.freeze``, undone after it): a full collection that falls inside the
    control loop then walks only what the loop made (0.5 ms against 12-24 ms, measured in a
    100 s loop), not every module's objects. Nothing where the collector is off or the
    caller froze objects of its own (``gc.unfreeze`` would thaw them too)."""
    if not gc.isenabled() or gc.get_freeze_count():
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def simulate(
    robot: Robot,
    stream: ControllerStream,
    controller: Controller,
    params: ScalingParams,
    on_cycle: CycleHook | None = None,
    progress: ProgressHook | None = None,
) -> Trace:
    """Run the closed loop from the stream's start configuration until the task is done;
    ``progress`` is told (t, gamma, t_end) every :data:`PROGRESS_EVERY` cycles."""
    T, t_end, n = params.T, stream.t_end, robot.dof
    max_cycles = cycle_budget(params, t_end)
    q = stream.q_start.copy()
    qdot_prev = np.zeros(n)
    qddot_prev = np.zeros(n)
    gamma, gamma_dot_prev = 0.0, 0.0
    rows: list[tuple[float, ...]] = []
    # the reported tool poses kept apart, not the steps: a step is a NamedTuple, which the
    # garbage collector keeps tracking (only exact tuples are untracked), so that each of its
    # full passes walked every step so far (10-42 ms in a 100 s loop, measured)
    qs, qdots, tool_positions, tool_rotations = [], [], [], []
    done = False
    end = stream.setpoint(t_end)
    final = (np.asarray(end.position), np.asarray(end.rotation))
    with collector_frozen():  # see there: no full pass over every module's objects
        k = -1
        while True:
            k += 1
            if k >= max_cycles:
                budget = cycle_budget(params, feasible_duration(stream))
                if budget <= max_cycles:
                    break
                max_cycles = budget
            t = k * T
            if progress is not None and k % PROGRESS_EVERY == 0:
                progress(t, gamma, t_end)
            state = CycleState(
                k, t, q, qdot_prev, gamma, gamma_dot_prev, qddot_prev, stream.override(t)
            )
            cmd = controller.step(state)
            if on_cycle is not None:
                on_cycle(state, cmd)
            rows.append(_signals(state, cmd))
            qs.append(q)
            qdots.append(cmd.qdot)
            tool_positions.append(cmd.step.tool_position)
            tool_rotations.append(cmd.step.tool_rotation)
            q, qddot_prev = integrate(q, cmd.qdot, qdot_prev, T)
            gamma = min(gamma + cmd.gamma_dot * T, t_end)
            qdot_prev, gamma_dot_prev = cmd.qdot, cmd.gamma_dot
            if gamma >= t_end and at_rest(robot, q, cmd.qdot, qddot_prev, params.rest_qdot, final):
                done = True
                break
    if not done:
        raise RunTimeoutError(max_cycles * T, gamma, t_end)
    columns = dict(zip(SIGNALS, np.array(rows).T, strict=True))
    qdot_arr = np.array(qdots)
    qddot = np.diff(np.vstack([np.zeros(n), qdot_arr]), axis=0) / T
    poses = stacked_tool_poses(tool_positions, tool_rotations) or (None, None)
    return Trace(
        T=T,
        t_end=t_end,
        q=np.array(qs),
        qdot=qdot_arr,
        qddot=qddot,
        q_final=q,
        gamma_final=gamma,
        tool_positions=poses[0],
        tool_rotations=poses[1],
        **columns,
    )
