"""``hybrid-tunnel console``: the operator console of a run, in a browser."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ros_nodes.cli.common import namespace_argument

DESCRIPTION = """Serve the operator console of the run in ROS domain --domain-id: a page (open
the printed address in a browser) with the live heave, pitch and root loads against the offline
free-flight reference, the supervisor's state, each node's health, and the arm, start, stop and
e-stop buttons, which call the supervisor's services (refused there as from the command line).
Binds 127.0.0.1 by default; a bind beyond loopback needs --allow-remote and a token that every
command carries (without it the page is read-only), read from --token-file or the environment
variable HYBRID_TUNNEL_CONSOLE_TOKEN (never from the command line, where ps shows it). Requests
whose Host is not a loopback name, the bind address or an --allow-host name are refused (DNS
rebinding). 'hybrid-tunnel run --console' starts it with the run."""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "console", help="watch and steer a run in a browser", description=DESCRIPTION
    )
    parser.add_argument("--domain-id", type=int, required=True, help="the run's ROS_DOMAIN_ID")
    parser.add_argument(
        "--namespace",
        type=namespace_argument,
        default="",
        metavar="NS",
        help="the run's ROS namespace (hybrid-tunnel run --namespace; default: the root)",
    )
    parser.add_argument("--config", type=Path, help="the run's config (for the reference)")
    parser.add_argument("--mode", choices=("feedback", "feedforward"), default="feedback")
    parser.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="the run's duration: the charts' time axis and the reference (default: config)",
    )
    parser.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default loopback)")
    parser.add_argument("--port", type=int, default=8080, help="TCP port (0: any free port)")
    parser.add_argument(
        "--token-file",
        type=Path,
        help="file whose first line is the token every command must carry "
        "(or the environment variable HYBRID_TUNNEL_CONSOLE_TOKEN)",
    )
    parser.add_argument(
        "--allow-host",
        action="append",
        default=[],
        metavar="NAME",
        help="a further Host name the page may be opened by (repeatable; loopback names and the "
        "bind address are always allowed)",
    )
    parser.add_argument(
        "--allow-remote", action="store_true", help="allow a bind beyond loopback (needs --token)"
    )
    parser.add_argument(
        "--runs-dir",
        type=Path,
        default=Path("runs"),
        help="directory of earlier runs the page lists (default runs)",
    )
    parser.set_defaults(handler=run_console)


def console_parameters(args: argparse.Namespace) -> list[str]:
    """The console node's ROS arguments for ``args``."""
    from ros_nodes.launcher.console_phase import WAKE_INTERVAL_S

    values = {
        "mode": args.mode,
        "clock_mode": args.clock,
        "use_sim_time": "true" if args.clock == "lockstep" else "false",
        "host": args.host,
        "port": str(args.port),
        "allow_remote": "true" if args.allow_remote else "false",
        "runs_dir": str(args.runs_dir),
        "executor_wake_interval_s": str(WAKE_INTERVAL_S),
        "config_file": str(args.config.resolve()) if args.config else "",
    }
    if args.duration is not None:
        values["loop.duration_s"] = str(float(args.duration))
    ros_args = ["--ros-args", *(["-r", f"__ns:={args.namespace}"] if args.namespace else [])]
    for name, value in values.items():
        ros_args += ["-p", f"{name}:={value}" if value != "" else f"{name}:=''"]
    return ros_args


def run_console(args: argparse.Namespace) -> int:
    from ros_nodes.console.server import HOSTS_ENV, TOKEN_ENV, TOKEN_FILE_ENV, read_token

    os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    token = read_token(path=args.token_file)  # the node reads it from its environment
    os.environ.pop(TOKEN_FILE_ENV, None)
    if token:
        os.environ[TOKEN_ENV] = token
    if args.allow_host:
        given = [os.environ.get(HOSTS_ENV, ""), *args.allow_host]
        os.environ[HOSTS_ENV] = ",".join(name for name in given if name)
    from ros_nodes.nodes import console

    return console.main(["hybrid-tunnel-console", *console_parameters(args)])
