"""``hybrid-tunnel platform identify``: identify the platform's delay, bandwidth, damping and gain
per axis, offline against the simulated platform or over ROS against the platform node (or the
real driver that replaces it), and write the platform model file (docs/platform_identify.md)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ros_nodes.cli.common import load_any_config, output_dir, write_json
from sim_core.config.schema import to_mapping
from sim_core.errors import ConfigError
from sim_core.loop.assumed_platform import AssumedPlatform, write_assumed_platform
from sim_core.loop.platform_config import PRESETS, PlatformConfig
from sim_core.loop.simulated_platform import Platform
from sim_core.run_config import RunConfig, run_config_text
from sim_core.studies.identify import AxisFit, Record, check_fits, identify, record_offline
from sim_core.studies.identify_run import MIN_BAND_HZ, RunAxisFit
from sim_core.studies.multisine import Excitation, ExcitationConfig, design_excitation

DESCRIPTION = """Drive each axis of the platform in turn with a multisine inside a reduced
envelope, fit delay, natural frequency (bandwidth), damping and gain per axis, and write into
--out: platform_model.yaml (the platform model file a compensator takes), identify.json (the fit,
its residual and SNR), frequency_response.csv and bode.png (measured against fitted).
Offline (default) the simulated platform of --config/--preset is driven; with --ros the platform
node on the ROS graph (or a real driver publishing the same topics) is, through
/platform/setpoint and /platform/measured. With --bag nothing is driven: the platform is
identified from a recorded run's own commanded (/platform/setpoint) and measured
(/platform/measured) motion, by an output-error fit over the band where the command has energy.
A record that cannot give a trustworthy model (too short, stamps off the loop grid, saturated, no
response, too little command energy to pin an axis's delay or servo down, model not fitting) is
refused with the reason and exit code 5."""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("platform", help="identify the motion platform")
    commands = parser.add_subparsers(dest="platform_command", metavar="COMMAND", required=True)
    identify_parser = commands.add_parser(
        "identify",
        help="identify delay, bandwidth, damping and gain per axis",
        description=DESCRIPTION,
        epilog="exit codes: 0 ok; 1 ROS run failed; 2 bad configuration or option; "
        "5 record refused",
    )
    add = identify_parser.add_argument
    add("--config", type=Path, help="run config: platform and envelope (default: thesis case)")
    add("--preset", choices=PRESETS, help="use this platform preset instead of the config's")
    add("--ros", action="store_true", help="identify the platform node over ROS, not offline")
    add(
        "--bag",
        type=Path,
        metavar="RUN_DIR_OR_BAG",
        help="identify from a recorded run (a run directory, bag directory or .mcap): its "
        "setpoints against its measured motion; the limits come from the bag's config",
    )
    add("--clock", choices=("lockstep", "realtime"), default="realtime", help="--ros clock mode")
    add(
        "--spawn-platform",
        action="store_true",
        help="--ros: start the simulated platform node (of --config/--preset) in a private "
        "domain; its log, config and parameters go to --out",
    )
    add("--domain-id", type=int, help="--ros: ROS domain of the platform (default: ROS_DOMAIN_ID)")
    defaults = ExcitationConfig()
    add("--f-min", type=float, default=defaults.f_min_hz, help="lowest line (1/period), Hz")
    add("--f-max", type=float, default=defaults.f_max_hz, help="highest line, Hz")
    add("--lines", type=int, default=defaults.n_lines, help="lines per axis")
    add("--periods", type=int, default=defaults.n_periods, help="analysed periods per axis")
    add(
        "--envelope",
        type=float,
        default=defaults.envelope_fraction,
        help="peaks as a fraction of stroke, velocity, acceleration and jerk limits",
    )
    add("--max-fit-error", type=float, default=0.05, help="refuse a fit above this residual")
    add(
        "--min-band-hz",
        type=float,
        default=MIN_BAND_HZ,
        help="--bag: refuse an axis whose command stands out of the noise only below this "
        "frequency (Hz)",
    )
    add("--out", type=Path, default=Path("out/platform_identify"), help="output directory")
    add("--no-plots", action="store_true", help="skip bode.png")
    add("--json", action="store_true", help="print the summary as JSON")
    identify_parser.set_defaults(handler=run)


def identify_config(args: argparse.Namespace) -> RunConfig:
    """The run config of ``--config``, with the platform of ``--preset`` if given (``platform
    identify`` and ``specimen identify`` alike)."""
    config = load_any_config(args.config)
    if args.preset:
        config = dataclasses.replace(config, platform=PlatformConfig.preset(args.preset))
    return config


def excitation_from(
    args: argparse.Namespace, config: RunConfig, n_settle_periods: int | None = None
) -> Excitation:
    """The multisine of ``--f-min``, ``--f-max``, ``--lines``, ``--periods`` and ``--envelope``
    within the config's envelope (``n_settle_periods``: the periods before the record, default
    the excitation's own)."""
    settle = {} if n_settle_periods is None else {"n_settle_periods": n_settle_periods}
    try:
        excitation_config = ExcitationConfig(
            f_min_hz=args.f_min,
            f_max_hz=args.f_max,
            n_lines=args.lines,
            n_periods=args.periods,
            envelope_fraction=args.envelope,
            **settle,
        )
    except ConfigError as exc:
        raise ConfigError(f"excitation: {exc}") from None
    return design_excitation(excitation_config, config.platform.limits(), config.loop.period_s)


def _record_over_ros(
    args: argparse.Namespace, config: RunConfig, excitation: Excitation, out: Path
) -> Record:
    from ros_nodes import launcher
    from ros_nodes.platform_identifier import PlatformIdentifier

    lease = None
    processes: list[Any] = []
    domain_id = args.domain_id
    try:
        if args.spawn_platform:
            lease = launcher.reserve_domain_id(args.domain_id)
            domain_id = lease.domain_id
            processes.append(_spawn_platform(config, args.clock, domain_id, out))
        identifier = PlatformIdentifier(excitation, args.clock, domain_id=domain_id)
        try:
            return identifier.record()
        except launcher.RunError as exc:
            if processes:  # say what the node we started said
                log = processes[0].log_path
                raise launcher.RunError(f"{exc}; {log}:\n{launcher.tail(log)}") from None
            raise
        finally:
            identifier.close()
    finally:
        if processes:
            launcher.stop_nodes(processes, timeout_s=10.0)
        if lease is not None:
            lease.release()


def _spawn_platform(config: RunConfig, clock: str, domain_id: int, work_dir: Path) -> Any:
    from ros_nodes import names

    return spawn_node(names.PLATFORM, config, clock, domain_id, work_dir)


def spawn_node(
    name: str,
    config: RunConfig,
    clock: str,
    domain_id: int,
    work_dir: Path,
    *,
    extra: dict[str, Any] | None = None,
    keep_fds: tuple[int, ...] = (),
) -> Any:
    """Start node ``name`` of ``config`` on ``clock`` in ``domain_id``, its run config, parameters
    and log in ``work_dir`` (``extra``: more parameters)."""
    from ros_nodes import launcher

    config_path = work_dir / f"{name}_run_config.yaml"
    config_path.write_text(run_config_text(config), encoding="utf-8")
    values = {
        "config_file": str(config_path),
        "clock_mode": clock,
        "use_sim_time": clock == "lockstep",
        **(extra or {}),
    }
    params = work_dir / f"{name}_params.yaml"
    params.write_text(yaml.safe_dump({name: {"ros__parameters": values}}))
    env = launcher.node_environment(domain_id)
    return launcher.start_node(name, params, env, work_dir, keep_fds=keep_fds)


def _axis_summary(fit: AxisFit) -> dict[str, Any]:
    summary = {
        **to_mapping(fit.model),
        "bandwidth_3db_hz": fit.model.bandwidth_3db_hz(),
        "equivalent_delay_s": fit.model.equivalent_delay_s(),
        "fit_error": fit.fit_error,
        "snr": fit.snr,
    }
    if isinstance(fit, RunAxisFit):
        summary["band_hz"] = list(fit.band_hz)
        summary["standard_errors"] = dict(fit.standard_errors)
        summary["noise_std"] = fit.noise_std
    return summary


def _write_response_csv(path: Path, fits: tuple[AxisFit, AxisFit]) -> Path:
    """One row per line; the lines of a multisine are both axes', a run's are each axis's own
    (then a ``{axis}_frequency_hz`` column each, the shorter padded with nan)."""
    shared = fits[0].frequencies_hz.shape == fits[1].frequencies_hz.shape and np.array_equal(
        fits[0].frequencies_hz, fits[1].frequencies_hz
    )
    columns: dict[str, np.ndarray] = {"frequency_hz": fits[0].frequencies_hz} if shared else {}
    for fit in fits:
        if not shared:
            columns[f"{fit.axis}_frequency_hz"] = fit.frequencies_hz
        for label, values in (("measured", fit.measured), ("fitted", fit.fitted)):
            columns[f"{fit.axis}_{label}_magnitude"] = np.abs(values)
            columns[f"{fit.axis}_{label}_phase_deg"] = np.degrees(np.unwrap(np.angle(values)))
        columns[f"{fit.axis}_measured_sigma"] = fit.noise
    rows = max(values.shape[0] for values in columns.values())
    data = np.full((rows, len(columns)), np.nan)
    for i, column in enumerate(columns.values()):
        data[: column.shape[0], i] = column
    np.savetxt(path, data, delimiter=",", header=",".join(columns), comments="")
    return path


def run(args: argparse.Namespace) -> int:
    if args.bag is not None:
        return _run_from_bag(args)
    config = identify_config(args)
    excitation = excitation_from(args, config)
    out = output_dir(args.out)
    where = f"ROS ({args.clock})" if args.ros else "offline"
    if args.ros:
        record = _record_over_ros(args, config, excitation, out)
    else:
        record = record_offline(Platform(config.platform, config.loop.period_s), excitation)
    duration_s = excitation.n_ticks * excitation.period_s
    source = f"hybrid-tunnel platform identify, {where}, record of {duration_s:.1f} s"
    model, fits = identify(record, excitation, config.platform.limits(), source=source)
    files = [str(_write_response_csv(out / "frequency_response.csv", fits))]
    if not args.no_plots:
        from ros_nodes.cli.platform_plots import write_bode_plot

        files.append(str(write_bode_plot(fits, out)))
    summary: dict[str, Any] = {
        "kind": "platform_identify",
        "where": where,
        "duration_s": duration_s,
        "frequencies_hz": excitation.frequencies_hz.tolist(),
        "heave": _axis_summary(fits[0]),
        "pitch": _axis_summary(fits[1]),
    }
    if not args.ros or args.spawn_platform:
        summary["simulated_platform"] = to_mapping(AssumedPlatform.from_platform(config.platform))
    _finish(args, out, summary, files, model=model, fits=fits)
    return 0


def _finish(
    args: argparse.Namespace,
    out: Path,
    summary: dict[str, Any],
    files: list[str],
    *,
    model: AssumedPlatform,
    fits: tuple[AxisFit, AxisFit],
) -> None:
    """Write identify.json, refuse a fit that does not describe the record, write the model and
    print the summary."""
    files.append(str(write_json(out / "identify.json", summary)))
    check_fits(fits, args.max_fit_error)  # refused: the figures are written, the model is not
    files.append(str(write_assumed_platform(out / "platform_model.yaml", model)))
    summary["files"] = files
    if args.json:
        import json

        print(json.dumps(summary, indent=2))
    else:
        for fit in fits:
            print(_line(fit))
        print("wrote " + ", ".join(files))


def _run_from_bag(args: argparse.Namespace) -> int:
    """``--bag``: identify from a recorded run's setpoints and measured states."""
    from msgs_py.bag.arrays import platform_record, read_bag_arrays, recorded_config
    from sim_core.studies.identify_run import identify_run

    if args.ros or args.spawn_platform or args.preset:
        raise ConfigError(
            "--bag: identifies from the record alone; expected no --ros, --spawn-platform or "
            "--preset"
        )
    arrays = read_bag_arrays(args.bag)
    if arrays.config_text:
        config, _ = recorded_config(arrays)
    else:
        config = identify_config(args)
    record = platform_record(arrays)
    out = output_dir(args.out)
    duration_s = record.command.shape[0] * record.period_s
    source = (
        f"hybrid-tunnel platform identify, from the run {args.bag}, record of {duration_s:.1f} s"
    )
    model, fits = identify_run(
        record, config.platform.limits(), source=source, min_band_hz=args.min_band_hz
    )
    files = [str(_write_response_csv(out / "frequency_response.csv", fits))]
    if not args.no_plots:
        from ros_nodes.cli.platform_plots import write_bode_plot

        files.append(str(write_bode_plot(fits, out)))
    summary: dict[str, Any] = {
        "kind": "platform_identify",
        "where": "bag",
        "bag": str(args.bag),
        "duration_s": duration_s,
        "heave": _axis_summary(fits[0]),
        "pitch": _axis_summary(fits[1]),
    }
    if arrays.config_text:
        summary["simulated_platform"] = to_mapping(AssumedPlatform.from_platform(config.platform))
    _finish(args, out, summary, files, model=model, fits=fits)
    return 0


def _line(fit: AxisFit) -> str:
    m = fit.model
    servo = (
        "no servo lag"
        if m.natural_frequency_hz is None
        else f"f_n {m.natural_frequency_hz:.2f} Hz, zeta {m.damping_ratio:.3f}"
    )
    return (
        f"{fit.axis}: delay {1e3 * m.delay_s:.2f} ms, {servo}, gain {m.gain:.4f}; equivalent "
        f"delay {1e3 * m.equivalent_delay_s():.2f} ms (residual {100 * fit.fit_error:.2f} %, "
        f"SNR {fit.snr:.0f})"
    )
