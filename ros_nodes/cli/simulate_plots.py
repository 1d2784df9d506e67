"""Time-history plots of offline runs (``freeflight.png``, ``clamped.png``, ``hybrid.png``).

Each panel draws the run; the clamped and hybrid runs also draw the free-flight reference they
are judged against (dashed black) and the hybrid run the model's target; a faulted run is marked
at the fault's time, with the fault in the title.
"""

from __future__ import annotations

import re
from pathlib import Path

from ros_nodes.figures import Figure, Marker, Panel, curve, render
from sim_core.studies.simulation import RunResult, platform_heave

PANELS = (
    ("heave_m", "heave [m]"),
    ("pitch_rad", "pitch [rad]"),
    ("moment_x_nm", "root bending moment M_x [N m]"),
    ("tip_uz_m", "tip deflection (elastic) [m]"),
)
RUN_LABELS = {
    "freeflight": "free flight",
    "clamped": "clamped wing",
    "hybrid": "hybrid loop (measured platform)",
}
_FAULT_TIME = re.compile(r"at t = ([-+0-9.eE]+) s")


def fault_time_s(fault: str | None) -> float | None:
    """The time a fault message names (``... at t = 1.2345 s ...``), if it names one."""
    found = _FAULT_TIME.search(fault or "")
    return float(found.group(1)) if found else None


def run_figure(result: RunResult, reference: RunResult | None = None, case: str = "") -> Figure:
    """The figure of ``result``, with the free-flight ``reference`` overlaid where given; the
    title names the ``case`` (wing, speed, gust, duration, platform, compensation)."""
    fault = result.summary.get("fault")
    markers = []
    if fault:
        at = fault_time_s(fault)
        markers = [Marker(at, f"FAULT: {fault}")] if at is not None else []
    panels = []
    for key, ylabel in PANELS:
        if key not in result.columns:
            continue
        lines = [curve(result.times_s, result.columns[key], RUN_LABELS[result.kind], color="C0")]
        target = {"heave_m": "target_heave_m", "pitch_rad": "target_pitch_rad"}.get(key)
        if target and target in result.columns:
            lines.append(
                curve(
                    result.times_s,
                    result.columns[target],
                    "model target",
                    style="dashdot",
                    color="C1",
                )
            )
        if reference is not None and result.kind != "freeflight" and key in reference.columns:
            values = (
                platform_heave(reference.columns) if key == "heave_m" else reference.columns[key]
            )
            lines.append(
                curve(
                    reference.times_s,
                    values,
                    "free flight",
                    style="dashed",
                    color="black",
                    width=1.6,
                )
            )
        panels.append(Panel("time [s]", ylabel, lines, markers=list(markers)))
    title = f"simulate {result.kind}" + (f": {case}" if case else "")
    title += f"\nFAULT ({fault})" if fault else ""
    return Figure(f"{result.kind}.png", title, panels, size_in=(8.0, 2.2 * len(panels)))


def write_run_plots(
    result: RunResult, out: Path, reference: RunResult | None = None, case: str = ""
) -> list[Path]:
    return [render(run_figure(result, reference, case), out, dpi=110)]
