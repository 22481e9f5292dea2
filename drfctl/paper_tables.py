"""The paper's values (Tables I-III) and ours beside them: Markdown, CSV and JSON tables."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from drfctl.outputs import atomic_path

if TYPE_CHECKING:
    from drfctl.paper import CaseResult

METHODS = ("drf", "fb", "envelope")  # ours; the paper has the first two
SWEEPS = ("absolute", "relative")
PAPER_T_END = {"circle": (1.45, 1.25, 1.05, 0.85, 0.65), "pentagon": (2.2, 1.6, 1.0)}
T_BASE = {"circle": 1.45, "pentagon": 2.2}  # the paper's unscaled cases (Section IV)

# The paper's results for the circle task, by t_end and method.
# Table I: translation error e_max, e_mean [m]
PAPER_TABLE_I = {
    1.45: {"drf": (2.70e-4, 9.08e-5), "fb": (2.91e-4, 9.37e-5)},
    1.25: {"drf": (3.68e-4, 1.19e-4), "fb": (3.77e-3, 5.59e-4)},
    1.05: {"drf": (4.60e-4, 1.58e-4), "fb": (1.43e-2, 2.89e-3)},
    0.85: {"drf": (5.89e-4, 2.18e-4), "fb": (2.44e-2, 6.06e-3)},
    0.65: {"drf": (7.92e-4, 3.26e-4), "fb": (2.54e-2, 6.53e-3)},
}
# Table II: angular error e_max, e_mean [rad]
PAPER_TABLE_II = {
    1.45: {"drf": (1.65e-5, 5.68e-6), "fb": (1.72e-5, 5.92e-6)},
    1.25: {"drf": (2.18e-5, 6.88e-6), "fb": (2.89e-4, 3.82e-4)},
    1.05: {"drf": (2.69e-5, 7.71e-6), "fb": (1.01e-3, 2.01e-4)},
    0.85: {"drf": (2.96e-5, 8.45e-6), "fb": (1.87e-3, 4.17e-4)},
    0.65: {"drf": (2.96e-4, 8.81e-6), "fb": (1.99e-3, 4.45e-4)},
}
# Table III: t_real / t_end
PAPER_TABLE_III = {
    1.45: {"drf": 1.022, "fb": 1.003},
    1.25: {"drf": 1.067, "fb": 1.009},
    1.05: {"drf": 1.198, "fb": 1.312},
    0.85: {"drf": 1.368, "fb": 1.868},
    0.65: {"drf": 1.714, "fb": 2.400},
}


def _sci(x: float) -> str:
    return f"{x:.2e}"


def _lookup(
    results: list[CaseResult], task: str, sweep: str, paper_t: float, method: str
) -> CaseResult:
    return next(
        r
        for r in results
        if (r.case.task, r.case.sweep, r.case.paper_t_end, r.case.method)
        == (task, sweep, paper_t, method)
    )


LABELS = {"drf": "DRF", "fb": "FB", "envelope": "ENV"}
PAPER_METHODS = ("drf", "fb")  # the methods the paper reports


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def tables_markdown(results: list[CaseResult]) -> str:
    """Tables I-III in the paper's layout, ours beside the paper's, per sweep; pentagon.

    Our columns for every method of :data:`METHODS` (ENV: the look-ahead envelope, which the
    paper does not have), the paper's for DRF and FB.
    """
    lines: list[str] = []
    ours = [m for m in METHODS if any(r.case.method == m for r in results)]
    for sweep in SWEEPS:
        title = (
            "paper's t_end in seconds"
            if sweep == "absolute"
            else "same lambda = t_end / 1.45 s applied to this model's t_plan"
        )
        r0 = _lookup(results, "circle", sweep, 1.45, ours[0])
        lines += [
            f"### Circle task, {sweep} sweep ({title}; t_plan = {r0.t_plan:.3f} s, "
            f"t_opt = {r0.t_opt:.3f} s)",
            "",
        ]
        for label, key, paper, unit in (
            ("Table I: translation error", "m", PAPER_TABLE_I, "m"),
            ("Table II: angular error", "rad", PAPER_TABLE_II, "rad"),
        ):
            header = ["paper t_end [s]", "run t_end [s]"]
            header += [f"e_max {LABELS[m]}" for m in ours] + [f"e_mean {LABELS[m]}" for m in ours]
            header += [f"paper e_max {LABELS[m]}" for m in PAPER_METHODS]
            header += [f"paper e_mean {LABELS[m]}" for m in PAPER_METHODS]
            lines += [f"**{label}** [{unit}]", "", _row(header), "|---" * len(header) + "|"]
            for t in PAPER_T_END["circle"]:
                runs = [_lookup(results, "circle", sweep, t, m) for m in ours]
                cells = [f"{t:.2f}", f"{runs[0].case.t_end:.3f}"]
                cells += [_sci(r.metrics[f"e_max_{key}"]) for r in runs]
                cells += [_sci(r.metrics[f"e_mean_{key}"]) for r in runs]
                cells += [_sci(paper[t][m][0]) for m in PAPER_METHODS]
                cells += [_sci(paper[t][m][1]) for m in PAPER_METHODS]
                lines.append(_row(cells))
            lines.append("")
        header = ["paper t_end [s]", "run t_end [s]", *[LABELS[m] for m in ours]]
        header += [f"paper {LABELS[m]}" for m in PAPER_METHODS]
        header += [f"{LABELS[m]} t_real/t_opt" for m in ours]
        lines += [
            "**Table III: t_real / t_end** (and t_real / t_opt)",
            "",
            _row(header),
            "|---" * len(header) + "|",
        ]
        for t in PAPER_T_END["circle"]:
            runs = [_lookup(results, "circle", sweep, t, m) for m in ours]
            cells = [f"{t:.2f}", f"{runs[0].case.t_end:.3f}"]
            cells += [f"{r.metrics['t_ratio']:.3f}" for r in runs]
            cells += [f"{PAPER_TABLE_III[t][m]:.3f}" for m in PAPER_METHODS]
            cells += [f"{r.row()['t_real_over_t_opt']:.3f}" for r in runs]
            lines.append(_row(cells))
        lines.append("")
    lines += [
        "### Pentagon task (the paper reports it as figures only, Fig. 7)",
        "",
        "| sweep | paper t_end [s] | run t_end [s] | method | e_max [m] | e_mean [m] | "
        "e_max [rad] | e_mean [rad] | t_real/t_end | t_real/t_opt |",
        "|---" * 10 + "|",
    ]
    for sweep in SWEEPS:
        for t in PAPER_T_END["pentagon"]:
            for method in ours:
                r = _lookup(results, "pentagon", sweep, t, method)
                m = r.metrics
                lines.append(
                    f"| {sweep} | {t:.2f} | {r.case.t_end:.3f} | {LABELS[method]} | "
                    f"{_sci(m['e_max_m'])} | {_sci(m['e_mean_m'])} | {_sci(m['e_max_rad'])} | "
                    f"{_sci(m['e_mean_rad'])} | {m['t_ratio']:.3f} | "
                    f"{r.row()['t_real_over_t_opt']:.3f} |"
                )
    return "\n".join(lines) + "\n"


def write_tables(results: list[CaseResult], out_dir: Path) -> None:
    rows = [r.row() for r in results]
    with atomic_path(out_dir / "results.csv", True) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    paper_rows = [
        {"table": table, "t_end": t, "method": m, "value": ",".join(map(str, np.atleast_1d(v)))}
        for table, data in (("I", PAPER_TABLE_I), ("II", PAPER_TABLE_II), ("III", PAPER_TABLE_III))
        for t, by_method in data.items()
        for m, v in by_method.items()
    ]
    with atomic_path(out_dir / "paper_values.csv", True) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(paper_rows[0]))
        writer.writeheader()
        writer.writerows(paper_rows)
    with atomic_path(out_dir / "tables.md", True) as tmp:
        tmp.write_text(tables_markdown(results))
    with atomic_path(out_dir / "results.json", True) as tmp:
        tmp.write_text(json.dumps(rows, indent=1))
