"""A sweep's report: a summary table (Markdown) and figures (PNG, matplotlib imported here
only when drawing).

Figures: for each ``[report] heatmaps`` pair (x, y), a heat map of each report metric
(default e_max and t_real/t_opt) over x and y, one panel per value of the other axes the
block varies (e.g. lambda), from the blocks that vary both; and e_max against t_real/t_opt,
one colour per method.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from drfctl.outputs import atomic_path
from drfctl.sweep.spec import SweepSpec
from drfctl.sweep.worker import STATUS_OK

SUMMARY = "summary.md"
TRADEOFF = "emax_vs_t_opt.png"
LABELS = {
    "e_max_m": "e_max [m]",
    "e_mean_m": "e_mean [m]",
    "e_max_rad": "e_max [rad]",
    "t_ratio": "t_real / t_end",
    "t_real_over_t_opt": "t_real / t_opt",
    "max_delay_s": "largest delay [s]",
}
LOG_SCALE = {"e_max_m", "e_mean_m", "e_max_rad"}
MAX_PANELS = 8


def _ok(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in rows if r.get("status") == STATUS_OK]


def _median(values: list[float]) -> float:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(vals)) if vals else math.nan


def summary_markdown(spec: SweepSpec, rows: list[dict[str, Any]]) -> str:
    """One line per (block, method): runs, failures, medians and worst of the figures."""
    lines = [
        f"### Sweep {spec.name}: {len(rows)} cases",
        "",
        "| block | method | runs | failed | e_max [m] median | e_max [m] max | "
        "t_real/t_end median | t_real/t_opt median | t_real/t_opt max |",
        "|---" * 9 + "|",
    ]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((str(r.get("group")), str(r.get("method"))), []).append(r)
    for (group, method), rs in groups.items():
        ok = _ok(rs)
        e = [r["e_max_m"] for r in ok]
        tt = [r.get("t_real_over_t_opt") for r in ok]
        worst = max((v for v in tt if v is not None), default=math.nan)
        lines.append(
            f"| {group} | {method} | {len(rs)} | {len(rs) - len(ok)} | {_median(e):.2e} | "
            f"{max(e, default=math.nan):.2e} | {_median([r['t_ratio'] for r in ok]):.3f} | "
            f"{_median(tt):.3f} | {worst:.3f} |"
        )
    failed = [r for r in rows if r.get("status") != STATUS_OK]
    if failed:
        lines += [
            "",
            f"{len(failed)} failed case(s), first: {failed[0]['case']}: {failed[0].get('error')}",
        ]
    return "\n".join(lines) + "\n"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, out: Path) -> Path:
    with atomic_path(out, True) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    _plt().close(fig)
    return out


def _label(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def heatmap(spec: SweepSpec, rows: list[dict[str, Any]], x: str, y: str, out: Path) -> Path | None:
    """Heat maps of the report's metrics over axes x and y (None if no block varies both)."""
    from matplotlib.colors import LogNorm

    blocks = {b.name: b for b in spec.blocks if {x, y} <= set(b.varying())}
    ok = [r for r in _ok(rows) if r.get("group") in blocks]
    if not ok:
        return None
    first = next(iter(blocks.values()))
    others = [k for k in first.varying() if k not in (x, y)]
    panels = sorted({tuple(r.get(k) for k in others) for r in ok}, key=str)[:MAX_PANELS]
    xs = sorted({r[x] for r in ok})
    ys = sorted({r[y] for r in ok})
    metrics = spec.report.metrics
    plt = _plt()
    fig, axes = plt.subplots(
        len(metrics),
        len(panels),
        figsize=(1.0 + 0.75 * len(xs) * len(panels) + 1.2 * len(panels), 0.6 * len(ys) * 2 + 1.8),
        squeeze=False,
    )
    for (i, metric), (j, panel) in itertools.product(enumerate(metrics), enumerate(panels)):
        ax = axes[i, j]
        grid = np.full((len(ys), len(xs)), np.nan)
        for r in ok:
            if tuple(r.get(k) for k in others) == panel and r.get(metric) is not None:
                grid[ys.index(r[y]), xs.index(r[x])] = r[metric]
        finite = grid[np.isfinite(grid)]
        log = metric in LOG_SCALE and finite.size and finite.min() > 0
        norm = LogNorm(finite.min(), finite.max()) if log else None
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=norm)
        for (a, b), v in np.ndenumerate(grid):
            if np.isfinite(v):
                ax.text(
                    b,
                    a,
                    f"{v:.2g}" if log else f"{v:.2f}",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="black" if im.norm(v) > 0.6 else "white",  # readable on yellow
                )
        ax.set_xticks(range(len(xs)), [_label(v) for v in xs], fontsize=8)
        ax.set_yticks(range(len(ys)), [_label(v) for v in ys], fontsize=8)
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        title = ", ".join(f"{k} {_label(v)}" for k, v in zip(others, panel, strict=True))
        ax.set_title(f"{LABELS[metric]}" + (f" ({title})" if title else ""), fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    fig.suptitle(
        f"{spec.name}: {', '.join(LABELS[m] for m in metrics)} over {x} x {y}", fontsize=10
    )
    fig.tight_layout()
    return _save(fig, out)


def tradeoff(rows: list[dict[str, Any]], out: Path) -> Path | None:
    """e_max against t_real/t_opt, one colour per method (None without such rows)."""
    ok = [r for r in _ok(rows) if r.get("t_real_over_t_opt") is not None]
    if not ok:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for method in sorted({r["method"] for r in ok}):
        rs = [r for r in ok if r["method"] == method]
        ax.scatter(
            [r["t_real_over_t_opt"] for r in rs], [r["e_max_m"] for r in rs], s=14, label=method
        )
    ax.set_yscale("log")
    ax.set_xlabel("t_real / t_opt")
    ax.set_ylabel("e_max [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out)


def write_report(spec: SweepSpec, rows: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """summary.md and the figures into ``out_dir``; returns the files written."""
    written = []
    with atomic_path(out_dir / SUMMARY, True) as tmp:
        tmp.write_text(summary_markdown(spec, rows))
    written.append(out_dir / SUMMARY)
    for x, y in spec.report.heatmaps:
        path = heatmap(spec, rows, x, y, out_dir / f"heatmap_{x}_{y}.png")
        if path is not None:
            written.append(path)
    path = tradeoff(rows, out_dir / TRADEOFF)
    if path is not None:
        written.append(path)
    return written
