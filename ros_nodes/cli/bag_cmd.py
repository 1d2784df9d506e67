"""``hybrid-tunnel bag check|recover BAG``: what is intact in a bag, and a repaired copy."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from msgs_py.bag import repair

DESCRIPTION = """Check a rosbag2/MCAP bag (a bag directory or an .mcap file) record by record, or
write a repaired copy of its readable part. `check` reports whether the file is MCAP, whether it was
finished (footer and summary), how many chunks are intact, the first corrupt offset, the readable
messages per topic and whether metadata.yaml matches. `recover` streams every readable record into
a new bag directory with the summary, indexes and metadata.yaml rebuilt."""

EPILOG = """exit codes: 0 the bag is intact (recover: and a copy was written); 1 damaged, the
readable part can be recovered (recover: it was recovered); 3 unreadable: no bag, not MCAP, broken
header, or no readable message (nothing written)"""


EXPORT = """Write a recorded run as one table, one row per loop tick (the platform's measured
states, by stamp): time_s (from the first tick), stamp_ns, the measured motion, the setpoint and
the model's target (position, rate and acceleration of heave and pitch; the setpoint of tick k
is the state wanted at t_(k+1)), the balance wrench (forces in N, moments in N m), each on the row
of its own stamp (empty/NaN where the bag has none), and the supervisor's state. CSV (one header
line) or MAT (scipy.io, format 5: a column vector per name, the supervisor's changes as
state_time_s and state), for MATLAB, Excel or pandas."""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "bag",
        help="check a bag, or recover a damaged one",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bag_sub = parser.add_subparsers(dest="bag_command", metavar="SUBCOMMAND", required=True)
    check = bag_sub.add_parser(
        "check", help="report what is intact", description=DESCRIPTION, epilog=EPILOG
    )
    check.add_argument("bag", type=Path, metavar="BAG", help="bag directory or .mcap file")
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.set_defaults(handler=run_check)
    recover = bag_sub.add_parser(
        "recover", help="write a repaired copy", description=DESCRIPTION, epilog=EPILOG
    )
    recover.add_argument("bag", type=Path, metavar="BAG", help="bag directory or .mcap file")
    recover.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="bag directory to create (must not exist); default: BAG_recovered beside BAG",
    )
    recover.add_argument("--json", action="store_true", help="print both reports as JSON")
    recover.set_defaults(handler=run_recover)
    export = bag_sub.add_parser(
        "export",
        help="write a run as a CSV or MAT table, one row per tick",
        description=EXPORT,
        epilog="exit codes: 0 written; 3 no readable bag or no ticks in it",
    )
    export.add_argument("bag", type=Path, metavar="RUN", help="run directory, bag or .mcap")
    export.add_argument("--format", choices=("csv", "mat"), default="csv", help="default csv")
    export.add_argument(
        "--out", type=Path, help="file to write (default: RUN/run.csv or RUN/run.mat)"
    )
    export.set_defaults(handler=run_export)


def run_check(args: argparse.Namespace) -> int:
    report = repair.check_bag(args.bag)
    print(json.dumps(report.as_dict(), indent=2) if args.json else report.format())
    return report.exit_code


def run_recover(args: argparse.Namespace) -> int:
    out = args.out if args.out is not None else repair.default_output(args.bag)
    source, copy = repair.recover_bag(args.bag, out)
    if args.json:
        print(json.dumps({"source": source.as_dict(), "recovered": copy.as_dict()}, indent=2))
    else:
        print(source.format(repair_hint=False))  # this is the repair: no advice to run it
        print(
            f"recovered {copy.messages_readable} messages on {len(copy.topics)} topics into {out}"
            f" ({copy.n_chunks} chunks, summary and indexes rebuilt)"
        )
    return source.exit_code


def run_export(args: argparse.Namespace) -> int:
    from msgs_py.bag.export import run_table, write_csv, write_mat
    from sim_core.errors import DataError

    try:
        table = run_table(args.bag)
    except (OSError, ValueError) as exc:
        raise DataError(f"bag export: {exc}") from None
    base = args.bag if args.bag.is_dir() else args.bag.parent
    out = args.out if args.out is not None else base / f"run.{args.format}"
    path = write_mat(table, out) if args.format == "mat" else write_csv(table, out)
    print(f"wrote {path}: {len(table.stamps_ns)} ticks, {len(table.columns) + 2} columns")
    return 0
