"""``hybrid-tunnel simulate``: offline free-flight, clamped-wing and hybrid-loop runs."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from ros_nodes import run_dirs
from ros_nodes.cli.common import (
    load_any_config,
    progress_bar,
    write_columns_csv,
    write_json,
)
from ros_nodes.cli.simulate_margin import add_options as add_margin_options
from ros_nodes.cli.simulate_margin import (
    format_margin,
    margin_beyond_scan,
    regions_text,
    run_margin,
)
from sim_core import __version__
from sim_core.aero.gusts import GUST_KINDS
from sim_core.errors import ConfigError
from sim_core.hybrid.specimen import specimen_parts
from sim_core.loop.compensation.config import CompensationConfig
from sim_core.run.preflight import check_envelope
from sim_core.run_config import RunConfig, run_config_text, with_changes
from sim_core.studies.compensated_stability import delay_margin
from sim_core.studies.compensation_table import tunnel_parts
from sim_core.studies.loop_stability import ideal_platform, stability_vs_delay
from sim_core.studies.profile import write_profile
from sim_core.studies.simulation import (
    RunResult,
    simulate_clamped,
    simulate_freeflight,
    simulate_hybrid,
)

DESCRIPTION = """Run the model family offline on the embedded default (or --config) and write, into
a directory of its own under --out (OUT/KIND-YYYYmmdd-HHMMSS, UTC, -2, -3 ... when taken;
OUT/latest links to the newest, so nothing is overwritten): time_histories.csv (time_s then one
column per signal, SI units in the names, see docs/simulation_outputs.md), summary.json, PNG
plots and, for freeflight, profile.csv, the motion profile for feedforward playback
(docs/motion_profile.md).
  freeflight  the free-flying aircraft in the gust: peaks and the platform envelope it needs;
  clamped     the clamped wing: its peak root bending moment and the overestimate against
              free flight;
  hybrid      the whole loop: platform-mounted wing, balance, numerical substructure, ruckig
              setpoints and the platform model, with J1-J3 tracking and errors against free flight,
              the delay compensation (docs/compensation.md) and the delay margins. As `run`
              does, it first refuses (exit 2) a gust whose free-flight response needs more than
              the platform's envelope; a run that faults (the model diverged, the supervisor
              ended in fault) exits 1; it prints the run's own fidelity estimate (from what a
              rig measures) beside the true error, and a run whose estimate is beyond
              fidelity.tolerance (default 5 %) is flagged OUT OF TOLERANCE and exits 7;
  margin      stability and root-moment error over a delay the compensator is not told, on
              heave, pitch or both, times the specimen's mismatch (--specimen-stiffness), the
              compensator told the rig (or --model-error wrong): the stable regions and the
              largest unknown delay within --tolerance (direct runs, bisection to
              --resolution-ms); margin.json and margin.png."""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "simulate",
        help="offline runs (freeflight, clamped, hybrid)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("kind", choices=("freeflight", "clamped", "hybrid", "margin"))
    parser.add_argument("--config", type=Path, help="run or wing config (default: thesis case)")
    parser.add_argument("--gust", choices=sorted(GUST_KINDS), help="gust model")
    parser.add_argument(
        "--amplitude", type=float, help="gust amplitude U_ds in m/s (discrete gusts)"
    )
    parser.add_argument("--gradient", type=float, help="gust gradient distance H in m")
    parser.add_argument("--gust-start", type=float, help="time the gust arrives, s")
    parser.add_argument("--sigma", type=float, help="turbulence intensity in m/s")
    parser.add_argument("--length-scale", type=float, help="turbulence scale length in m")
    parser.add_argument("--seed", type=int, help="turbulence seed")
    parser.add_argument("--speed", type=float, help="airspeed in m/s")
    parser.add_argument("--duration", type=float, help="run duration in s")
    parser.add_argument("--step", type=float, help="loop period in s (default 0.001)")
    parser.add_argument(
        "--ideal-platform",
        action="store_true",
        help="hybrid: ideal platform (no delay, no servo lag, no noise)",
    )
    parser.add_argument(
        "--no-compensation",
        action="store_true",
        help="hybrid, margin: the bare loop, no delay or servo compensation",
    )
    parser.add_argument(
        "--wing-as-built",
        action="store_true",
        help="hybrid: the tunnel's wing differs from the model's as a real wing from its beam "
        "(stiffness and mass a few per cent off; margin always uses it)",
    )
    add_margin_options(parser)
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="directory of the simulations: each writes its own subdirectory KIND-YYYYmmdd-HHMMSS, "
        "DIR/latest links to the newest (default out/<kind>)",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(handler=run)


def apply_options(config: RunConfig, args: argparse.Namespace) -> RunConfig:
    gust: dict[str, Any] = {}
    for option, key in (
        ("gust", "kind"),
        ("amplitude", "amplitude_m_s"),
        ("gradient", "gradient_m"),
        ("gust_start", "start_s"),
        ("sigma", "sigma_m_s"),
        ("length_scale", "length_scale_m"),
        ("seed", "seed"),
    ):
        if getattr(args, option) is not None:
            gust[key] = getattr(args, option)
    changes: dict[str, dict[str, Any]] = {}
    if args.speed is not None:
        changes["flight"] = {"speed_m_s": args.speed}
    if args.duration is not None:
        changes["loop"] = {"duration_s": args.duration}
    if gust:
        changes["gust"] = gust
    config = with_changes(config, **changes) if changes else config
    if args.step is not None:
        if getattr(args, "kind", None) in ("freeflight", "clamped"):
            # no platform in these: its delays cannot conflict with the step
            config = dataclasses.replace(config, platform=ideal_platform(config.platform))
        config = _with_step(config, args.step)
    if getattr(args, "no_compensation", False):
        config = dataclasses.replace(config, compensation=CompensationConfig.off())
    if getattr(args, "ideal_platform", False):
        config = dataclasses.replace(config, platform=ideal_platform(config.platform))
    return config


def _with_step(config: RunConfig, step_s: float) -> RunConfig:
    """``--step``: the loop, platform and gust sample period. A config the step does not fit
    (e.g. a period the config's bounds refuse) is refused naming --step, which is what the user
    changed, and the field it conflicts with."""
    try:
        return with_changes(
            config,
            loop={"period_s": step_s},
            gust={"sample_period_s": step_s},
        )
    except ConfigError as error:
        raise ConfigError(f"--step {step_s:g}: conflicts with the config: {error}") from None


def run(args: argparse.Namespace) -> int:
    """Exit 0, or 1 when the simulated loop faulted (e.g. the model diverged)."""
    config = apply_options(load_any_config(args.config), args)
    if args.kind == "hybrid":  # as `run` does: refuse a gust the platform cannot follow
        check_envelope(config)
    # each simulation its own directory under --out (made atomically), OUT/latest the newest
    parent = args.out or Path("out") / args.kind
    new_parent = not parent.exists()
    out = run_dirs.make_run_dir(parent, args.kind)
    try:
        code = _simulate_into(config, args, out)
    except BaseException:
        if run_dirs.discard_if_empty(out) and new_parent:  # refused before anything was written
            run_dirs.discard_if_empty(parent)
        raise
    run_dirs.point_latest(out)
    return code


def case_text(config: RunConfig, args: argparse.Namespace) -> str:
    """The case a simulation's plot title names: wing, speed, gust, duration, platform, scheme."""
    text = (
        f"{config.wing.name} at {config.flight.speed_m_s:g} m/s, {config.gust.kind} gust, "
        f"{config.loop.duration_s:g} s"
    )
    if getattr(args, "ideal_platform", False):
        text += ", ideal platform"
    if getattr(args, "wing_as_built", False):
        text += ", wing as built"
    if args.kind == "hybrid":
        comp = config.compensation
        text += f", compensation {comp.delay}" if comp.enabled else ", no compensation"
    if args.config is not None:
        text += f" ({Path(args.config).name})"
    return text


def _simulate_into(config: RunConfig, args: argparse.Namespace, out: Path) -> int:
    if args.kind == "margin":
        data = run_margin(config, args, out)
        print(json.dumps(data, indent=2) if args.json else format_margin(data, out))
        return 0
    # The tunnel's wing as built, when asked: the hybrid run and its reference are of that wing.
    tunnel = tunnel_parts(config) if args.kind == "hybrid" and args.wing_as_built else None
    if tunnel is None and args.kind == "hybrid" and not config.specimen.is_model:
        tunnel = specimen_parts(config)  # the run config's specimen
    reference = None if args.kind == "freeflight" else simulate_freeflight(config, tunnel)
    if args.kind == "freeflight":
        result = simulate_freeflight(config)
    elif args.kind == "clamped":
        result = simulate_clamped(config)
    else:
        result = simulate_hybrid(
            config, progress=progress_bar("hybrid loop"), reference=reference, tunnel_parts=tunnel
        )
        bare = dataclasses.replace(config, compensation=CompensationConfig.off())
        stability = stability_vs_delay(bare, max_extra_delay_steps=20)
        result.summary["loop_stability"] = {
            k: stability[k]
            for k in ("platform_delay_s", "stable_as_configured", "unstable_from_total_delay_s")
        }
        result.summary["delay_margin"] = compensated_margins(config)
    summary = write_outputs(
        result,
        config,
        out,
        plots=not args.no_plots,
        reference=reference,
        case=case_text(config, args),
    )
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(result.kind, summary, out))
    if fault_of(summary):
        return 1
    return OUT_OF_TOLERANCE if out_of_tolerance(summary) else 0


