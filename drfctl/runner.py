"""One run end to end: load the profiles, build the stream and the controller, simulate, measure."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path as FilePath

from drfctl.metrics import RunMetrics, run_metrics
from drfctl.profiles import ScalingParams, TaskProfile, load_robot, load_scaling, load_task
from drfctl.robot import Robot
from drfctl.scaling import make_controller
from drfctl.simulate import CycleHook, Trace, simulate
from drfctl.stream import SimulatedStream


@dataclass(frozen=True)
class RunResult:
    """A finished run: its inputs, every cycle and the summary metrics."""

    robot: Robot
    task: TaskProfile
    params: ScalingParams
    method: str
    stream: SimulatedStream
    trace: Trace
    metrics: RunMetrics


def run_case(
    robot: Robot,
    task: TaskProfile,
    params: ScalingParams,
    method: str,
    t_end: float,
    on_cycle: CycleHook | None = None,
) -> RunResult:
    """Scale ``task`` at nominal duration ``t_end`` [s] with ``method`` on ``robot``."""
    stream = SimulatedStream(robot, task, params, t_end)
    controller = make_controller(method, robot, stream, params)
    trace = simulate(robot, stream, controller, params, on_cycle)
    metrics = run_metrics(robot, stream.path, trace, task.name, method)
    return RunResult(robot, task, params, method, stream, trace, metrics)


def run_profiles(
    robot: str | FilePath = "er3a-c60",
    task: str | FilePath = "circle",
    scaling: str | FilePath = "paper",
    overrides: list[str] = (),
    method: str = "drf",
    t_end: float = 0.85,
) -> RunResult:
    """:func:`run_case` from profile names or paths."""
    return run_case(
        load_robot(robot), load_task(task), load_scaling(scaling, list(overrides)), method, t_end
    )
