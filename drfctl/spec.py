"""What a ``run`` or ``record`` asks for, and the defaults that turn it into a run.

:class:`RunSpec` holds the command line's choices as given (names or paths, ``None`` for
"default"); :meth:`RunSpec.resolve` applies the defaults rules once for every command: the
robot is the task's own (a bundled name, or a profile file beside the task; see
:func:`task_robot`), else ``er3a-c60``; t_end is the task's, else 0.85 s; the method
must be one of :data:`drfctl.scaling.METHODS`.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from drfctl.errors import DrfctlError, PoseOutOfReachError, ProfileError, UnknownMethodError
from drfctl.outputs import claim, default_log_name
from drfctl.override import SpeedOverride
from drfctl.profiles import (
    ScalingParams,
    TaskProfile,
    bundled,
    check_scaling,
    load_override,
    load_robot,
    load_scaling,
    load_task,
    parse_set,
)
from drfctl.profiles.scaling import SET_SOURCE
from drfctl.robot import Robot
from drfctl.runner import RunResult, run_logged, run_stream
from drfctl.scaling import METHODS
from drfctl.simulate import ProgressHook, cycle_budget
from drfctl.stream import SimulatedStream

if TYPE_CHECKING:
    from drfctl.mcapio.source import RunSource

DEFAULT_ROBOT = "er3a-c60"
DEFAULT_T_END = 0.85  # [s]
#: the sample period must resolve the task: below this many cycles of nominal time per
#: move, one cycle's step along the path is too long for the one-step QP, gamma jumps to
#: t_end before the tool has moved, and a run "ends" without having traversed its path
MIN_CYCLES_PER_MOVE = 4
MAX_MOVES = 200  # moves of one task: its plan check is a dense IK of 400 samples per move


def task_robot(task: TaskProfile) -> str | Path | None:
    """The robot a task names in its ``robot`` key: a bundled robot's name, or a robot
    profile file relative to the task's file (``ur10.toml``, or ``ur10`` for
    ``ur10.toml``); a name ending in ``.toml`` is always a file. None if the key is empty;
    :class:`~drfctl.errors.ProfileError` naming the task and the key if it names neither."""
    ref = task.robot
    if not ref:
        return None
    if not ref.endswith(".toml") and ref in bundled("robot"):
        return ref
    base = Path(task.source).parent
    for candidate in (base / ref, base / f"{ref}.toml"):
        if candidate.suffix == ".toml" and candidate.is_file():
            return candidate
    looked = base / (ref if ref.endswith(".toml") else f"{ref}.toml")
    raise ProfileError(
        task.source,
        "robot",
        f"{ref!r} is neither a bundled robot ({', '.join(bundled('robot'))}) nor a robot "
        f"profile file next to the task (no {looked})",
    )


def check_reach(robot: Robot, task: TaskProfile) -> None:
    """Every pose of ``task`` reachable by ``robot`` inside its joint limits, solved in
    task order from the robot's seed (multi-start IK, :mod:`drfctl.ik`), else
    :class:`~drfctl.errors.PoseOutOfReachError` naming the robot, the task and the pose."""
    import pinocchio as pin

    q = robot.q_seed
    for name, pose in task.poses.items():
        res = robot.ik(pin.SE3(pose.rotation, pose.position), q)
        if not res.converged:
            raise PoseOutOfReachError(
                robot.name,
                name,
                task.source,
                res.position_error_m,
                res.angle_error_rad,
                res.starts,
            )
        q = res.q


def robot_params(robot: Robot, scaling: str | Path, sets: list[str]) -> ScalingParams:
    """The scaling parameters of a run on ``robot``: the scaling profile's, then the robot
    profile's ``[scaling]`` table over them (its own braking and planner speeds, as
    ``profiles new`` writes them), then ``--set`` items ``sets`` over both."""
    if not robot.scaling:
        return load_scaling(scaling, sets)
    values = load_scaling(scaling).as_dict() | robot.scaling
    for item in sets:
        key, value = parse_set(item)
        values[key] = value
    return check_scaling(SET_SOURCE if sets else f"{robot.source} [scaling]", values)


def check_method(method: str) -> str:
    """``method`` if it names a scaling method, else :class:`UnknownMethodError`."""
    if method not in METHODS:
        raise UnknownMethodError(method, method_descriptions())
    return method


def method_descriptions() -> dict[str, str]:
    """Method name -> one-line description, from the registry."""
    return {name: description for name, (_, description) in METHODS.items()}


def resolve_out(out: str | Path, default_name: str) -> Path:
    """An output option as a file path: a name with the suffix of ``default_name`` (``.mcap``,
    ``.rrd``) is the file; anything else is a folder, existing or not (made when written),
    that gets ``default_name`` inside it. So ``--out runs`` and ``--out runs/`` are the same
    folder, and a file is always named with its suffix."""
    path = Path(out)
    suffix = Path(default_name).suffix
    if path.suffix.lower() == suffix and not str(out).endswith(("/", "\\")):
        return path
    return path / default_name


def output_path(out: str | Path | None, default_name: str, force: bool) -> Path | None:
    """An output option as a path (see :func:`resolve_out`), refused if the file exists and
    not ``force``; None if the option was not given."""
    if out is None:
        return None
    path = resolve_out(out, default_name)
    claim(path, force)
    return path


def check_resolution(t_end: float, T: float, moves: int) -> None:
    """Refuse a t_end [s] the sample period T [s] does not resolve: fewer than
    :data:`MIN_CYCLES_PER_MOVE` cycles per move."""
    need = MIN_CYCLES_PER_MOVE * moves * T
    if t_end < need * (1 - 1e-9):
        raise DrfctlError(
            f"--t-end: {t_end:g} s is {t_end / T:.3g} cycles of {T * 1e3:g} ms for {moves} "
            f"move(s); the sample period must resolve the task: at least "
            f"{MIN_CYCLES_PER_MOVE} cycles per move (t_end >= {need:g} s)"
        )


@dataclass(frozen=True)
class ResolvedRun:
    """A run's inputs loaded: robot, task, scaling parameters, t_end [s], the simulated
    RP-1 stream (with the speed override, if any) and the method."""

    robot: Robot
    task: TaskProfile
    params: ScalingParams
    t_end: float
    stream: SimulatedStream
    method: str

    @property
    def source(self) -> RunSource:
        """What a log or recording of this run embeds."""
        from drfctl.mcapio.source import RunSource  # the log's modules only where logged

        return RunSource.of(self.robot, self.task)

    def run(
        self,
        log: Path | None,
        command_line: list[str],
        force: bool,
        progress: ProgressHook | None = None,
    ) -> RunResult:
        """Run it, logged to ``log`` if given; ``progress`` as for
        :func:`~drfctl.simulate.simulate`."""
        args = (self.robot, self.stream, self.params, self.method, self.task.name)
        if log is None:
            return run_stream(*args, progress=progress)
        return run_logged(*args, log, self.source, command_line, force, progress)

    def render(self, result: RunResult, rrd: Path) -> None:
        """A Rerun recording of the run, from its record in memory."""
        from drfctl.viz import run_view, write_recording

        write_recording(
            [run_view("run", self.stream, self.method, self.task.plane, result.record)], rrd
        )

    def plan_summary(self) -> dict[str, float]:
        """The nominal plan: planner time t_plan [s], lambda = t_end / t_plan, and its peak
        velocity and acceleration ratios."""
        plan = self.stream.plan_check
        return {
            "t_plan": plan.t_plan,
            "lambda": self.t_end / plan.t_plan,
            "nominal_peak_vel_ratio": plan.peak_vel_ratio,
            "nominal_peak_acc_ratio": plan.peak_acc_ratio,
        }

    def method_summary(self, result: RunResult) -> dict[str, float]:
        """Method-specific figures: for ``envelope`` the time-optimal bound t_opt [s]
        (TOPP-RA, every move rest to rest) and the envelope's build time [s]."""
        if self.method != "envelope":
            return {}
        from drfctl.topp import time_optimal

        stream = self.stream
        t_opt = time_optimal(self.robot, stream.path, stream.q_start, stream.plan_digest).t_opt
        return {"t_opt": t_opt, "envelope_build_s": result.setup_s}

    @property
    def log_name(self) -> str:
        return default_log_name(self.task.name, self.method, self.t_end)

    @property
    def recording_name(self) -> str:
        return f"{self.task.name}_{self.t_end:.2f}.mcap"