OUT_OF_TOLERANCE = 7
"""Exit code of a run that ended without a fault but whose estimated error (its own fidelity,
:mod:`sim_core.run.fidelity`) is beyond the run's tolerance."""


def out_of_tolerance(summary: dict[str, Any]) -> bool:
    """Whether the run's own fidelity estimate is beyond its tolerance."""
    fidelity = summary.get("fidelity")
    return bool(fidelity) and not fidelity["within_tolerance"]


def fidelity_lines(s: dict[str, Any]) -> list[str]:
    """The run's own fidelity estimate beside the true error against free flight (when known)."""
    f = s.get("fidelity")
    if not f:
        return []
    est = f["estimated_error"]
    lines = [
        f"  fidelity (the run's own estimate): root moment {100 * est['moment_x_nm']:.2f} %, "
        f"heave {100 * est['heave_m']:.2f} %, pitch {100 * est['pitch_rad']:.2f} %: "
        f"{f['verdict']} (tolerance {100 * f['tolerance']:g} %)"
    ]
    true = s.get("vs_freeflight_moment_x_nm")
    if true:
        lines.append(
            f"    true error against the specimen's free flight: root moment "
            f"{100 * true['normalized_peak_error']:.2f} %"
        )
    delay, amplitude = f["equivalent_delay_s"], f["amplitude_ratio"]
    lines.append(
        f"    measured against wanted motion: equivalent delay heave {1e3 * delay[0]:.2f} ms, "
        f"pitch {1e3 * delay[1]:.2f} ms; amplitude {amplitude[0]:.3f}, {amplitude[1]:.3f}"
    )
    return lines


