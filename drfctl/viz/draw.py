"""Rerun recordings of :class:`~drfctl.viz.sources.ViewSource` s: the blueprint and the
columnar logging (``send_columns``) on the ``t`` and ``cycle`` timelines."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin

from drfctl.errors import DrfctlError
from drfctl.mcapio.framing import KIND_RUN
from drfctl.outputs import atomic_path
from drfctl.robot import Robot
from drfctl.viz.sources import PLANES, ViewSource
from drfctl.viz.urdf import log_tool_axes, log_urdf_robot, urdf_file

NOMINAL_COLOR = (40, 90, 220)  # dashed blue in the paper's figures
LIMIT_COLOR = (90, 140, 255)
METHOD_COLORS = {
    "drf": (20, 20, 20),
    "fb": (220, 40, 40),
    "none": (40, 160, 60),
    "envelope": (30, 100, 230),
}
EXTRA_COLORS = [(230, 140, 0), (150, 60, 200), (0, 150, 160), (120, 120, 120)]
SATURATED_COLOR = (255, 120, 0)
OVERRIDE_COLOR = (200, 0, 200)
ENVELOPE_COLOR = (0, 150, 160)  # the look-ahead envelope's cap on gamma_dot


def skeleton(robot: Robot, qs: np.ndarray) -> list[np.ndarray]:
    """Kinematic skeleton per configuration: base, every joint origin, the tool frame."""
    model, data = robot.model, robot.data
    strips = []
    for q in qs:
        pin.forwardKinematics(model, data, q)
        tool = pin.updateFramePlacement(model, data, robot.frame_id).translation
        pts = [np.zeros(3)] + [data.oMi[i].translation.copy() for i in range(1, model.njoints)]
        strips.append(np.array([*pts, tool]))
    return strips


def _dashes(points: np.ndarray, every: int = 6) -> list[np.ndarray]:
    """A dashed line: every other run of ``every`` points."""
    return [points[i : i + every + 1] for i in range(0, len(points) - 1, 2 * every)]


def _labels(sources: list[ViewSource]) -> list[str]:
    labels, seen = [], set()
    for s in sources:
        base = re.sub(r"[^A-Za-z0-9_]+", "_", s.method or s.label)
        label = base if base not in seen else re.sub(r"[^A-Za-z0-9_]+", "_", s.label)
        while label in seen:
            label += "_"
        seen.add(label)
        labels.append(label)
    return labels


def _color(source: ViewSource, index: int) -> tuple[int, int, int]:
    return METHOD_COLORS.get(source.method, EXTRA_COLORS[index % len(EXTRA_COLORS)])


def blueprint(joint_names: list[str], plane: str, jerk: bool = False):
    import rerun.blueprint as rrb

    def joint_views(j: str) -> list:
        views = [
            rrb.TimeSeriesView(origin=f"joints/{j}/q", name=f"{j} position [rad]"),
            rrb.TimeSeriesView(origin=f"joints/{j}/qdot", name=f"{j} velocity [rad/s]"),
            rrb.TimeSeriesView(origin=f"joints/{j}/qddot", name=f"{j} acceleration [rad/s^2]"),
        ]
        if jerk:
            views.append(
                rrb.TimeSeriesView(origin=f"joints/{j}/qdddot", name=f"{j} jerk [rad/s^3]")
            )
        return views

    joint_tabs = [rrb.Vertical(*joint_views(j), name=j) for j in joint_names]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="robot and paths"),
                rrb.Spatial2DView(origin="plane", name=f"path in the {plane} plane"),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(
                    origin="speed",
                    name="speed ratio gamma_dot / gamma_dot_ref, u, envelope cap, speed override",
                ),
                rrb.Tabs(*joint_tabs, name="joints"),
                rrb.Horizontal(
                    rrb.TimeSeriesView(origin="errors/translation", name="path error [m]"),
                    rrb.TimeSeriesView(origin="errors/angle", name="angular error [rad]"),
                ),
                row_shares=[1, 2, 1],
            ),
            column_shares=[1, 1],
        ),
        collapse_panels=True,
    )


def write_recording(
    sources: list[ViewSource],
    save: Path | None,
    spawn: bool = False,
    connect: str | None = None,
) -> None:
    """Log ``sources`` into one Rerun recording, saved to ``save`` and/or sent to a viewer.

    ``save`` is claimed (unless the command claimed it already), written under its
    partial name and renamed into place once the recording is flushed and not empty."""
    if not sources:
        raise DrfctlError("nothing to view")
    if save is None:
        _write_recording(sources, None, spawn, connect)
        return
    # written to the partial name, its existence and size checked, then renamed into place
    with atomic_path(save, force=True, writer="the Rerun writer") as partial:
        _write_recording(sources, partial, spawn, connect)


def _write_recording(
    sources: list[ViewSource], save: Path | None, spawn: bool, connect: str | None = None
) -> None:
    import rerun as rr

    robot = sources[0].robot
    plane = sources[0].plane
    rec = rr.RecordingStream("drfctl", recording_id=None)
    bp = blueprint(robot.joint_names, plane, robot.limits.qdddot_max is not None)
    if save is not None:
        rec.save(save, default_blueprint=bp)
    if spawn:
        rec.spawn(default_blueprint=bp)
    if connect:  # a running viewer (drfctl view --connect)
        rec.connect_grpc(connect, default_blueprint=bp)
    a, b = PLANES[plane]

    # the nominal path once (static), dashed in the plane
    nom = sources[0].nominal_path
    rec.log(
        "world/nominal_path",
        rr.LineStrips3D([nom], colors=[NOMINAL_COLOR], radii=0.001),
        static=True,
    )
    rec.log(
        "plane/nominal",
        rr.LineStrips2D(_dashes(nom[:, [a, b]]), colors=[NOMINAL_COLOR], radii=0.0006),
        static=True,
    )
    _log_nominal_joints(rec, sources[0])
    # the first run's robot from its URDF (one model: the URDF's frame names are shared)
    with urdf_file(robot) as urdf:
        for index, (src, label) in enumerate(zip(sources, _labels(sources), strict=True)):
            if src.kind == KIND_RUN:
                model = urdf if index == 0 else None
                _log_run(rec, src, label, _color(src, index), (a, b), model)
            elif src.speed_override is not None:
                _log_stream_override(rec, src, label)
        rec.flush()  # on disk (meshes loaded) before the partial file is checked and renamed
    rec.disconnect()


def _log_stream_override(rec, src: ViewSource, label: str) -> None:
    """A recorded stream's speed override, as a step line on the run-time axis t."""
    import rerun as rr

    ov = src.speed_override
    t_last = max(float(ov.times[-1]) + 0.5, src.t_end)
    # a step function: 1 until the first sample, each value held until the next
    times = np.concatenate([[0.0], np.repeat(ov.times, 2), [t_last]])
    values = np.concatenate([[1.0, 1.0], np.repeat(ov.values, 2)])
    path = f"speed/{label}/override"
    _series_style(rec, path, OVERRIDE_COLOR, f"{label} speed override", 2.5)
    rr.send_columns(
        path,
        indexes=[rr.TimeColumn("t", duration=times)],
        columns=rr.Scalars.columns(scalars=values[: len(times)]),
        recording=rec,
    )