@dataclass(frozen=True)
class RunSpec:
    """A run as asked for: profile names or paths, ``--set`` overrides, t_end [s] (None:
    the default), a speed override (CSV, TOML or bundled name) and the method."""

    task: str = "circle"
    robot: str | None = None
    scaling: str = "paper"
    sets: tuple[str, ...] = ()
    t_end: float | None = None
    override: str | None = None
    method: str = "drf"

    @classmethod
    def from_options(
        cls,
        task: str,
        robot: str | None,
        scaling: str,
        sets: list[str] | None,
        t_end: float | None,
        override: str | None,
        method: str = "drf",
    ) -> RunSpec:
        """The spec of command-line options (``sets`` may be None: no ``--set``)."""
        return cls(task, robot, scaling, tuple(sets or ()), t_end, override, method)

    def resolve(self) -> ResolvedRun:
        """Check the choices, apply the defaults and load everything."""
        check_method(self.method)
        if self.t_end is not None and not self.t_end > 0:
            raise DrfctlError(f"--t-end: must be > 0, got {self.t_end}")
        if self.t_end is not None and not math.isfinite(self.t_end):
            raise DrfctlError(f"--t-end: must be finite, got {self.t_end}")
        task = load_task(self.task)
        if len(task.moves) > MAX_MOVES:
            raise DrfctlError(
                f"{task.source}: {len(task.moves)} moves (a plan check of "
                f"{400 * len(task.moves)} IK samples); at most {MAX_MOVES} moves per task"
            )
        robot_ref: str | Path | None = self.robot
        if robot_ref is None:
            robot_ref = task_robot(task) or DEFAULT_ROBOT
        t_end = self.t_end if self.t_end is not None else task.t_end or DEFAULT_T_END
        robot = load_robot(robot_ref)
        if self.robot is not None and task.robot and task.robot != self.robot:
            print(
                f"drfctl: note: --robot {self.robot} replaces the robot of task {task.name} "
                f"({task.robot})",
                file=sys.stderr,
            )
        check_reach(robot, task)
        params = robot_params(robot, self.scaling, list(self.sets))
        check_resolution(t_end, params.T, len(task.moves))
        cycle_budget(params, t_end)  # before the stream, its samples and the log's path
        speed_override: SpeedOverride | None = (
            load_override(self.override) if self.override else None
        )
        stream = SimulatedStream(robot, task, params, t_end, speed_override)
        return ResolvedRun(robot, task, params, t_end, stream, self.method)