def compensated_margins(config: RunConfig) -> dict[str, Any]:
    """Delay margins of the loop as configured (the tunnel's wing as built), the delay known to
    the compensator and unknown, scanned to 50 ms (total delay, both axes), with the stable
    regions of each scan."""
    tunnel = tunnel_parts(config)
    margins = {}
    for kind in ("known", "unknown"):
        m = delay_margin(
            config, known=kind == "known", tunnel_parts=tunnel, max_delay_s=0.05, coarse_step_s=0.01
        )
        margins[f"{kind}_delay_s"] = m["delay_margin_s"]
        margins[f"{kind}_stable_over_scan"] = m["stable_over_scan"]
        margins[f"{kind}_stable_regions_s"] = m["stable_regions_s"]
    margins["scan_max_s"] = 0.05
    return margins


def write_outputs(
    result: RunResult,
    config: RunConfig,
    out: Path,
    *,
    plots: bool,
    reference: RunResult | None = None,
    case: str = "",
) -> dict[str, Any]:
    summary = {
        "kind": result.kind,
        "software_version": __version__,
        "speed_m_s": config.flight.speed_m_s,
        "gust": config.gust.kind,
        "duration_s": config.loop.duration_s,
        "period_s": config.loop.period_s,
        **result.summary,
    }
    files = [write_columns_csv(out / "time_histories.csv", result.times_s, result.columns)]
    (out / "config.yaml").write_text(run_config_text(config), encoding="utf-8")
    files.append(out / "config.yaml")
    if result.kind == "freeflight":
        files.append(write_freeflight_profile(result, config, out / "profile.csv"))
    if plots:
        from ros_nodes.cli.simulate_plots import write_run_plots

        files += write_run_plots(result, out, reference, case)
    summary["files"] = [str(f) for f in files]
    write_json(out / "summary.json", summary)
    return summary


