"""One case run in a worker process (local or on a Ray node): texts in, one row out.

:func:`run_case` loads the case's profiles from the texts it carries (robots and tasks are
kept per process, so the look-ahead envelope and t_opt are computed once per robot and
task), runs it and returns its row: the case's parameters and the figures of ``drfctl run
--json`` (t_plan measured once per robot, task and planner at the reference duration:
t_base, else the task's t_end, else 0.85 s; lambda as the case asks it, else t_end /
t_plan), with t_opt, t_real/t_opt, status and wall time. A case that fails is a row with
its one-line error. With ``log`` the run's MCAP log comes back as bytes, for the caller.
"""

from __future__ import annotations

import hashlib
import io
import time
from collections.abc import Callable
from typing import Any, NamedTuple

from drfctl.errors import DrfctlError
from drfctl.sweep.cases import Case, Text

STATUS_OK = "ok"
STATUS_FAILED = "failed"
DEFAULT_T_REF = 0.85  # [s] the stream on which t_plan is measured when nothing else says
CACHE_SIZE = 16  # robots, tasks and plan figures kept per process
COMMAND_LINE = ["drfctl", "sweep"]


class Outcome(NamedTuple):
    """A finished case: its row, its run log (bytes, if asked for) and any extra values
    the caller's case function adds (e.g. the signals ``paper`` draws)."""

    row: dict[str, Any]
    log: bytes | None = None
    extra: dict[str, Any] | None = None


_cache: dict[tuple, Any] = {}


def _cached(key: tuple, make):
    if key not in _cache:
        if len(_cache) >= CACHE_SIZE:
            _cache.clear()
        _cache[key] = make()
    return _cache[key]


def _digest(t: Text | None) -> str:
    if t is None:
        return ""
    return hashlib.sha256(t.text.encode() + t.data).hexdigest()


def _robot(case: Case):
    from drfctl.profiles import load_robot_text

    return _cached(
        ("robot", _digest(case.robot), _digest(case.urdf)),
        lambda: load_robot_text(
            case.robot.text, case.robot.source, urdf=case.urdf.data, urdf_name=case.urdf.name
        ),
    )


def _params(case: Case):
    from drfctl.profiles import check_scaling, read_toml

    values = read_toml(case.scaling.text, case.scaling.source) | dict(case.scaling_values)
    return check_scaling(case.scaling.source, values)


def _override(case: Case):
    from drfctl.profiles import override_from_csv_text, override_from_toml_text

    if case.override is None:
        return None
    if case.override.name.lower().endswith(".csv"):
        return override_from_csv_text(case.override.text, case.override.source)
    return override_from_toml_text(case.override.text, case.override.source)


def _t_opt(key: tuple, robot, stream) -> float:
    from drfctl.stream import SimulatedStream
    from drfctl.topp import time_optimal

    # a task's bound is kept on disk under its plan's digest; a recording's is computed
    digest = stream.plan_digest if isinstance(stream, SimulatedStream) else None
    return _cached(
        ("t_opt", *key), lambda: time_optimal(robot, stream.path, stream.q_start, digest).t_opt
    )


def _task_run(case: Case, params):
    """The resolved run of a task case (the stream at its t_end) and its plan figures."""
    from drfctl.profiles import load_task_text
    from drfctl.simulate import cycle_budget
    from drfctl.spec import ResolvedRun, check_method, check_resolution
    from drfctl.stream import SimulatedStream

    check_method(case.method)
    robot = _robot(case)
    task = _cached(
        ("task", _digest(case.task)), lambda: load_task_text(case.task.text, case.task.source)
    )
    t_ref = case.t_base or task.t_end or DEFAULT_T_REF
    plan_key = (_digest(case.robot), _digest(case.urdf), _digest(case.task))
    t_plan = _cached(
        ("t_plan", *plan_key, params.planner_v_max, params.planner_a_max, t_ref),
        lambda: SimulatedStream(robot, task, params, t_ref).plan_check.t_plan,
    )
    if case.lam is not None:
        t_end = round(case.lam * t_plan, 6)
    elif case.t_base is not None:
        t_end = round(case.t_end / case.t_base * t_plan, 6)
    elif case.t_end is not None:
        t_end = case.t_end
    else:
        t_end = task.t_end or DEFAULT_T_REF
    check_resolution(t_end, params.T, len(task.moves))
    cycle_budget(params, t_end)
    stream = SimulatedStream(robot, task, params, t_end, _override(case))
    run = ResolvedRun(robot, task, params, t_end, stream, case.method)
    asked = case.lam if case.lam is not None else t_end / t_plan  # a grid's exact value
    plan = run.plan_summary() | {"t_plan": t_plan, "lambda": asked}
    return run, plan, plan_key


