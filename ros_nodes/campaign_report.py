"""The report of a test campaign (:mod:`ros_nodes.campaign`): a table of its points and plots of
their figures against each varied field, beside the offline prediction of each point.

Written into the campaign's directory: ``report.csv`` and ``report.md`` (one row per point: its
values, how it ended, the peak root bending moment, the root-moment error against free flight,
the run's own estimate of it, and the offline prediction of that error: ``simulate hybrid`` of
the point's config, the same loop without ROS) and, per varied field, ``report_<field>.png``
(the measured and predicted root-moment error against that field, one line per combination of
the others).
"""

from __future__ import annotations

import csv
import itertools
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ros_nodes.campaign import index_rows
from sim_core.campaign import Campaign
from sim_core.studies.simulation import simulate_hybrid

HEADER = (
    "state",
    "peak_root_bending_moment_nm",
    "moment_error_percent",
    "estimated_moment_error_percent",
    "offline_moment_error_percent",
)


def _percent(value: Any) -> float | None:
    return None if value is None else 100.0 * float(value)


def offline_errors(campaign: Campaign, progress: Callable[[int, int], None] | None = None) -> dict:
    """Each feedback point's root-moment error as the offline loop predicts it (point name ->
    fraction; None for a feedforward campaign or a point whose offline run faulted)."""
    out: dict[str, float | None] = {}
    for i, point in enumerate(campaign.points):
        if campaign.mode != "feedback":
            out[point.name] = None
            continue
        summary = simulate_hybrid(point.config).summary
        faulted = summary["fault"] or summary["guard_fault"]
        error = summary["vs_freeflight_moment_x_nm"]["normalized_peak_error"]
        out[point.name] = None if faulted else float(error)
        if progress is not None:
            progress(i + 1, len(campaign.points))
    return out


def report_rows(out: Path, campaign: Campaign, offline: dict[str, float | None]) -> list[dict]:
    """One row per point of the campaign (a point not run yet: state ``not run``)."""
    ran = {row["name"]: row for row in index_rows(out)}
    rows = []
    for point in campaign.points:
        row = ran.get(point.name, {})
        rows.append(
            {
                "point": point.name,
                **{key: value for key, value in point.values.items()},
                "state": row.get("state", "not run"),
                "peak_root_bending_moment_nm": row.get("peak_root_bending_moment_nm"),
                "moment_error_percent": _percent(row.get("moment_error")),
                "estimated_moment_error_percent": _percent(row.get("estimated_moment_error")),
                "offline_moment_error_percent": _percent(offline.get(point.name)),
                "run_dir": row.get("run_dir"),
            }
        )
    return rows


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def write_tables(out: Path, campaign: Campaign, rows: list[dict]) -> list[Path]:
    """report.csv and report.md."""
    columns = ["point", *campaign.varied, *HEADER]
    csv_path = out / "report.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for row in rows:
            writer.writerow(["" if row.get(c) is None else row.get(c) for c in columns])
    md_path = out / "report.md"
    lines = [
        f"# Campaign {campaign.path.name}: {campaign.mode} on the {campaign.clock} clock",
        "",
        "| " + " | ".join(columns) + " |",
        "|" + "---|" * len(columns),
    ]
    lines += ["| " + " | ".join(_cell(row.get(c)) for c in columns) + " |" for row in rows]
    md_path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [csv_path, md_path]


def write_plots(out: Path, campaign: Campaign, rows: list[dict]) -> list[Path]:
    """report_<field>.png per varied field (numeric ones)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for key in campaign.varied:
        values = [value for k, values in campaign.vary if k == key for value in values]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            continue
        others = [k for k in campaign.varied if k != key]
        groups = sorted({tuple(row[k] for k in others) for row in rows}, key=repr)
        fig, ax = plt.subplots(figsize=(7, 4.5))
        colours = itertools.cycle(plt.rcParams["axes.prop_cycle"].by_key()["color"])
        for group in groups:
            members = [row for row in rows if tuple(row[k] for k in others) == group]
            members.sort(key=lambda row: row[key])
            label = ", ".join(
                f"{k.split('.', 1)[1]} {v}" for k, v in zip(others, group, strict=True)
            )
            colour = next(colours)
            for column, style, what in (
                ("moment_error_percent", "o-", "run"),
                ("offline_moment_error_percent", "x--", "offline"),
            ):
                points = [(row[key], row[column]) for row in members if row[column] is not None]
                if points:
                    xs, ys = zip(*points, strict=True)
                    ax.plot(xs, ys, style, color=colour, label=f"{what} {label}".strip())
        ax.set_xlabel(key)
        ax.set_ylabel("root-moment error against free flight (%)")
        ax.set_title(f"{campaign.path.name}: root-moment error against {key}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        path = out / f"report_{key.replace('.', '_')}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
