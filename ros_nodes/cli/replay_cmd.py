"""``hybrid-tunnel replay BAG``: re-run the model and the setpoint generation on a bag's inputs."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from sim_core.run.modes import RunMode

DESCRIPTION = """Re-run, offline, what the nodes computed during a recorded run, on the inputs
the bag recorded, with the run config stored in the bag: the numerical substructure on the
recorded balance wrench and measured platform acceleration (feedback runs), the profile player on
the motion profile (feedforward runs, with --profile or a profile.csv in the bag directory), and
ruckig on the recorded targets. Prints, per signal, the largest absolute difference to the
recorded outputs and the same relative to the recorded signal's peak. A lockstep run replays to
round-off; a realtime run only approximately (the model may have paired a wrench with an older
platform state)."""

EPILOG = """exit codes: 0 every relative difference is within --tolerance; 1 beyond it;
3 the bag cannot be read, holds no config, or is damaged (a damaged bag's readable part is
replayed and reported, and the replay says DAMAGED, never ok; see hybrid-tunnel bag check)"""

PROFILE_FILE = "profile.csv"
"""A feedforward bag directory may carry the profile it played under this name."""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "replay",
        help="replay a bag offline and report the largest difference to its recorded outputs",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("bag", type=Path, metavar="BAG", help="bag directory or .mcap file")
    parser.add_argument(
        "--tolerance",
        type=float,
        default=1e-9,
        metavar="REL",
        help="largest accepted difference relative to the signal's peak (default 1e-9)",
    )
    parser.add_argument(
        "--profile",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"motion profile a feedforward run played (default: BAG/{PROFILE_FILE} if present)",
    )
    parser.add_argument(
        "--model-artifact",
        type=Path,
        default=None,
        metavar="FILE",
        help="the model artifact the model node loaded (default: built from the config)",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.set_defaults(handler=handle)


def replay_bag(
    bag: Path, *, profile: Path | None = None, model_artifact: Path | None = None
) -> tuple[dict[str, Any], Any]:
    """``(facts about the bag, ReplayReport)`` of one bag (see the command's description).

    The bag is checked first (:func:`msgs_py.bag.repair.check_bag`); a damaged one is replayed
    from a recovered copy of its readable part, and ``facts["damaged"]`` says what was damaged
    ("" for an intact bag).
    """
    import tempfile

    from msgs_py.bag import repair

    if profile is None and bag.is_dir() and (bag / PROFILE_FILE).is_file():
        profile = bag / PROFILE_FILE
    check = repair.check_bag(bag)
    if check.status == repair.INTACT:
        return _replay(bag, bag, profile, model_artifact, "")
    with tempfile.TemporaryDirectory(prefix="hybrid_tunnel_replay_") as tmp:
        readable = Path(tmp) / "readable"
        repair.recover_bag(bag, readable)
        return _replay(bag, readable, profile, model_artifact, check.damage())


def _replay(
    bag: Path, source: Path, profile: Path | None, model_artifact: Path | None, damaged: str
) -> tuple[dict[str, Any], Any]:
    from msgs_py.bag.arrays import read_bag_arrays, recorded_config, recorded_run
    from sim_core.errors import DataError
    from sim_core.studies.profile import load_profile
    from sim_core.studies.replay import replay_run

    arrays = read_bag_arrays(source)
    try:
        config, config_note = recorded_config(arrays)
    except DataError as error:
        raise DataError(str(error).replace(str(source), str(bag))) from None
    mode = arrays.run_info.get("mode", RunMode.FEEDBACK.value)
    try:
        run = recorded_run(arrays, with_wrench=mode == RunMode.FEEDBACK)
    except DataError as error:
        if not damaged:
            raise
        text = str(error).replace(str(source), str(bag))
        raise DataError(f"{text} (damaged bag: {damaged})") from None
    played = None
    if mode == RunMode.FEEDFORWARD and profile is not None:
        played = load_profile(profile, config.platform.limits())
    report = replay_run(
        config,
        times_s=run.times_s,
        targets=run.targets,
        setpoints=run.setpoints,
        measured=run.measured,
        wrench=run.wrench,
        commands=run.commands,
        profile=played,
        profile_times_s=run.profile_times_s,
        artifact_path=model_artifact,
    )
    facts = {
        "bag": str(bag),
        "mode": mode,
        "clock": arrays.run_info.get("clock", ""),
        "software_version": arrays.run_info.get("software_version", ""),
        "config_sha256": arrays.run_info.get("config_sha256", ""),
        "steps": int(run.stamps_ns.size),
        "unpaired_samples": run.dropped,
        "profile": str(profile) if played is not None else None,
        "model_replayed": run.wrench is not None,
        "damaged": damaged,
        "config_note": config_note,
    }
    return facts, report


def handle(args: argparse.Namespace) -> int:
    from sim_core.errors import ConfigError
    from sim_core.studies.replay import differences_table

    if not args.tolerance >= 0:
        raise ConfigError(f"--tolerance = {args.tolerance!r}: expected a relative value >= 0")
    facts, report = replay_bag(args.bag, profile=args.profile, model_artifact=args.model_artifact)
    worst = report.worst()
    passed = report.max_rel <= args.tolerance and not facts["damaged"]
    code = 3 if facts["damaged"] else 0 if passed else 1
    if args.json:
        document = {**facts, **report.to_dict(), "tolerance": args.tolerance, "passed": passed}
        print(json.dumps(document, indent=2))
        return code
    print(
        f"replay of {facts['bag']}: {facts['mode']} run, {facts['clock'] or 'unknown'} clock, "
        f"{facts['steps']} steps (software {facts['software_version'] or 'unknown'})"
    )
    if not facts["model_replayed"]:
        source = facts["profile"] or "not replayed (no --profile)"
        print(f"  targets came from the profile player; profile: {source}")
    if facts["config_note"]:
        print(f"  {facts['config_note']}")
    if facts["damaged"]:
        print(f"  DAMAGED bag, only its readable part replayed: {facts['damaged']}")
    unpaired = {topic: n for topic, n in facts["unpaired_samples"].items() if n}
    if unpaired:
        print(f"  samples without a partner (skipped): {unpaired}")
    for line in differences_table(report.differences):
        print("  " + line)
    if worst is not None:
        verdict = "ok" if passed else "EXCEEDED"
        if facts["damaged"]:
            verdict = "DAMAGED bag, not ok (see hybrid-tunnel bag check)"
        print(
            f"largest difference: {worst.name} {worst.max_abs:.3e} "
            f"({worst.max_rel:.3e} of its peak); tolerance {args.tolerance:g}: {verdict}"
        )
    elif facts["damaged"]:
        print("DAMAGED bag, not ok (see hybrid-tunnel bag check)")
    return code
