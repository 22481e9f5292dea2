"""``drfctl inspect``: what an MCAP file is, what it holds, and the metrics it implies."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from drfctl.errors import DrfctlError
from drfctl.mcaplog import (
    CYCLE_TOPIC,
    KIND_RUN,
    KIND_STREAM,
    OVERRIDE_TOPIC,
    SETPOINT_TOPIC,
    read_mcap,
)

LIMIT_TOL = 1e-9  # relative tolerance above which a logged value exceeds a limit


def _limits(contents) -> dict[str, np.ndarray] | None:
    """The joint limits of the embedded robot profile, as resolved with its embedded URDF
    (limits a profile leaves out come from the URDF); None if they cannot be had."""
    from drfctl.recording import embedded_robot

    if not contents.metadata.get("robot_profile", {}).get("toml"):
        return None
    try:
        with tempfile.TemporaryDirectory() as tmp:
            lim = embedded_robot(contents, Path(tmp)).limits
    except DrfctlError:
        return None
    out = {"q_min": lim.q_min, "q_max": lim.q_max, "qdot_max": lim.qdot_max}
    out["qddot_max"] = lim.qddot_max
    if lim.qdddot_max is not None:
        out["qdddot_max"] = lim.qdddot_max
    return out


def override_summary(cycles: list[dict[str, Any]], T: float) -> dict[str, Any] | None:
    """What the speed override did in a run: time under it, lowest value, delay recovered."""
    ov = np.array([c.get("override", 1.0) for c in cycles])
    if not np.any(ov < 1.0):
        return None
    e = np.array([c.get("e_gamma", 0.0) for c in cycles])
    gd = np.array([c.get("gamma_dot", 0.0) for c in cycles])
    last = int(np.flatnonzero(ov < 1.0)[-1])
    after = slice(last + 1, None)
    return {
        "cycles_capped": int(np.sum(ov < 1.0)),
        "time_capped_s": float(np.sum(ov < 1.0) * T),
        "min_value": float(ov.min()),
        "gamma_dot_over_cap_max": float(np.max((gd - ov)[ov < 1.0])),
        "delay_at_lift_s": float(e[last]),
        "delay_max_s": float(e.max()),
        "max_gamma_dot_after_lift": float(gd[after].max()) if last + 1 < len(gd) else None,
    }


def cycle_metrics(
    cycles: list[dict[str, Any]],
    limits: dict[str, np.ndarray] | None,
    T: float,
    t_end: float | None,
) -> dict[str, Any]:
    """Metrics recomputed from logged cycle messages."""
    e = np.array([c.get("e_translation_m", np.nan) for c in cycles])
    a = np.array([c.get("e_angle_rad", np.nan) for c in cycles])
    out: dict[str, Any] = {
        "cycles": len(cycles),
        "e_max_m": float(np.nanmax(e)),
        "e_mean_m": float(np.nanmean(e)),
        "e_max_rad": float(np.nanmax(a)),
        "e_mean_rad": float(np.nanmean(a)),
    }
    if t_end:
        out["t_ratio"] = len(cycles) * T / t_end
    if limits is not None:
        q = np.array([c["q"] for c in cycles])
        qd = np.array([c["qdot"] for c in cycles])
        qdd = np.array([c["qddot"] for c in cycles])
        vel = np.abs(qd) / limits["qdot_max"]
        acc = np.abs(qdd) / limits["qddot_max"]
        span = limits["q_max"] - limits["q_min"]
        slack = LIMIT_TOL * span
        pos_bad = (q < limits["q_min"] - slack) | (q > limits["q_max"] + slack)
        bad = (vel > 1 + LIMIT_TOL) | (acc > 1 + LIMIT_TOL) | pos_bad
        out |= {"peak_vel_ratio": float(vel.max()), "peak_acc_ratio": float(acc.max())}
        if "qdddot_max" in limits and all("qdddot" in c for c in cycles):
            jerk = np.abs(np.array([c["qdddot"] for c in cycles])) / limits["qdddot_max"]
            bad |= jerk > 1 + LIMIT_TOL
            out["peak_jerk_ratio"] = float(jerk.max())
        out["cycles_exceeding_limits"] = int(np.any(bad, axis=1).sum())
    return out


def inspect_file(path: str | Path) -> dict[str, Any]:
    """A report on one MCAP file (run log, controller stream, or foreign file)."""
    contents = read_mcap(path)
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
    if contents.kind == KIND_RUN:
        summary = contents.metadata.get("summary")
        report["status"] = summary.get("status") if summary else "unfinished"
        scaling = contents.metadata.get("scaling", {})
        T = float(scaling.get("T", report.get("sample_period_s", 0.0)) or 0.0)
        t_end = contents.meta_json("drfctl", "t_end")
        cycles = [m for _, m in main]
        if cycles:
            report["metrics"] = cycle_metrics(cycles, _limits(contents), T, t_end)
            summary_ov = override_summary(cycles, T)
            if summary_ov is not None:
                report["override"] = summary_ov
    elif contents.kind == KIND_STREAM:
        report["samples"] = len(main)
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
            f"  metrics over {m['cycles']} logged cycles: e_max {m['e_max_m']:.3e} m, e_mean "
            f"{m['e_mean_m']:.3e} m, angle max {m['e_max_rad']:.3e} rad, mean "
            f"{m['e_mean_rad']:.3e} rad"
            + (f", t_real/t_end {m['t_ratio']:.3f}" if "t_ratio" in m else "")
        )
        if "peak_vel_ratio" in m:
            jerk = (
                f", peak |qdddot|/qdddot_max {m['peak_jerk_ratio']:.4f}"
                if "peak_jerk_ratio" in m
                else ""
            )
            lines.append(
                f"  peak |qdot|/qdot_max {m['peak_vel_ratio']:.4f}, peak |qddot|/"
                f"qddot_max {m['peak_acc_ratio']:.4f}{jerk}, cycles exceeding a limit: "
                f"{m['cycles_exceeding_limits']}"
            )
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
