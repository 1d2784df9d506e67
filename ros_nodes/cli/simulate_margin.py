"""``hybrid-tunnel simulate margin``: stability and root-moment error over a delay the
compensator is not told, per axis, times the specimen's mismatch (sim_core.studies.margin_map)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ros_nodes.cli.cluster import add_options as add_cluster_options
from ros_nodes.cli.cluster import study_mapper
from ros_nodes.cli.common import progress_bar, write_json
from sim_core.model.assembly import Parts
from sim_core.run_config import RunConfig
from sim_core.studies.compensation_table import tunnel_parts
from sim_core.studies.margin_map import DEFAULT_TOLERANCE, margin_map, stiffer

AXES_CHOICES = ("both", "heave", "pitch")


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers") from None
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected numbers >= 0")
    return values


def _axes(text: str) -> list[str]:
    values = [v.strip() for v in text.split(",") if v.strip()]
    bad = [v for v in values if v not in AXES_CHOICES]
    if not values or bad:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a comma-separated subset of {', '.join(AXES_CHOICES)}"
        )
    return values


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number > 0")
    return value


def _model_error(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number") from None
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a fraction >= 0 and < 1")
    return value


def add_options(parser: argparse.ArgumentParser) -> None:
    add_cluster_options(parser)
    parser.add_argument(
        "--extra-delays-ms",
        type=_floats,
        default=[0.0, 1.0, 2.0, 3.0, 5.0, 8.0, 11.0, 15.0, 20.0],
        help="margin: unknown extra delays (added to the rig's, not told to the compensator), "
        "ms, comma-separated (a delay between two loop periods is the platform's fractional "
        "delay)",
    )
    parser.add_argument(
        "--axes",
        type=_axes,
        default=list(AXES_CHOICES),
        help="margin: which axes the extra delay is on: comma-separated of both, heave, pitch "
        "(default all three, each scanned on its own)",
    )
    parser.add_argument(
        "--specimen-stiffness",
        type=_floats,
        default=[1.0],
        help="margin: the specimen's mismatch axis: factors on the tunnel wing's bending and "
        "torsional stiffness, comma-separated (default 1: the wing as built alone)",
    )
    parser.add_argument(
        "--model-error",
        type=_model_error,
        default=0.0,
        help="margin: the compensator's delay and natural frequency are (1 - this) times the "
        "ones it is told, e.g. 0.3 (default 0: told the rig's values)",
    )
    parser.add_argument(
        "--tolerance",
        type=_positive,
        default=DEFAULT_TOLERANCE,
        help="margin: root-moment normalised peak error a run must stay within (default 0.05)",
    )
    parser.add_argument(
        "--resolution-ms",
        type=_positive,
        default=0.5,
        help="margin: resolution of the largest unknown delay within the tolerance, ms "
        "(default 0.5; the runs keep the config's loop period)",
    )
    parser.add_argument(
        "--max-extra-delay-ms",
        type=_positive,
        default=30.0,
        help="margin: end of the stability scan and of the error margin's search, ms",
    )


def specimens(config: RunConfig, factors: list[float], tunnel: Parts | None = None) -> dict:
    """The specimens of the map: ``tunnel`` (default the wing as built) with its stiffness times
    each factor (1: itself)."""
    base = tunnel or tunnel_parts(config)
    out = {}
    for factor in factors:
        parts = base if factor == 1.0 else stiffer(base, factor)
        out[parts.config.wing.name] = parts
    return out


def run_margin(config: RunConfig, args: argparse.Namespace, out: Path) -> dict[str, Any]:
    with study_mapper(args) as (mapper, where):
        print(where, file=sys.stderr, flush=True)
        data = margin_map(
            config,
            [d / 1000.0 for d in args.extra_delays_ms],
            specimens=specimens(config, args.specimen_stiffness),
            axes=args.axes,
            model_error=args.model_error,
            tolerance=args.tolerance,
            resolution_s=args.resolution_ms / 1000.0,
            max_extra_delay_s=args.max_extra_delay_ms / 1000.0,
            progress=progress_bar("margin map"),
            mapper=mapper,
        )
    files = [out / "margin.json"]
    if not args.no_plots:
        files.append(write_margin_plot(data, out / "margin.png"))
    data["files"] = [str(f) for f in files]
    write_json(out / "margin.json", data)
    return data


def _label(case: dict[str, Any]) -> str:
    return f"{case['specimen']}, {case['axes']}"


def write_margin_plot(data: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    cases = data["cases"]
    error = np.array([c["root_moment_normalized_peak_error"] for c in cases], dtype=float) * 100
    stable = np.array([c["stable"] for c in cases], dtype=bool)
    fig, ax = plt.subplots(figsize=(8, 1.2 + 0.5 * len(cases)))
    shown = np.clip(np.nan_to_num(error, posinf=100), 0, 100)
    image = ax.imshow(shown, origin="lower", aspect="auto", cmap="viridis_r", vmin=0, vmax=20)
    for i in range(error.shape[0]):
        for j in range(error.shape[1]):
            text = f"{error[i, j]:.1f}%" if stable[i, j] else "unstable"
            if stable[i, j] and not np.isfinite(error[i, j]):
                text = "fault"
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color="k")
    ax.set_xticks(
        range(len(data["extra_delay_s"])), [f"{1000 * d:g}" for d in data["extra_delay_s"]]
    )
    ax.set_yticks(range(len(cases)), [_label(c) for c in cases], fontsize=7)
    ax.set_xlabel("unknown extra delay [ms]")
    fig.colorbar(image, ax=ax, label="root moment peak error [%] (clipped at 20)")
    ax.set_title(
        f"compensation {data['compensation']}, model error {100 * data['model_error']:g} %",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def margin_beyond_scan(scan_max_s: float) -> str:
    """A margin the scan did not reach: the loop stayed stable at every delay scanned."""
    return f"beyond {1000 * scan_max_s:g} ms (the scan's end)"


def regions_text(regions: list[list[float]], scan_max_s: float) -> str:
    """Stable regions as ``0-4, 35-37 ms``; 'none' when the loop is unstable everywhere."""
    if not regions:
        return f"none up to {1000 * scan_max_s:g} ms (unstable at every delay scanned)"
    parts = [f"{1000 * lo:g}-{1000 * hi:g}" for lo, hi in regions]
    end = " (stable to the scan's end)" if regions[-1][1] >= scan_max_s - 1e-12 else ""
    return ", ".join(parts) + " ms" + end


def error_margin_text(margin: dict[str, Any]) -> str:
    largest = margin["largest_unknown_delay_s"]
    tol = f"{100 * margin['tolerance']:g} %"
    if largest is None:
        return f"none: the error is beyond {tol} without any extra delay"
    if not margin["within_scan"]:
        return f"within {tol} up to the scan's end, {1000 * margin['scan_max_s']:g} ms"
    return (
        f"{1000 * largest:g} ms within {tol} (beyond it from "
        f"{1000 * margin['exceeded_from_s']:g} ms; runs at {1000 * margin['loop_period_s']:g} "
        "ms period)"
    )


def format_margin(data: dict[str, Any], out: Path) -> str:
    told = ", ".join(
        f"{axis} {1000 * d:g} ms"
        for axis, d in zip(("heave", "pitch"), data["assumed_delay_s"], strict=True)
    )
    lines = [
        f"simulate margin: compensation {data['compensation']}, model error "
        f"{100 * data['model_error']:g} %, rig delay "
        + ", ".join(f"{1000 * d:g}" for d in data["platform_delay_s"])
        + f" ms, compensator told {told}",
        "  root bending moment peak error (%) over the unknown extra delay "
        "('unstable' where the linear loop grows, 'fault' where the run faulted):",
        "  specimen, axes \\ extra ms " + "".join(f"{1000 * d:>9g}" for d in data["extra_delay_s"]),
    ]
    for case in data["cases"]:
        cells = "".join(
            f"{'unstable':>9s}"
            if not s
            else f"{'fault':>9s}"
            if e == float("inf")
            else f"{100 * e:>9.2f}"
            for e, s in zip(case["root_moment_normalized_peak_error"], case["stable"], strict=True)
        )
        lines.append(f"  {_label(case)}\n  {'':>26s}" + cells)
    for case in data["cases"]:
        lines.append(f"  {_label(case)}:")
        lines.append(
            "    stable for extra delays "
            + regions_text(case["stable_regions_s"], data["scan_max_s"])
        )
        lines.append("    largest unknown delay: " + error_margin_text(case["error_margin"]))
    lines.append(f"  outputs in {out}/")
    return "\n".join(lines)
