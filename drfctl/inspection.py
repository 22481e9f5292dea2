"""``drfctl inspect``: what an MCAP file is, what it holds, and the metrics it implies.

The metrics of a run log are those of ``drfctl run`` (:func:`~drfctl.metrics.run_metrics`
on the run record rebuilt from the logged cycles), so the two print the same figures.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from drfctl.errors import DrfctlError
from drfctl.mcapio.cycles import CYCLE_TOPIC, CycleColumns
from drfctl.mcapio.framing import KIND_RUN, KIND_STREAM, McapContents, read_mcap
from drfctl.mcapio.recording import OVERRIDE_TOPIC, SETPOINT_TOPIC
from drfctl.mcapio.runlog import LoggedRun, open_run_log
from drfctl.metrics import run_metrics
from drfctl.robot import JointLimits
from drfctl.simulate import Trace

LIMIT_TOL = 1e-9  # relative tolerance above which a logged value exceeds a limit


def override_summary(cycles: CycleColumns, T: float) -> dict[str, Any] | None:
    """What the speed override did in a run: time under it, lowest value, delay recovered."""
    ov, e, gd = cycles.override, cycles.e_gamma, cycles.gamma_dot
    capped = ov < 1.0
    if not np.any(capped):
        return None
    last = int(np.flatnonzero(capped)[-1])
    return {
        "cycles_capped": int(np.sum(capped)),
        "time_capped_s": float(np.sum(capped) * T),
        "min_value": float(ov.min()),
        "gamma_dot_over_cap_max": float(np.max((gd - ov)[capped])),
        "delay_at_lift_s": float(e[last]),
        "delay_max_s": float(e.max()),
        "max_gamma_dot_after_lift": float(gd[last + 1 :].max()) if last + 1 < len(gd) else None,
    }


def cycles_exceeding(trace: Trace, lim: JointLimits) -> int:
    """Cycles where a position, velocity, acceleration or jerk exceeds its limit (relative
    tolerance :data:`LIMIT_TOL`)."""
    slack = LIMIT_TOL * (lim.q_max - lim.q_min)
    bad = (trace.q < lim.q_min - slack) | (trace.q > lim.q_max + slack)
    bad |= np.abs(trace.qdot) / lim.qdot_max > 1 + LIMIT_TOL
    bad |= np.abs(trace.qddot) / lim.qddot_max > 1 + LIMIT_TOL
    if lim.qdddot_max is not None:
        bad |= np.abs(trace.qdddot) / lim.qdddot_max > 1 + LIMIT_TOL
    return int(np.any(bad, axis=1).sum())


def run_report(run: LoggedRun) -> dict[str, Any]:
    """Status, metrics (as ``drfctl run`` prints them) and override of an opened run log."""
    report: dict[str, Any] = {"status": run.status}
    if run.record is None or run.cycles is None:
        return report
    trace = run.record.trace
    task = run.header.task or run.stream.name
    m = run_metrics(
        run.robot, run.record, task, run.method, run.params.singular_sigma, run.stream.path
    )
    report["duration_s"] = trace.t_real
    # the smallest sigma_min(J) of the run: NaN (null in --json) where the method does not
    # compute it (none)
    report["sigma_min_smallest"] = float(np.min(trace.sigma_min))
    report["metrics"] = m.as_dict() | {
        "cycles_exceeding_limits": cycles_exceeding(trace, run.robot.limits)
    }
    summary_ov = override_summary(run.cycles, trace.T)
    if summary_ov is not None:
        report["override"] = summary_ov
    return report


def _file_report(path: str | Path, contents: McapContents) -> dict[str, Any]:
    report: dict[str, Any] = {
        "file": str(path),
        "kind": contents.kind,
        "profile": contents.profile,
        "truncated": contents.truncated,
        "messages_recovered": contents.message_count,
    }
    if contents.truncated:
        report["truncation"] = contents.error
    report["channels"] = [
        {"topic": topic, "schema": contents.topic_schema(topic), "messages": len(msgs)}
        for topic, msgs in contents.messages.items()
    ]
    times = [t for msgs in contents.messages.values() for t, _ in msgs]
    report["duration_s"] = (max(times) - min(times)) * 1e-9 if times else 0.0
    main_topic = CYCLE_TOPIC if contents.kind == KIND_RUN else SETPOINT_TOPIC
    main = contents.messages.get(main_topic, [])
    if len(main) > 1:
        report["sample_period_s"] = float(np.median(np.diff([t for t, _ in main]))) * 1e-9
    report["metadata"] = {
        name: {k: v for k, v in values.items() if k != "toml"}
        for name, values in contents.metadata.items()
    }
    report["embedded_profiles"] = [
        name
        for name in ("robot_profile", "task_profile")
        if contents.metadata.get(name, {}).get("toml")
    ]
    report["attachments"] = {name: len(data) for name, data in contents.attachments.items()}
    return report


def inspect_file(path: str | Path) -> dict[str, Any]:
    """A report on one MCAP file (run log, controller stream, or foreign file)."""
    contents = read_mcap(path, tolerate_damage=True)
    report = _file_report(path, contents)
    if contents.damage is not None:  # what was read before it; nothing is rebuilt from it
        report["damage"] = str(contents.damage)
        report["metadata"] = {name: {} for name in report["metadata"]}  # names: unchecked
        return report
    if contents.kind == KIND_RUN:
        try:
            report |= run_report(open_run_log(path, contents))
        except DrfctlError as exc:  # a run log that cannot be rebuilt: what it holds only
            summary = contents.metadata.get("summary")
            report["status"] = summary.get("status") if summary else "unfinished"
            report["metrics_error"] = str(exc)
    elif contents.kind == KIND_STREAM:
        report["samples"] = len(contents.messages.get(SETPOINT_TOPIC, []))
        report["stream"] = contents.metadata.get("rp1_stream", {})
        rows = contents.messages.get(OVERRIDE_TOPIC, [])
        if rows:
            report["override_points"] = [
                [m.get("t"), m.get("value")] for _, m in rows if isinstance(m, dict)
            ]
    return report


def format_report(report: dict[str, Any]) -> str:
    """The human-readable form of :func:`inspect_file`."""
    lines = [f"{report['file']}: {report['kind']} (profile {report['profile']!r})"]
    if report["truncated"]:
        lines.append(
            f"  TRUNCATED: {report['messages_recovered']} messages recovered from the "
            f"intact chunks ({report.get('truncation')})"
        )
    if "damage" in report:
        lines.append(
            f"  DAMAGED: {report['messages_recovered']} messages read; commands that use "
            f"the file refuse it: {report['damage']}"
        )
    if "status" in report:
        lines.append(f"  status: {report['status']}")
    lines.append(
        f"  duration {report['duration_s']:.3f} s"
        + (
            f", sample period {report['sample_period_s'] * 1e3:.3g} ms"
            if "sample_period_s" in report
            else ""
        )
    )
    lines.append("  channels:")
    lines += [
        f"    {c['topic']:<20} {c['schema']:<22} {c['messages']:>7} messages"
        for c in report["channels"]
    ]
    meta = report["metadata"]
    if "drfctl" in meta:
        d = meta["drfctl"]
        lines.append(
            "  made by: drfctl "
            + d.get("version", "?")
            + ", "
            + " ".join(json.loads(d.get("command_line", "[]")))
        )
    for name in ("robot_profile", "task_profile"):
        if name in meta and meta[name].get("name"):
            lines.append(
                f"  {name.replace('_', ' ')}: {meta[name]['name']}"
                + (" (embedded)" if name in report["embedded_profiles"] else "")
            )
    if "scaling" in meta:
        lines.append("  scaling: " + ", ".join(f"{k}={v}" for k, v in meta["scaling"].items()))
    if "metrics" in report:
        m = report["metrics"]
        lines.append(
            f"  metrics over {m['cycles']} cycles: e_max {m['e_max_m']:.3e} m, e_mean "
            f"{m['e_mean_m']:.3e} m, angle max {m['e_max_rad']:.3e} rad, mean "
            f"{m['e_mean_rad']:.3e} rad" + f", t_real/t_end {m['t_ratio']:.3f}"
        )
        jerk = m["peak_jerk_ratio"]
        lines.append(
            f"  peak |qdot|/qdot_max {m['peak_vel_ratio']:.4f}, peak |qddot|/qddot_max "
            f"{m['peak_acc_ratio']:.4f}"
            + (f", peak |qdddot|/qdddot_max {jerk:.4f}" if jerk is not None else "")
            + f", cycles exceeding a limit: {m['cycles_exceeding_limits']}"
        )
    if "metrics_error" in report:
        lines.append(f"  no metrics: {report['metrics_error']}")
    if "override" in report:
        o = report["override"]
        after = o["max_gamma_dot_after_lift"]
        lines.append(
            f"  speed override: {o['cycles_capped']} cycles ({o['time_capped_s']:.3f} s) "
            f"capped, lowest {o['min_value']:g}, gamma_dot - cap <= "
            f"{o['gamma_dot_over_cap_max']:.3g}; delay {o['delay_at_lift_s']:.3f} s at the "
            f"last lift, max {o['delay_max_s']:.3f} s"
            + (f"; gamma_dot up to {after:.3f} after it" if after is not None else "")
        )
    if "samples" in report:
        s = report.get("stream", {})
        lines.append(
            f"  stream: {report['samples']} samples, task {s.get('task', '?')}, robot "
            f"{s.get('robot', '?')}, t_end {s.get('t_end', '?')} s"
        )
    if "override_points" in report:
        pts = ", ".join(f"{t:g} s: {v:g}" for t, v in report["override_points"])
        lines.append(f"  speed override (run time: allowed fraction): {pts}")
    return "\n".join(lines)
