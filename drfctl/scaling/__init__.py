"""Scaling methods: the per-cycle QP scaler, outer loops around it, and the unscaled baseline."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from drfctl.limits import JointBox, default_limits
from drfctl.params import ScalingParams
from drfctl.robot import Robot
from drfctl.scaling.base import Command, Controller, CycleState, Scaler, ScalerStep
from drfctl.scaling.caps import Cap
from drfctl.scaling.drf import PID, DelayRecovery, FlyWheel
from drfctl.scaling.feedforward import Feedforward
from drfctl.scaling.qp import QPProblem, QPScaler
from drfctl.scaling.safe import SafeScaler
from drfctl.scaling.unscaled import Unscaled
from drfctl.stream import ControllerStream

__all__ = [
    "METHODS",
    "PID",
    "Command",
    "Controller",
    "CycleState",
    "DelayRecovery",
    "Feedforward",
    "FlyWheel",
    "QPProblem",
    "QPScaler",
    "SafeScaler",
    "Scaler",
    "ScalerStep",
    "Unscaled",
    "make_controller",
]


def safe_qp(
    robot: Robot,
    stream: ControllerStream,
    p: ScalingParams,
    caps: Sequence[Cap] = (),
    lookahead: bool = False,
    override_hard: bool = True,
) -> SafeScaler:
    """The QP scaler behind the solver-fault fallback: what FB, DRF and the envelope scale
    with (``caps``, ``lookahead``, ``override_hard``: as for :class:`QPScaler`)."""
    box = JointBox(default_limits(robot.limits))
    qp = QPScaler(robot, stream, p, box, caps, lookahead, override_hard)
    return SafeScaler(qp, box, robot.limits.qddot_max, p.T)


def _drf(robot: Robot, stream: ControllerStream, p: ScalingParams) -> Controller:
    return DelayRecovery(safe_qp(robot, stream, p), p.K, p.Ki, p.Kd, p.Kf, p.Ff, p.T)


def _envelope(robot: Robot, stream: ControllerStream, p: ScalingParams) -> Controller:
    from drfctl.scaling.envelope import EnvelopeCap, stream_envelope

    envelope = stream_envelope(robot, stream, p.envelope_margin)
    scaler = safe_qp(
        robot,
        stream,
        p,
        caps=[EnvelopeCap(envelope, p.T, p.gamma_dot_max)],
        lookahead=True,
        override_hard=not p.envelope_override_decel,
    )
    return DelayRecovery(
        scaler,
        p.envelope_K,
        p.Ki,
        p.Kd,
        p.Kf,
        p.Ff,
        p.T,
        wind_on_cap=True,
        setup_s=envelope.build_s,
    )


def _fb(robot: Robot, stream: ControllerStream, p: ScalingParams) -> Controller:
    return Feedforward(safe_qp(robot, stream, p))


def _none(robot: Robot, stream: ControllerStream, p: ScalingParams) -> Controller:
    lim = robot.limits
    return Unscaled(stream, JointBox(default_limits(lim)), lim, p.T)


# method name -> (factory, one-line description)
METHODS: dict[str, tuple[Callable[[Robot, ControllerStream, ScalingParams], Controller], str]] = {
    "drf": (_drf, "delay-recovering loop + saturation fly-wheel around the QP (eqs. 6-7)"),
    "fb": (_fb, "feedback scaling QP (2)-(5) with u = gamma_dot_ref"),
    "envelope": (
        _envelope,
        "DRF around the QP with the look-ahead speed envelope (TOPP-RA controllable set)",
    ),
    "none": (_none, "nominal joint trajectory, velocities clipped into the limits"),
}


def make_controller(
    method: str, robot: Robot, stream: ControllerStream, params: ScalingParams
) -> Controller:
    """Build the controller of a method named in :data:`METHODS`."""
    return METHODS[method][0](robot, stream, params)
