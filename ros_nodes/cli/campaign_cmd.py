"""``hybrid-tunnel campaign``: run a matrix of test points and report them (docs/campaigns.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ros_nodes.cli.common import progress_bar
from sim_core.campaign import load_campaign

DESCRIPTION = """Run a test campaign: every combination of the values a campaign file gives
for the fields it varies (e.g. flight.speed_m_s and gust.amplitude_m_s), each a `hybrid-tunnel run`
of the base config with those values, one after the other. The campaign's directory (--out,
default campaigns/<file name>) holds the campaign file (matrix.yaml), the index of its points
(campaign.sqlite: values, run directory, end state, figures), each point's run config
(points/NAME.yaml) and its runs (runs/NAME/, latest the last). Run the same command again to
resume: points that ended done are skipped, the others run again. A point that ends otherwise
(a fault, an e-stop, a failure) stops the campaign unless --continue-on-fault. Ctrl-C stops the
running point as a run's end does and then the campaign (exit 130); a second Ctrl-C brakes it.
The file's format: docs/campaigns.md."""

REPORT = """Report a campaign's points: report.csv and report.md (values, end state, peak root
bending moment, the root-moment error against free flight, the run's own estimate of it and the
offline prediction of each point by `simulate hybrid`) and report_<field>.png per varied field,
written into the campaign's directory."""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser("campaign", help="run and report a matrix of test points")
    commands = parser.add_subparsers(dest="campaign_command", metavar="COMMAND", required=True)
    run_parser = commands.add_parser(
        "run",
        help="run (or resume) every test point of a campaign file",
        description=DESCRIPTION,
        epilog="exit codes: 0 every point done; 1 a point ended otherwise; 2 bad campaign file "
        "or --out; 130 interrupted",
    )
    run_parser.add_argument("matrix", type=Path, metavar="CAMPAIGN.yaml")
    run_parser.add_argument("--out", type=Path, help="campaign directory")
    run_parser.add_argument(
        "--continue-on-fault",
        action="store_true",
        help="run the other points when one does not end done",
    )
    run_parser.set_defaults(handler=_run)
    report_parser = commands.add_parser(
        "report", help="table and plots of a campaign's points", description=REPORT
    )
    report_parser.add_argument("matrix", type=Path, metavar="CAMPAIGN.yaml")
    report_parser.add_argument("--out", type=Path, help="campaign directory")
    report_parser.add_argument(
        "--no-offline", action="store_true", help="skip the offline prediction of each point"
    )
    report_parser.add_argument("--no-plots", action="store_true", help="only the tables")
    report_parser.set_defaults(handler=_report)
    compare_parser = commands.add_parser(
        "compare",
        help="two runs side by side",
        description="Two recorded runs (run directories) side by side: their test points, end "
        "states and figures (summary.json), and per signal (measured motion, balance wrench, "
        "setpoint) the largest difference on the ticks both have, matched on their time from "
        "the first measured state; compare.png overlays their root bending moment and heave.",
        epilog="exit codes: 0 compared; 3 a run that cannot be read",
    )
    compare_parser.add_argument("run_a", type=Path, metavar="RUN_A")
    compare_parser.add_argument("run_b", type=Path, metavar="RUN_B")
    compare_parser.add_argument(
        "--out", type=Path, default=Path("."), help="directory for compare.png and compare.json"
    )
    compare_parser.add_argument("--no-plots", action="store_true", help="only the table")
    compare_parser.set_defaults(handler=_compare)


def _out(args: argparse.Namespace) -> Path:
    return args.out if args.out is not None else Path("campaigns") / args.matrix.stem


def _run(args: argparse.Namespace) -> int:
    from ros_nodes.campaign import run_campaign

    campaign = load_campaign(args.matrix)
    return run_campaign(campaign, _out(args), continue_on_fault=args.continue_on_fault)


def _report(args: argparse.Namespace) -> int:
    from ros_nodes.campaign_report import (
        offline_errors,
        report_rows,
        write_plots,
        write_tables,
    )

    campaign = load_campaign(args.matrix)
    out = _out(args)
    offline = {} if args.no_offline else offline_errors(campaign, progress_bar("offline"))
    rows = report_rows(out, campaign, offline)
    files = write_tables(out, campaign, rows)
    if not args.no_plots:
        files += write_plots(out, campaign, rows)
    print((out / "report.md").read_text(encoding="utf-8"), end="")
    print("wrote " + ", ".join(str(path) for path in files))
    return 0


def _compare(args: argparse.Namespace) -> int:
    import json

    from ros_nodes.run_compare import compare, format_comparison, write_plot
    from sim_core.errors import DataError

    try:
        result = compare(args.run_a, args.run_b)
    except (OSError, ValueError) as exc:
        raise DataError(f"campaign compare: {exc}") from None
    for line in format_comparison(result):
        print(line)
    args.out.mkdir(parents=True, exist_ok=True)
    files = []
    if not args.no_plots:
        files.append(write_plot(result, args.out / "compare.png"))
    data = {key: value for key, value in result.items() if not key.startswith("_")}
    path = args.out / "compare.json"
    path.write_text(json.dumps(data, indent=2), encoding="utf-8")
    files.append(path)
    print("wrote " + ", ".join(str(f) for f in files))
    return 0
