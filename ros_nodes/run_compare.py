"""Two recorded runs side by side (``hybrid-tunnel campaign compare``): their test points, how
they ended, their figures, and per signal the largest difference of the two on their common
ticks, with a plot of the root bending moment and the heave of both.

The runs are read as tables (:func:`msgs_py.bag.export.run_table`) and matched tick by tick on
their own time from the first measured state (``time_s``), over the ticks both have.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from msgs_py.bag.export import RunTable, run_table
from ros_nodes.run_dirs import read_summary, summary_value

SIGNALS = (
    "measured_heave_m",
    "measured_pitch_rad",
    "balance_force_z_n",
    "balance_moment_x_nm",
    "balance_moment_y_nm",
    "setpoint_heave_m",
    "setpoint_pitch_rad",
)
"""The signals compared, when both runs have them."""
FIGURES = (
    ("final_state",),
    ("test_point", "speed_m_s"),
    ("test_point", "gust", "amplitude_m_s"),
    ("j_metrics", "peak_root_bending_moment_nm"),
    ("j_metrics", "vs_freeflight_moment_x_nm", "normalized_peak_error"),
    ("fidelity", "estimated_error", "moment_x_nm"),
)


def _common(a: RunTable, b: RunTable) -> tuple[np.ndarray, np.ndarray]:
    """Row indices of the ticks both runs have, by their time from the first measured state."""
    ta = np.round(a.columns["time_s"] * 1e6).astype(np.int64)  # us: the grid's own resolution
    tb = np.round(b.columns["time_s"] * 1e6).astype(np.int64)
    _, ia, ib = np.intersect1d(ta, tb, return_indices=True)
    return ia, ib


def compare(run_a: Path, run_b: Path) -> dict[str, Any]:
    """The comparison (module docstring) as a dict: ``figures`` (name -> [a, b]), ``ticks``
    (each run's and the common ones) and ``signals`` (name -> largest absolute difference, and
    it over the larger of the two runs' peaks)."""
    a, b = run_table(run_a), run_table(run_b)
    sa, sb = read_summary(run_a), read_summary(run_b)
    ia, ib = _common(a, b)
    signals: dict[str, dict[str, float]] = {}
    for name in SIGNALS:
        if name not in a.columns or name not in b.columns or len(ia) == 0:
            continue
        xa, xb = a.columns[name][ia], b.columns[name][ib]
        finite = np.isfinite(xa) & np.isfinite(xb)
        if not finite.any():
            continue
        difference = float(np.max(np.abs(xa[finite] - xb[finite])))
        peak = float(max(np.max(np.abs(xa[finite])), np.max(np.abs(xb[finite]))))
        signals[name] = {
            "max_abs_difference": difference,
            "relative_to_peak": difference / peak if peak > 0 else 0.0,
        }
    return {
        "runs": [str(run_a), str(run_b)],
        "figures": {
            ".".join(keys): [summary_value(sa, *keys), summary_value(sb, *keys)] for keys in FIGURES
        },
        "ticks": {"a": len(a.stamps_ns), "b": len(b.stamps_ns), "common": len(ia)},
        "signals": signals,
        "_tables": (a, b, ia, ib),
    }


def format_comparison(result: dict[str, Any]) -> list[str]:
    a, b = result["runs"]
    lines = [f"A: {a}", f"B: {b}", f"{'figure':<58} {'A':>14} {'B':>14}"]
    for name, (va, vb) in result["figures"].items():
        cell = lambda v: "" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))  # noqa: E731
        lines.append(f"{name:<58} {cell(va):>14} {cell(vb):>14}")
    ticks = result["ticks"]
    lines.append(
        f"ticks: A {ticks['a']}, B {ticks['b']}, compared on the {ticks['common']} both have"
    )
    for name, d in result["signals"].items():
        lines.append(
            f"  {name:<24} largest |A - B| {d['max_abs_difference']:.4g} "
            f"({100 * d['relative_to_peak']:.3g} % of the larger peak)"
        )
    return lines


def write_plot(result: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b, ia, ib = result["_tables"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, name, unit in (
        (axes[0], "balance_moment_x_nm", "root bending moment (N m)"),
        (axes[1], "measured_heave_m", "measured heave (m)"),
    ):
        for table, rows, label, style in ((a, ia, "A", "-"), (b, ib, "B", "--")):
            if name in table.columns:
                ax.plot(
                    table.columns["time_s"][rows], table.columns[name][rows], style, label=label
                )
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
        ax.legend()
    axes[1].set_xlabel("time from the first measured state (s)")
    fig.suptitle("campaign compare: A solid, B dashed")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
