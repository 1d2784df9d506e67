"""``hybrid-tunnel specimen identify``: identify the wing on the platform before the test (wind
off, then wind on) from the balance's root loads, and write the corrected model wing and run
config (docs/specimen_identify.md)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from ros_nodes.cli.beam_fit_cmd import write_beam_yaml
from ros_nodes.cli.common import output_dir, write_json
from ros_nodes.cli.platform_cmd import excitation_from, identify_config
from sim_core.config.schema import to_mapping
from sim_core.hybrid.specimen import specimen_config, specimen_parts, still_air
from sim_core.loop.platform_config import PRESETS
from sim_core.model.assembly import build_parts
from sim_core.run_config import RunConfig, run_config_text
from sim_core.studies.multisine import Excitation, ExcitationConfig
from sim_core.studies.specimen_identify import (
    Limits,
    SpecimenFit,
    StepFit,
    aeroelastic_modes,
    check_fit,
    corrected_config,
    corrected_wing,
    identify_specimen,
)
from sim_core.studies.specimen_model import LOADS
from sim_core.studies.specimen_record import (
    LoadRecord,
    pretest_config,
    record_pretest,
    settle_periods,
)

PRINCIPAL = ("heave->force_z_n", "heave->moment_x_nm", "pitch->moment_y_nm")
"""The loads each axis drives most, whose residuals the command line prints."""

DESCRIPTION = """Identify the wing in the tunnel on the platform before the test and correct the
model's wing from it. Each axis of the platform in turn is driven by a multisine inside a reduced
envelope (as platform identify does), first wind off (the wing in still air), then wind on (the
config's flight speed), and the platform's measured motion and the balance wrench are recorded.
From the frequency response of the root loads (lift Fz, root bending Mx, root torsion My) to each
axis's motion, the model's wing is updated by weighted least squares: factors on its bending
stiffness, torsional stiffness and mass and its modal damping from the wind-off record, the lift
slope from the wind-on one. Written into --out: wing.yaml (the corrected wing, what a run
config's `wing:` takes), corrected_run.yaml (the run config with the corrected model: wing,
structure.damping_ratio, aero.lift_slope; its specimen section pinned to the simulated tunnel's
wing), identify.json (parameters with standard deviations, reduced chi-square and residuals, the
modes of the model, the updated model and the simulated specimen), frequency_response.csv and
frf_wind_off.png / frf_wind_on.png (measured against model and fitted).
Offline: the simulated tunnel of --config (its platform and its specimen section) is recorded.
With --ros the records come from the rig over ROS (the platform's /platform/measured and the
balance's /balance/wrench, one per measured tick), the excitation sent on /platform/setpoint:
the real platform and balance drivers, or with --spawn-nodes the simulated nodes. A record that
cannot give a trustworthy fit (too short, saturated, no load response above the noise, a model
that does not fit it, a parameter it leaves undetermined) is refused with the reason and exit
code 5."""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("specimen", help="identify the wing on the platform")
    commands = parser.add_subparsers(dest="specimen_command", metavar="COMMAND", required=True)
    identify_parser = commands.add_parser(
        "identify",
        help="correct the model's wing from wind-off and wind-on root loads",
        description=DESCRIPTION,
        epilog="exit codes: 0 ok; 1 ROS recording failed; 2 bad configuration or option; "
        "5 record refused",
    )
    add = identify_parser.add_argument
    add("--config", type=Path, help="run config: the model, the platform, the simulated specimen")
    add("--preset", choices=PRESETS, help="use this platform preset instead of the config's")
    defaults = ExcitationConfig(f_max_hz=50.0)
    add("--f-min", type=float, default=defaults.f_min_hz, help="lowest line (1/period), Hz")
    add("--f-max", type=float, default=defaults.f_max_hz, help="highest line, Hz")
    add("--lines", type=int, default=defaults.n_lines, help="lines per axis")
    add("--periods", type=int, default=defaults.n_periods, help="analysed periods per axis")
    add(
        "--settle",
        type=int,
        help="periods before the analysed ones (default: 5 decay times of the model's first "
        "wing mode wind off)",
    )
    add(
        "--envelope",
        type=float,
        default=defaults.envelope_fraction,
        help="peaks as a fraction of stroke, velocity, acceleration and jerk limits",
    )
    add("--wind-off-only", action="store_true", help="no wind-on record: the lift slope stays")
    add(
        "--ros",
        action="store_true",
        help="record over ROS: drive the platform node (or the driver that replaces it) and "
        "record the balance's /balance/wrench, wind off then wind on (without --spawn-nodes "
        "the operator switches the tunnel's fan when asked, on this terminal)",
    )
    add("--clock", choices=("lockstep", "realtime"), default="realtime", help="--ros clock mode")
    add(
        "--spawn-nodes",
        action="store_true",
        help="--ros: start the simulated platform and load source of --config/--preset in a "
        "private domain, the load source with its wind off for the first record; their logs, "
        "configs and parameters go to --out/wind_off and --out/wind_on",
    )
    add("--domain-id", type=int, help="--ros: ROS domain of the rig (default: ROS_DOMAIN_ID)")
    limits = Limits()
    add(
        "--max-chi2",
        type=float,
        default=limits.max_chi2,
        help="refuse a fit whose reduced chi-square is above this",
    )
    add(
        "--max-uncertainty",
        type=float,
        default=limits.max_uncertainty,
        help="refuse a factor whose relative standard deviation is above this "
        "(the damping ratio: 5 times this)",
    )
    add("--out", type=Path, default=Path("out/specimen_identify"), help="output directory")
    add("--no-plots", action="store_true", help="skip the FRF plots")
    add("--json", action="store_true", help="print the summary as JSON")
    identify_parser.set_defaults(handler=run)


def _excitation(args: argparse.Namespace, config: RunConfig) -> Excitation:
    settle = args.settle if args.settle is not None else settle_periods(config, args.f_min)
    return excitation_from(args, config, n_settle_periods=settle)


def _step_summary(step: StepFit) -> dict[str, Any]:
    return {
        "reduced_chi2": step.chi2,
        "fit_error": step.fit_error,
        "channel_chi2": step.channel_chi2,
        "snr": {
            f"{axis}->{load}": float(value)
            for axis, row in zip(("heave", "pitch"), step.measured.snr(), strict=True)
            for load, value in zip(LOADS, row, strict=True)
        },
        "evaluations": step.evaluations,
    }


def _parameters(fit: SpecimenFit) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for step in (fit.wind_off, fit.wind_on):
        if step is None:
            continue
        for name, value, std in zip(step.names, step.values, step.std, strict=True):
            out[name] = {"value": value, "std": std}
    return out


def _modes(config: RunConfig, corrected: RunConfig) -> dict[str, Any]:
    """Modes (frequency, damping) of the platform-mounted wing, root held: the model's, the
    updated model's and the simulated specimen's, wind off and on."""
    model, updated = build_parts(config), build_parts(corrected)
    tunnel = specimen_parts(config)
    out = {}
    for wind, view in (("wind_off", still_air), ("wind_on", lambda parts: parts)):
        out[wind] = {
            "model": aeroelastic_modes(view(model)),
            "updated": aeroelastic_modes(view(updated)),
            "simulated_specimen": aeroelastic_modes(view(tunnel)),
        }
    return out


def _write_response_csv(path: Path, fit: SpecimenFit) -> Path:
    columns: dict[str, np.ndarray] = {"frequency_hz": fit.wind_off.measured.frequencies_hz}
    for step in (fit.wind_off, fit.wind_on):
        if step is None:
            continue
        wind = "on" if step.wind_on else "off"
        for a, axis in enumerate(("heave", "pitch")):
            for j, load in enumerate(LOADS):
                key = f"wind_{wind}_{axis}_{load}"
                for label, values in (
                    ("measured", step.measured.response),
                    ("fitted", step.fitted),
                ):
                    columns[f"{key}_{label}_magnitude"] = np.abs(values[a, :, j])
                    columns[f"{key}_{label}_phase_deg"] = np.degrees(np.angle(values[a, :, j]))
                columns[f"{key}_measured_sigma"] = step.measured.noise[a, :, j]
    data = np.column_stack(list(columns.values()))
    np.savetxt(path, data, delimiter=",", header=",".join(columns), comments="")
    return path


def _summary(
    config: RunConfig,
    excitation: Excitation,
    fit: SpecimenFit,
    corrected: RunConfig,
    where: str,
) -> dict[str, Any]:
    """identify.json: what was identified, how well, and the modes before and after."""
    return {
        "kind": "specimen_identify",
        "where": where,
        "record_s": excitation.n_ticks * excitation.period_s,
        "records": 1 if fit.wind_on is None else 2,
        "excitation": to_mapping(excitation.config),
        "frequencies_hz": excitation.frequencies_hz.tolist(),
        "parameters": _parameters(fit),
        "written": {
            "lift_slope": fit.lift_slope,
            "lift_slope_factor": fit.lift_slope_factor,
            "lift_slope_per_rad": corrected.aero.lift_slope_per_rad(),
            "damping_ratio": corrected.structure.damping_ratio,
        },
        "wind_off": _step_summary(fit.wind_off),
        "wind_on": None if fit.wind_on is None else _step_summary(fit.wind_on),
        "modes": _modes(config, corrected),
        "simulated_specimen": {
            **{k: v for k, v in to_mapping(config.specimen).items() if k != "wing"},
            "own_wing_file": config.specimen.wing is not None,
            "lift_slope_per_rad": specimen_config(config).aero.lift_slope_per_rad(),
        },
    }


def _write_corrected(
    out: Path, config: RunConfig, fit: SpecimenFit, corrected: RunConfig, where: str
) -> list[str]:
    """wing.yaml and corrected_run.yaml (only for an accepted fit)."""
    wing_path = out / "wing.yaml"
    p = fit.parameters
    write_beam_yaml(
        corrected_wing(config, fit),
        wing_path,
        f"{config.wing.name} corrected by hybrid-tunnel specimen identify ({where}): EI x "
        f"{p.bending:.4f}, GJ x {p.torsion:.4f}, mass x {p.mass:.4f}\n"
        f"its modal damping {p.damping_ratio:.4f} and lift slope {fit.lift_slope} x "
        f"{fit.lift_slope_factor:.4f} are in corrected_run.yaml (structure, aero)",
    )
    run_path = out / "corrected_run.yaml"
    run_path.write_text(
        "# the run config with the model corrected by hybrid-tunnel specimen identify; the\n"
        "# specimen section is pinned to the simulated tunnel's own wing (unchanged)\n"
        + run_config_text(corrected),
        encoding="utf-8",
    )
    return [str(wing_path), str(run_path)]


def _records_over_ros(
    args: argparse.Namespace, config: RunConfig, excitation: Excitation, out: Path
) -> list[LoadRecord]:
    """The wind-off (and wind-on) records from the rig over ROS (``--ros``)."""
    from ros_nodes import launcher, names
    from ros_nodes.cli.platform_cmd import spawn_node
    from ros_nodes.platform_identifier import PlatformIdentifier

    quiet = pretest_config(config)
    lease = launcher.reserve_domain_id(args.domain_id) if args.spawn_nodes else None
    domain_id = lease.domain_id if lease is not None else args.domain_id
    records = []
    try:
        for wind_on in (False,) if args.wind_off_only else (False, True):
            wind = "wind on" if wind_on else "wind off"
            processes = []
            work_dir = out / wind.replace(" ", "_")  # the nodes' logs, configs and parameters
            if lease is not None:
                work_dir.mkdir(exist_ok=True)
                for name, extra in (
                    (names.LOAD_SOURCE, {"wind_off": not wind_on}),
                    (names.PLATFORM, {}),
                ):
                    processes.append(
                        spawn_node(
                            name,
                            quiet,
                            args.clock,
                            lease.domain_id,
                            work_dir,
                            extra=extra,
                            keep_fds=lease.fds,
                        )
                    )
            else:
                input(f"{wind}: {'start' if wind_on else 'stop'} the tunnel's fan, then Enter ")
            print(f"recording {wind} over ROS ({excitation.n_ticks} ticks)", flush=True)
            identifier = PlatformIdentifier(
                excitation, args.clock, domain_id=domain_id, record_wrench=True
            )
            try:
                motion = identifier.record()
            except launcher.RunError as exc:
                logs = "; ".join(f"{p.log_path}:\n{launcher.tail(p.log_path)}" for p in processes)
                raise launcher.RunError(f"{wind}: {exc}" + (f"; {logs}" if logs else "")) from None
            finally:
                identifier.close()
                if processes:
                    launcher.stop_nodes(processes, timeout_s=10.0)
            speed = config.flight.speed_m_s if wind_on else 0.0
            records.append(LoadRecord(motion, identifier.wrench, speed))
    finally:
        if lease is not None:
            lease.release()
    return records


def run(args: argparse.Namespace) -> int:
    config = identify_config(args)
    excitation = _excitation(args, config)
    out = output_dir(args.out)
    limits = Limits(max_chi2=args.max_chi2, max_uncertainty=args.max_uncertainty)
    if args.ros:
        wind_off, *rest = _records_over_ros(args, config, excitation, out)
        wind_on = rest[0] if rest else None
    else:
        wind_off = record_pretest(config, excitation, wind_on=False)
        wind_on = None if args.wind_off_only else record_pretest(config, excitation, wind_on=True)
    fit = identify_specimen(config, wind_off, wind_on, excitation, limits=limits)
    corrected = corrected_config(config, fit)
    files = [str(_write_response_csv(out / "frequency_response.csv", fit))]
    if not args.no_plots:
        from ros_nodes.cli.specimen_plots import write_frf_plot

        for step in (fit.wind_off, fit.wind_on):
            if step is not None:
                files.append(str(write_frf_plot(step, out)))
    summary = _summary(config, excitation, fit, corrected, "ros" if args.ros else "offline")
    files.append(str(write_json(out / "identify.json", summary)))
    check_fit(fit, limits)  # refused: the figures are written, the corrected model is not
    files += _write_corrected(out, config, fit, corrected, summary["where"])
    summary["files"] = files
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for line in _lines(fit):
            print(line)
        for wind, modes in summary["modes"].items():
            for who in ("model", "updated", "simulated_specimen"):
                text = ", ".join(
                    f"{m['frequency_hz']:.2f} Hz ({100 * m['damping_ratio']:.1f} %)"
                    for m in modes[who]
                )
                print(f"modes {wind.replace('_', ' ')}, {who.replace('_', ' ')}: {text}")
        print("wrote " + ", ".join(files))
    return 0


def _lines(fit: SpecimenFit) -> list[str]:
    lines = []
    for step in (fit.wind_off, fit.wind_on):
        if step is None:
            continue
        values = ", ".join(
            f"{name} {value:.4f} +- {std:.4f}"
            for name, value, std in zip(step.names, step.values, step.std, strict=True)
        )
        residuals = ", ".join(
            f"{key} {100 * step.fit_error[key]:.1f} %" for key in PRINCIPAL if key in step.fit_error
        )
        wind = "wind on" if step.wind_on else "wind off"
        lines.append(f"{wind}: {values}; reduced chi-square {step.chi2:.2f}, residual {residuals}")
    lines.append(f"lift slope written: {fit.lift_slope} x {fit.lift_slope_factor:.4f}")
    return lines