def _series_style(rec, path: str, color, name: str, width: float = 1.5) -> None:
    import rerun as rr

    rec.log(path, rr.SeriesLines(colors=[color], names=[name], widths=[width]), static=True)


def _log_nominal_joints(rec, src: ViewSource) -> None:
    """Nominal joint trajectory and limits, per joint and quantity, on the t timeline."""
    import rerun as rr

    nom, lim = src.nominal, src.robot.limits
    t_nom = rr.TimeColumn("t", duration=nom.gamma)
    t_span = max(src.t_end, float(src.t[-1]) if len(src.t) else 0.0) * 1.5 + 0.1
    ends = rr.TimeColumn("t", duration=[0.0, t_span])
    bounds = {
        "q": (lim.q_min, lim.q_max),
        "qdot": (-lim.qdot_max, lim.qdot_max),
        "qddot": (-lim.qddot_max, lim.qddot_max),
    }
    if lim.qdddot_max is not None:  # no nominal jerk (the trapezoid's is impulsive): limits
        for j, name in enumerate(src.robot.joint_names):
            for side, value in (("max", lim.qdddot_max[j]), ("min", -lim.qdddot_max[j])):
                path = f"joints/{name}/qdddot/limit_{side}"
                _series_style(rec, path, LIMIT_COLOR, f"limit {side}", 1.0)
                rr.send_columns(
                    path,
                    indexes=[ends],
                    columns=rr.Scalars.columns(scalars=[value, value]),
                    recording=rec,
                )
    for j, name in enumerate(src.robot.joint_names):
        for key, values in (("q", nom.q), ("qdot", nom.qdot), ("qddot", nom.qddot)):
            base = f"joints/{name}/{key}"
            _series_style(rec, f"{base}/nominal", (150, 150, 150), "nominal", 1.0)
            rr.send_columns(
                f"{base}/nominal",
                indexes=[t_nom],
                columns=rr.Scalars.columns(scalars=values[:, j]),
                recording=rec,
            )
            lo, hi = bounds[key]
            for side, value in (("max", hi[j]), ("min", lo[j])):
                _series_style(rec, f"{base}/limit_{side}", LIMIT_COLOR, f"limit {side}", 1.0)
                rr.send_columns(
                    f"{base}/limit_{side}",
                    indexes=[ends],
                    columns=rr.Scalars.columns(scalars=[value, value]),
                    recording=rec,
                )