def write_freeflight_profile(result: RunResult, config: RunConfig, path: Path) -> Path:
    """The free-flight response as a motion profile (docs/motion_profile.md): what feedforward
    plays, from ``simulate freeflight`` or from ``run feedforward`` without ``--profile``."""
    c = result.columns
    return write_profile(
        path,
        result.times_s,
        _pairs(c, "heave_m", "pitch_rad"),
        _pairs(c, "heave_rate_m_s", "pitch_rate_rad_s"),
        _pairs(c, "heave_acc_m_s2", "pitch_acc_rad_s2"),
        metadata={
            "source": "hybrid-tunnel simulate freeflight",
            "wing": config.wing.name,
            "speed_m_s": config.flight.speed_m_s,
            "gust": config.gust.kind,
            "software_version": __version__,
        },
    )


def _pairs(columns: dict[str, Any], a: str, b: str):  # type: ignore[no-untyped-def]
    import numpy as np

    return np.column_stack([columns[a], columns[b]])


def _percent(fraction: float | None) -> str:
    return "n/a: the reference does not move" if fraction is None else f"{100 * fraction:.2f} %"


def fault_of(summary: dict[str, Any]) -> str | None:
    """The run's fault: a kernel's (the model diverged) or the run policy's (the supervisor ended
    in fault, e.g. the envelope guard braked); None when it did not fault."""
    if summary.get("fault"):
        return str(summary["fault"])
    if summary.get("final_state") == "fault":
        return str(summary.get("reason") or "the supervisor ended in fault")
    return None


def format_summary(kind: str, s: dict[str, Any], out: Path) -> str:
    lines = [f"simulate {kind}: {s['duration_s']:g} s at {s['speed_m_s']:g} m/s, {s['gust']} gust"]
    if fault_of(s):
        lines.append(f"  FAULT: {fault_of(s)} (the figures below are of a faulted run)")
    elif out_of_tolerance(s):
        est = 100 * s["fidelity"]["estimated_error"]["moment_x_nm"]
        lines.append(
            f"  OUT OF TOLERANCE: the run's own estimate of its root-moment error is {est:.1f} %,"
            f" beyond the tolerance of {100 * s['fidelity']['tolerance']:g} % (exit 7)"
        )
    lines += fidelity_lines(s)
    lines += _peak_lines(s)
    lines += _tracking_lines(s)
    lines += _loop_lines(s)
    if "final_state" in s:  # what the rules of the run did (docs/safety.md)
        if s["final_state"] == "running":  # the simulated time ran out with the loop running
            lines.append(
                "  run rules: nothing stopped or faulted the run; it ran to the end of the "
                "simulated time"
            )
        else:
            lines.append(f"  run ended {s['final_state']}: {s['reason']}")
            lines.append(f"  last stop took {s['last_stop_s']:.3f} s of loop time")
    lines.append(f"  outputs in {out}/")
    return "\n".join(lines)