def _execute(case: Case, log: bool) -> tuple[dict[str, Any], Any, bytes | None]:
    """Run the case: (figures, RunResult, log bytes)."""
    from drfctl.mcapio.runlog import DEFER_CYCLES
    from drfctl.mcapio.source import RunSource
    from drfctl.runner import run_logged, run_stream

    params = _params(case)
    # a case's log is a memory buffer until the case ends: streaming it would keep nothing
    # of a killed worker, so its cycles are kept and written after the loop (keep_cycles;
    # past them a forked writer process fills its copy of the buffer and sends it back)
    buffer = io.BytesIO() if log else None
    if case.stream is not None:
        from drfctl.mcapio.recording import load_stream
        from drfctl.profiles import check_scaling
        from drfctl.spec import check_method

        check_method(case.method)
        robot = _robot(case) if case.robot is not None else None
        loaded = load_stream(case.stream.data, robot, _override(case), name=case.stream.source)
        stream = loaded.stream
        if "T" not in dict(case.scaling_values):  # the stream's own period, as replay does
            values = params.as_dict() | {"T": stream.sample_period}
            params = check_scaling(f"{case.stream.source} (sample period)", values)
        args = (stream.robot, stream, params, case.method, stream.name)
        if buffer is None:
            result = run_stream(*args)
        else:
            source = RunSource.of_recording(
                stream.robot, stream.name, loaded.task_toml, case.stream.name, case.stream.data
            )
            result = run_logged(*args, buffer, source, COMMAND_LINE, True, keep_cycles=DEFER_CYCLES)
        plan: dict[str, Any] = {}
        t_opt_key: tuple = (_digest(case.robot), _digest(case.urdf), _digest(case.stream))
        robot = stream.robot
    else:
        run, plan, t_opt_key = _task_run(case, params)
        if buffer is None:
            result = run.run(None, COMMAND_LINE, True)
        else:
            args = (run.robot, run.stream, run.params, run.method, run.task.name)
            result = run_logged(
                *args, buffer, run.source, COMMAND_LINE, True, keep_cycles=DEFER_CYCLES
            )
        robot, stream = run.robot, run.stream
    figures = result.metrics.as_dict() | plan
    try:
        t_opt = _t_opt(t_opt_key, robot, stream)
    except DrfctlError:
        t_opt = None
    figures["t_opt"] = t_opt
    figures["t_real_over_t_opt"] = None if t_opt is None else result.metrics.t_real / t_opt
    figures["envelope_build_s"] = result.setup_s
    return figures, result, None if buffer is None else buffer.getvalue()


def run_case(
    case: Case, log: bool = False, extras: Callable[[Any], dict[str, Any]] | None = None
) -> Outcome:
    """Run one case; a failure is a row with its one-line error (the sweep goes on).
    ``extras(result)`` (a module-level function, to travel to a worker) adds values from
    the finished :class:`~drfctl.runner.RunResult` to the outcome."""
    row = case.row_params()
    t0 = time.perf_counter()
    if case.error:
        return Outcome(row | {"status": STATUS_FAILED, "error": case.error, "wall_s": 0.0})
    extra = None
    try:
        figures, result, data = _execute(case, log)
        extra = extras(result) if extras is not None else None
    except DrfctlError as exc:
        error, figures, data = str(exc), {}, None
    except Exception as exc:  # an internal error is one case's row too, not the sweep's end
        error, figures, data = f"internal error: {type(exc).__name__}: {exc}", {}, None
    else:
        error = ""
    status = STATUS_FAILED if error else STATUS_OK
    row |= {"status": status, "error": error or None} | figures
    row["wall_s"] = time.perf_counter() - t0
    return Outcome(row, data, extra)