def _log_run(
    rec, src: ViewSource, label: str, color, plane_axes: tuple[int, int], urdf: Path | None
) -> None:
    """One run; ``urdf``: its robot's URDF file to draw the model from (None: lines only)."""
    import rerun as rr

    a, b = plane_axes
    times = [rr.TimeColumn("t", duration=src.t), rr.TimeColumn("cycle", sequence=src.cycle)]

    def series(path: str, values: np.ndarray, name: str, col=color, width: float = 1.5) -> None:
        _series_style(rec, path, col, name, width)
        rr.send_columns(
            path, indexes=times, columns=rr.Scalars.columns(scalars=values), recording=rec
        )

    # 3D: the robot at every cycle, the performed path, the tool as a cursor
    rr.send_columns(
        f"world/runs/{label}/robot",
        indexes=times,
        columns=rr.LineStrips3D.columns(strips=skeleton(src.robot, src.q)),
        recording=rec,
    )
    rec.log(
        f"world/runs/{label}/robot",
        rr.LineStrips3D.from_fields(colors=[color], radii=[0.008]),
        static=True,
    )
    rec.log(
        f"world/runs/{label}/performed_path",
        rr.LineStrips3D([src.tool], colors=[color], radii=0.0007),
        static=True,
    )
    rr.send_columns(
        f"world/runs/{label}/tool",
        indexes=times,
        columns=rr.Points3D.columns(positions=src.tool),
        recording=rec,
    )
    if len(src.tool_rotation) == len(src.tool):
        log_tool_axes(rec, f"world/runs/{label}/tool_axes", src.tool, src.tool_rotation, times)
    if urdf is not None:
        log_urdf_robot(rec, f"world/runs/{label}/urdf", urdf, src.robot, src.q, times)
    rec.log(
        f"world/runs/{label}/tool",
        rr.Points3D.from_fields(colors=[color], radii=[0.006]),
        static=True,
    )
    # the working plane: performed path and cursor
    rec.log(
        f"plane/runs/{label}/performed",
        rr.LineStrips2D([src.tool[:, [a, b]]], colors=[color], radii=0.0004),
        static=True,
    )
    rr.send_columns(
        f"plane/runs/{label}/tool",
        indexes=times,
        columns=rr.Points2D.columns(positions=src.tool[:, [a, b]]),
        recording=rec,
    )
    rec.log(
        f"plane/runs/{label}/tool",
        rr.Points2D.from_fields(colors=[color], radii=[0.003]),
        static=True,
    )
    # speed ratio, with the cycles where a limit binds drawn over it
    series(f"speed/{label}/ratio", src.speed_ratio, f"{label} gamma_dot/gamma_dot_ref")
    series(f"speed/{label}/u", src.u, f"{label} u", tuple(int(0.5 * c + 110) for c in color), 1.0)
    sat = np.where(src.saturated, src.speed_ratio, np.nan)
    series(f"speed/{label}/saturated", sat, f"{label} limit active", SATURATED_COLOR, 3.0)
    if np.any(np.isfinite(src.envelope_cap)):  # the look-ahead envelope's braking cap
        name = f"{label} envelope cap"
        series(f"speed/{label}/envelope", src.envelope_cap, name, ENVELOPE_COLOR, 1.5)
    if np.any(src.override < 1.0):  # the safety system's cap, where it caps
        capped = np.where(src.override < 1.0, src.override, np.nan)
        series(f"speed/{label}/override", capped, f"{label} speed override", OVERRIDE_COLOR, 2.5)
    # joints
    quantities = [("q", src.q), ("qdot", src.qdot), ("qddot", src.qddot)]
    if src.qdddot is not None and src.robot.limits.qdddot_max is not None:
        quantities.append(("qdddot", src.qdddot))
    for j, name in enumerate(src.robot.joint_names):
        for key, values in quantities:
            series(f"joints/{name}/{key}/{label}", values[:, j], label)
    series(f"errors/translation/{label}", src.e_translation, f"{label} translation [m]")
    series(f"errors/angle/{label}", src.e_angle, f"{label} angle [rad]")