def _peak_lines(s: dict[str, Any]) -> list[str]:
    """The peaks, the clamped overestimate and the platform envelope of a summary."""
    lines: list[str] = []
    for key in (
        "peak_heave_m",
        "peak_pitch_rad",
        "peak_root_bending_moment_nm",
        "peak_tip_deflection_m",
        "freeflight_peak_root_bending_moment_nm",
    ):
        if key in s:
            lines.append(f"  {key:42s} {s[key]: .5g}")
    if "root_bending_moment_overestimate" in s:
        lines.append(
            f"  clamped overestimates the peak root bending moment by "
            f"{100 * s['root_bending_moment_overestimate']:.1f} %"
        )
    if "platform_envelope" in s:
        lines.append("  platform envelope the free flight needs (max |x|, |x'|, |x''|, |x'''|):")
        for axis, env in s["platform_envelope"].items():
            lines.append(
                f"    {axis:10s} {env['max_abs']:.4g}  {env['max_abs_rate']:.4g}  "
                f"{env['max_abs_acceleration']:.4g}  {env['max_abs_jerk']:.4g}"
            )
    return lines


def _tracking_lines(s: dict[str, Any]) -> list[str]:
    """J1-J3 of the platform's tracking and the errors against free flight."""
    from ros_nodes.run_report import tracking_lines

    comp = s.get("compensation", {})
    compensated = comp.get("delay", "none") != "none" and (  # a lead only if it assumes a lag
        max(comp.get("assumed_delay_s", [0.0])) > 0
        or any(f is not None for f in comp.get("assumed_natural_frequency_hz", []))
    )
    lines = tracking_lines(s, compensated)
    if any(s.get(f"vs_freeflight_{name}") for name in ("heave_m", "pitch_rad", "moment_x_nm")):
        lines.append(
            f"  vs free flight over the {s['duration_s']:g} s run (errors as % of the free-flight "
            "peak):"
        )
    for name in ("heave_m", "pitch_rad", "moment_x_nm"):
        e = s.get(f"vs_freeflight_{name}")
        if e:
            lines.append(
                f"    {name:12s} RMS {e['rms_error']:.4g} "
                f"({_percent(e['normalized_rms_error'])}), "
                f"peak {e['peak_error']:.4g} ({_percent(e['normalized_peak_error'])})"
            )
    return lines


def _loop_lines(s: dict[str, Any]) -> list[str]:
    """The loop's linear stability, its compensation and the delay margins."""
    lines: list[str] = []
    stability = s.get("loop_stability")
    if stability:
        limit = stability["unstable_from_total_delay_s"]
        state = "stable" if stability["stable_as_configured"] else "UNSTABLE"
        lines.append(
            f"  bare loop {state} as configured; "
            + (
                f"unstable from a transport delay of {1000 * limit:.1f} ms"
                if limit is not None
                else "stable for every delay scanned"
            )
        )
    comp = s.get("compensation")
    if comp:
        lines.append(
            f"  compensation: {comp['delay']}"
            + (", servo inverse" if comp["servo_inverse"] else "")
            + f"; assumed delay {1000 * max(comp['assumed_delay_s']):.1f} ms "
            f"({comp['assumed_source'] or 'platform config'})"
        )
        reason = comp.get("sync_monitor", {}).get("reason")
        if reason:
            lines.append(f"  synchronisation monitor: {reason}")
    margin = s.get("delay_margin")
    if margin:
        for which in ("known", "unknown"):
            value = 1000 * margin[f"{which}_delay_s"]
            if margin[f"{which}_stable_over_scan"]:
                text = margin_beyond_scan(margin["scan_max_s"])
            elif value < 0:  # unstable at the first delay scanned: there is no margin
                text = "none (unstable at every delay scanned, from 0 ms)"
            else:
                text = f"{value:g} ms"
            lines.append(f"  delay margin with this compensation, {which} delay: {text}")
            regions = margin.get(f"{which}_stable_regions_s")
            if regions is not None and (len(regions) != 1 or regions[0][0] > 0):
                lines.append(
                    f"    stable regions, {which} delay: "
                    + regions_text(regions, margin["scan_max_s"])
                )
    return lines
