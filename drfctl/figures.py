"""Static figures of ``drfctl paper`` (matplotlib, Agg): the paper's Fig. 1a, 5, 6 and 7."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drfctl.outputs import atomic_path
from drfctl.paper import CaseResult
from drfctl.viz import PLANES

NOMINAL = dict(color="#2850dc", ls="--", lw=1.2, label="nominal")
STYLE = {
    "drf": dict(color="black", lw=1.1, label="DRF"),
    "fb": dict(color="#dc2828", lw=1.1, label="FB"),
    "envelope": dict(color="#1e64e6", lw=1.1, label="envelope"),
}
DRAW_ORDER = ("fb", "drf", "envelope")  # the last drawn on top


def _methods(results: list[CaseResult]) -> list[str]:
    """The methods of the sweep, in drawing order."""
    present = {r.case.method for r in results}
    return [m for m in DRAW_ORDER if m in present]


LIMIT = dict(color="#2850dc", ls="--", lw=0.8)


def _pick(results: list[CaseResult], task: str, sweep: str, t: float, method: str):
    return next(
        r
        for r in results
        if (r.case.task, r.case.sweep, r.case.paper_t_end, r.case.method)
        == (task, sweep, t, method)
    )


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def paths_figure(
    results, nominal_paths, task: str, sweep: str, t_ends, plane: str, out: Path, title: str
) -> Path:
    """Performed paths in the working plane, nominal vs each method (Fig. 5 / Fig. 7)."""
    plt = _plt()
    a, b = PLANES[plane]
    fig, axes = plt.subplots(1, len(t_ends), figsize=(4.2 * len(t_ends), 4.2))
    for ax, t in zip(np.atleast_1d(axes), t_ends, strict=True):
        nom = nominal_paths[task]
        ax.plot(nom[:, a], nom[:, b], **NOMINAL)
        for method in _methods(results):
            r = _pick(results, task, sweep, t, method)
            ax.plot(r.tool[:, a], r.tool[:, b], **STYLE[method])
        r = _pick(results, task, sweep, t, "drf")
        ax.set_title(f"paper t_end {t:g} s (run {r.case.t_end:.3f} s)", fontsize=9)
        ax.set_xlabel(f"{plane[0]} [m]")
        ax.set_ylabel(f"{plane[1]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(out, True) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip("."))
    plt.close(fig)
    return out


def joints_figure(results, nominal, limits, sweep: str, t: float, out: Path) -> Path:
    """Joints 1-3: position, velocity, acceleration with nominal and limits (Fig. 6)."""
    plt = _plt()
    fig, axes = plt.subplots(3, 3, figsize=(12, 8), sharex=True)
    runs = {m: _pick(results, "circle", sweep, t, m) for m in _methods(results)}
    keys = (
        ("q", "position [rad]", limits.q_min, limits.q_max),
        ("qdot", "velocity [rad/s]", -limits.qdot_max, limits.qdot_max),
        ("qddot", "acceleration [rad/s^2]", -limits.qddot_max, limits.qddot_max),
    )
    for row, (key, label, lo, hi) in enumerate(keys):
        for j in range(3):
            ax = axes[row, j]
            ax.plot(
                nominal.gamma,
                getattr(nominal, key)[:, j],
                color="gray",
                ls="-.",
                lw=1.0,
                label="nominal",
            )
            for method, r in runs.items():
                ax.plot(r.t, getattr(r, key)[:, j], **STYLE[method])
            ax.axhline(lo[j], **LIMIT)
            ax.axhline(hi[j], **LIMIT)
            if row == 0:
                ax.set_title(f"joint {j + 1}", fontsize=10)
            if j == 0:
                ax.set_ylabel(label)
            if row == 2:
                ax.set_xlabel("t [s]")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    run_t = runs["drf"].case.t_end
    fig.suptitle(
        f"Circle, {sweep} sweep, paper t_end {t:g} s (run {run_t:.3f} s): joints 1-3;"
        " dashed blue: limits",
        fontsize=10,
    )
    fig.tight_layout()
    with atomic_path(out, True) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip("."))
    plt.close(fig)
    return out


def speed_figure(results, sweep: str, t: float, out: Path) -> Path:
    """Speed ratio gamma_dot / gamma_dot_ref over time (Fig. 1a)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for method in _methods(results):
        r = _pick(results, "circle", sweep, t, method)
        ax.plot(r.t, r.speed_ratio, **STYLE[method])
    ax.axhline(1.0, color="gray", lw=0.8)
    r = _pick(results, "circle", sweep, t, "drf")
    ax.set_title(
        f"Speed ratio, circle, {sweep} sweep, paper t_end {t:g} s (run {r.case.t_end:.3f} s)",
        fontsize=10,
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("gamma_dot / gamma_dot_ref")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(out, True) as tmp:
        fig.savefig(tmp, dpi=110, format=out.suffix.lstrip("."))
    plt.close(fig)
    return out


def write_figures(results: list[CaseResult], out_dir: Path, robot, streams) -> list[Path]:
    """All figures of the sweep, for both sweeps. ``streams``: task -> nominal stream at the
    relative and absolute 0.85 s circle case, keyed by (task, sweep)."""
    paths = {task: s.path.sample_positions(300) for (task, _), s in streams.items()}
    out: list[Path] = []
    for sweep in ("relative", "absolute"):
        out.append(
            paths_figure(
                results,
                paths,
                "circle",
                sweep,
                (1.25, 0.85, 0.65),
                "xy",
                out_dir / f"fig5_circle_paths_{sweep}.png",
                f"Circle task, {sweep} sweep: performed paths in the xy plane",
            )
        )
        out.append(
            paths_figure(
                results,
                paths,
                "pentagon",
                sweep,
                (2.2, 1.6, 1.0),
                "yz",
                out_dir / f"fig7_pentagon_paths_{sweep}.png",
                f"Pentagon task, {sweep} sweep: performed paths in the yz plane",
            )
        )
        out.append(
            joints_figure(
                results,
                streams[("circle", sweep)].joint_trajectory,
                robot.limits,
                sweep,
                0.85,
                out_dir / f"fig6_joints_{sweep}.png",
            )
        )
        out.append(speed_figure(results, sweep, 0.85, out_dir / f"fig1a_speed_{sweep}.png"))
    return out
