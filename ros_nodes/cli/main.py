"""Entry point of ``hybrid-tunnel``: dispatches subcommands, turns project errors into one line.

Exit codes: 0 success; 1 a run failed or ended in fault; 2 bad configuration or option;
3 bad data file; 4 model cannot be built or solved; 5 a measured record refused (platform
identify, specimen identify); 6 a run ended by an e-stop (estopped); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import os
import sys

# One BLAS thread: the problems are small and the machines shared (a threaded BLAS makes the
# beam's eigenproblem 30x slower under load). Set before numpy loads; the user may override.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
from collections.abc import Sequence

from sim_core import __version__
from sim_core.errors import HybridTunnelError

EPILOG = """exit codes: 0 ok; 1 run failed or ended in fault; 2 bad configuration or option;
3 bad data file; 4 model cannot be built or solved; 5 record refused (platform or specimen
identify); 6 run ended by an e-stop; 130 interrupted"""


def build_parser() -> argparse.ArgumentParser:
    from ros_nodes.cli import (
        bag_cmd,
        bags_cmd,
        beam_cmd,
        campaign_cmd,
        config_cmd,
        console_cmd,
        flutter_cmd,
        model_cmd,
        net_cmd,
        platform_cmd,
        replay_cmd,
        run_cmd,
        simulate_cmd,
        specimen_cmd,
    )

    parser = argparse.ArgumentParser(
        prog="hybrid-tunnel",
        description="Hybrid wind-tunnel test orchestrator: equivalent beam, aeroelastic model, "
        "ROS 2 runs of a heave-pitch platform.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    beam_cmd.register(sub)
    flutter_cmd.register(sub)
    simulate_cmd.register(sub)
    model_cmd.register(sub)
    config_cmd.register(sub)
    run_cmd.register(sub)
    net_cmd.register(sub)
    console_cmd.register(sub)
    bag_cmd.register(sub)
    replay_cmd.register(sub)
    bags_cmd.register(sub)
    platform_cmd.register(sub)
    specimen_cmd.register(sub)
    campaign_cmd.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except HybridTunnelError as exc:
        print(f"hybrid-tunnel {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"hybrid-tunnel {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
