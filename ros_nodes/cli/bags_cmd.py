"""``hybrid-tunnel bags regenerate``: the reference bags of ``bags/`` and their expected figures.

For each of ``feedback`` and ``feedforward``: a lockstep run of the shipped default config (thesis
wing, 20 m/s, 1-cosine gust) by the launcher, as ``hybrid-tunnel run MODE --clock lockstep``
records it; the feedforward run plays the free-flight response of the same config, written by
``hybrid-tunnel simulate freeflight`` (kept as ``profile.csv`` in its bag directory). Beside each
bag, ``expected.json``: what the bag holds (message counts, peaks of heave, pitch and root bending
moment, of the targets and setpoints) and the offline replay's largest difference, which must be
within the replay tolerance or nothing is written. The launcher's plots, logs and summary (wall
times, temporary paths) are not kept.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

from ros_nodes.cli.common import help_text
from sim_core.run.modes import RUN_MODES, ClockMode, RunMode
from sim_core.run.timebase import S_PER_NS

DEFAULT_DURATION_S = 1.0
REPLAY_TOLERANCE = 1e-9
"""Relative (to the signal's peak) tolerance of the offline replay, stored in expected.json."""
MAX_BAG_BYTES = 2_000_000
EXPECTED_FILE = "expected.json"
PROFILE_FILE = "profile.csv"
COMMAND = "hybrid-tunnel bags regenerate --out bags/"
_KEPT = ("metadata.yaml",)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "bags",
        help="regenerate the reference bags (bags/) and their expected figures",
        description=help_text(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bags_sub = parser.add_subparsers(dest="bags_command", metavar="SUBCOMMAND", required=True)
    regenerate = bags_sub.add_parser(
        "regenerate",
        help="record the feedback and feedforward bags again (lockstep) with expected.json",
        description=help_text(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    regenerate.add_argument(
        "--out", type=Path, default=Path("bags"), metavar="DIR", help="directory (default bags/)"
    )
    regenerate.add_argument(
        "--duration",
        type=float,
        default=DEFAULT_DURATION_S,
        metavar="S",
        help=f"sim time of each run (default {DEFAULT_DURATION_S:g} s)",
    )
    regenerate.add_argument(
        "--mode",
        choices=RUN_MODES,
        action="append",
        default=None,
        help="only this mode (repeatable)",
    )
    regenerate.add_argument(
        "--domain-id", type=int, default=None, metavar="N", help="ROS_DOMAIN_ID (default: free)"
    )
    regenerate.set_defaults(handler=handle)


# --- expected figures ----------------------------------------------------------------------


def _peak(values: Any) -> float:
    import numpy as np

    return float(np.max(np.abs(values))) if len(values) else 0.0


def expected_figures(bag: Path, *, tolerance: float = REPLAY_TOLERANCE) -> dict[str, Any]:
    """The figures of ``expected.json`` for the bag directory ``bag`` (read and replayed)."""
    from msgs_py import topics
    from msgs_py.bag.arrays import read_bag_arrays, recorded_run
    from msgs_py.bag.reader import read_metadata
    from ros_nodes.cli.replay_cmd import replay_bag

    arrays = read_bag_arrays(bag)
    mode = arrays.run_info.get("mode", "")
    run = recorded_run(arrays, with_wrench=mode == RunMode.FEEDBACK)
    measured = arrays.topic(topics.PLATFORM_MEASURED).values
    wrench = arrays.topic(topics.BALANCE_WRENCH).values
    facts, report = replay_bag(bag)
    worst = report.worst()
    stamps = run.stamps_ns
    period_s = float((stamps[1] - stamps[0]) * S_PER_NS) if stamps.size > 1 else 0.0
    mcap = sorted(bag.glob("*.mcap"))
    return {
        "bag": bag.name,
        "regenerate": COMMAND,
        "mode": mode,
        "clock": arrays.run_info.get("clock", ""),
        "software_version": arrays.run_info.get("software_version", ""),
        "config_sha256": arrays.run_info.get("config_sha256", ""),
        "steps": int(stamps.size),
        "first_stamp_ns": int(stamps[0]),
        "last_stamp_ns": int(stamps[-1]),
        "period_s": period_s,
        "message_counts": dict(sorted(arrays.counts.items())),
        "metadata_message_count": int(read_metadata(bag)["message_count"]),
        "mcap_bytes": sum(path.stat().st_size for path in mcap),
        "peaks": {
            "heave_m": _peak(measured[:, 0, 0]),
            "pitch_rad": _peak(measured[:, 0, 1]),
            "root_bending_moment_nm": _peak(wrench[:, 3]),
            "lift_n": _peak(wrench[:, 2]),
            "target_heave_m": _peak(run.targets[:, 0, 0]),
            "target_pitch_rad": _peak(run.targets[:, 0, 1]),
            "setpoint_heave_m": _peak(run.setpoints[:, 0, 0]),
            "setpoint_pitch_rad": _peak(run.setpoints[:, 0, 1]),
        },
        "setpoint_commands": [command for _, command in run.commands],
        "replay": {
            "tolerance_rel": tolerance,
            "model_replayed": facts["model_replayed"],
            "profile_replayed": facts["profile"] is not None,
            "max_rel_difference": report.max_rel,
            "max_abs_difference": report.max_abs,
            "worst_signal": worst.name if worst else None,
            "passed": report.max_rel <= tolerance,
        },
    }


# --- regenerate ----------------------------------------------------------------------------


def _profile(work: Path, duration_s: float) -> Path:
    """The free-flight profile of the default config over ``duration_s`` (what ``hybrid-tunnel
    simulate freeflight --duration S`` writes as profile.csv)."""
    from ros_nodes.cli.simulate_cmd import write_freeflight_profile
    from sim_core.run_config import load_run_config, with_changes
    from sim_core.studies.simulation import simulate_freeflight

    config = with_changes(load_run_config(), loop={"duration_s": duration_s})
    out = work / "freeflight"
    out.mkdir(exist_ok=True)
    return write_freeflight_profile(simulate_freeflight(config), config, out / PROFILE_FILE)


def _record(
    work: Path, mode: str, *, duration_s: float, domain_id: int | None, say: Any
) -> dict[str, Any]:
    """One lockstep run of ``mode`` into ``work/<mode>/``, trimmed to the bag, with its
    expected.json; refused (the bag kept aside) if its replay or its size is off."""
    from ros_nodes.launcher import RunError, RunOptions, launch

    bag = work / mode
    profile = _profile(work, duration_s) if mode == RunMode.FEEDFORWARD else None
    say(f"recording {mode} ({duration_s:g} s, lockstep)")
    code = launch(
        RunOptions(
            mode=mode,
            clock=ClockMode.LOCKSTEP.value,
            duration_s=duration_s,
            profile=profile,
            out=bag,
            domain_id=domain_id,
            report=False,
        ),
        say,
    )
    if code != 0:
        raise RunError(f"the {mode} run failed (exit code {code}); bags/ left unchanged")
    for path in list(bag.iterdir()):
        if path.suffix != ".mcap" and path.name not in _KEPT:
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    if profile is not None:
        shutil.copyfile(profile, bag / PROFILE_FILE)
    figures = expected_figures(bag)
    if not figures["replay"]["passed"]:
        replay = figures["replay"]
        kept = Path(tempfile.mkdtemp(prefix=f"hybrid_tunnel_failed_{mode}_")) / mode
        shutil.move(bag, kept)
        raise RunError(
            f"{mode}: the offline replay differs by {replay['max_rel_difference']:.3g} "
            f"relative ({replay['worst_signal']}), beyond {REPLAY_TOLERANCE:g}; the bag "
            f"is kept in {kept}"
        )
    if figures["mcap_bytes"] > MAX_BAG_BYTES:
        raise RunError(
            f"{mode}: the bag has {figures['mcap_bytes']} bytes, more than "
            f"{MAX_BAG_BYTES}; use a shorter --duration"
        )
    (bag / EXPECTED_FILE).write_text(json.dumps(figures, indent=2) + "\n")
    return figures


def regenerate(
    out: Path,
    *,
    modes: tuple[str, ...] = RUN_MODES,
    duration_s: float = DEFAULT_DURATION_S,
    domain_id: int | None = None,
    say: Any = print,
) -> dict[str, dict[str, Any]]:
    """Record the bags of ``modes`` into ``out/<mode>/`` (replacing them) with expected.json."""
    from sim_core.errors import ConfigError

    if duration_s <= 0:
        raise ConfigError(f"--duration = {duration_s!r}: expected > 0 s")
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix=".regenerate-", dir=out) as tmp:
        work = Path(tmp)
        for mode in modes:
            results[mode] = _record(work, mode, duration_s=duration_s, domain_id=domain_id, say=say)
        for mode in modes:
            target = out / mode
            if target.exists():
                shutil.rmtree(target)
            (work / mode).replace(target)
            figures = results[mode]
            say(
                f"{target}: {figures['steps']} steps, {figures['mcap_bytes']} bytes, replay max "
                f"relative difference {figures['replay']['max_rel_difference']:.3g}"
            )
    return results


def handle(args: argparse.Namespace) -> int:
    modes = tuple(dict.fromkeys(args.mode)) if args.mode else RUN_MODES
    regenerate(
        args.out,
        modes=modes,
        duration_s=args.duration,
        domain_id=args.domain_id,
        say=lambda text: print(text, flush=True),
    )
    return 0
