"""``hybrid-tunnel run feedback|feedforward``: a whole ROS 2 run, every node its own process.

Each run gets its own directory under ``--out`` (:mod:`ros_nodes.run_dirs`), so the same command
can be repeated. Feedforward without ``--profile`` plays the free-flight response of the run's
own config (what ``simulate freeflight`` writes as ``profile.csv``), kept in the run directory.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ros_nodes import run_dirs
from ros_nodes.cli.common import namespace_argument
from sim_core.run.modes import CLOCK_MODES, RUN_MODES, ClockMode, RunMode

if TYPE_CHECKING:
    from ros_nodes.launcher.console_phase import ConsoleOptions
    from sim_core.run_config import RunConfig


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "run",
        help="run a hybrid test on ROS 2 (simulated tunnel and platform) and record it",
        description="Start every node as its own process (LOCALHOST discovery, its own ROS "
        "domain, DDS sockets on loopback and shared memory only), arm and start the run through "
        "the supervisor, stop it after the duration, shut down cleanly and write summary.json "
        "and plots into the run's directory: OUT/MODE-CLOCK-YYYYmmdd-HHMMSS (UTC), with "
        "OUT/latest linking to the newest run, so a repeated command never overwrites an earlier "
        "run. The config is checked first, as `config --check --for run` checks it (exit 2, "
        "before any node starts). Ctrl-C stops the run as its end does (the platform back to "
        "neutral, the whole stop recorded, reason 'interrupted (Ctrl-C)'), then exits 130; a "
        "second Ctrl-C brakes with the e-stop. Exit 0: the run ended done; 1: a fault, a failure "
        "or a node that did not exit cleanly; 2: a bad config; 3: a bad data file; 6: an e-stop "
        "ended the run; 7: "
        "the run ended done but its own estimate of its error (summary.json 'fidelity') is "
        "beyond fidelity.tolerance, flagged OUT OF TOLERANCE; 130: interrupted.",
    )
    parser.add_argument("mode", choices=RUN_MODES)
    parser.add_argument("--clock", choices=CLOCK_MODES, default=ClockMode.REALTIME.value)
    parser.add_argument(
        "--duration", type=float, default=None, metavar="S", help="run time (default: config)"
    )
    parser.add_argument("--config", type=Path, default=None, metavar="FILE", help="run config")
    parser.add_argument(
        "--speed",
        type=float,
        default=None,
        metavar="M_S",
        help="the test point's airspeed, m/s (the config's flight.speed_m_s otherwise)",
    )
    parser.add_argument(
        "--amplitude",
        type=float,
        default=None,
        metavar="M_S",
        help="the test point's gust amplitude, m/s (gust.amplitude_m_s)",
    )
    parser.add_argument(
        "--gradient",
        type=float,
        default=None,
        metavar="M",
        help="the test point's gust gradient H, m (gust.gradient_m)",
    )
    parser.add_argument(
        "--profile",
        type=Path,
        default=None,
        metavar="FILE",
        help="motion profile to play (feedforward; default: the free-flight response of the "
        "config, as simulate freeflight writes it)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=run_dirs.DEFAULT_PARENT,
        metavar="DIR",
        help="directory of the runs: each run writes its own subdirectory, DIR/latest links to "
        f"the newest (default: {run_dirs.DEFAULT_PARENT})",
    )
    parser.add_argument(
        "--domain-id", type=int, default=None, metavar="N", help="ROS_DOMAIN_ID (default: free)"
    )
    parser.add_argument(
        "--namespace",
        type=namespace_argument,
        default="",
        metavar="NS",
        help="the rig's ROS namespace (e.g. /rig_a): every node, topic and service of the run "
        "under it, so two rigs share a ROS domain without seeing each other (default: the root)",
    )
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=50,
        metavar="N",
        help="realtime clock: SCHED_FIFO priority 1-99 of the loop's nodes (the recorder and "
        "supervisor run just above normal processes); 0: normal scheduling. Needs CAP_SYS_NICE or "
        "an rtprio limit, else each node warns and runs normally (default: 50, as ros2_control)",
    )
    parser.add_argument(
        "--no-compensation",
        action="store_true",
        help="feedback: the bare loop, no delay or servo compensation (the run config's "
        "compensation.enabled: false)",
    )
    _add_network_arguments(parser)
    _add_console_arguments(parser)
    parser.set_defaults(handler=handle)


def _add_network_arguments(parser: argparse.ArgumentParser) -> None:
    """The transport options: the network ones of ``net``, remote nodes, the DDS transport."""
    from ros_nodes.cli.net_cmd import add_network_arguments

    add_network_arguments(parser)
    parser.add_argument(
        "--remote-nodes",
        default="",
        metavar="A,B",
        help="distributed run: required nodes the peers run (started there by hand, see "
        "docs/distributed.md); the launcher starts the others and waits for all",
    )
    parser.add_argument(
        "--external-nodes",
        default="",
        metavar="A,B",
        help="required nodes run outside the launcher on this machine, a real driver in place of "
        "the simulated one (load_source, motion_platform, aeroelastic_model, ...): not started, "
        "waited for in the run's domain; the launcher prints the simulated node's command "
        "(docs/drivers.md)",
    )
    parser.add_argument(
        "--transport",
        choices=("confined", "rmw"),
        default="confined",
        help="confined (default): a Fast DDS profile binding only loopback and shared memory "
        "(and --interface); rmw: the rmw's own transports, reachable from the network (for "
        "comparisons only, see README 'Security')",
    )


def _add_console_arguments(parser: argparse.ArgumentParser) -> None:
    """The operator console's options (a group of their own in ``--help``)."""
    console = parser.add_argument_group(
        "operator console",
        "--console serves a page (printed address) with the live run and the arm, start, stop and "
        "e-stop buttons; the run then waits for the operator to arm and start it there, and the "
        "page stays up after the run (summary, plots) until Ctrl-C",
    )
    console.add_argument("--console", action="store_true", help="serve the operator console")
    console.add_argument(
        "--console-host", default="127.0.0.1", metavar="ADDR", help="bind address (loopback)"
    )
    console.add_argument(
        "--console-port", type=int, default=8080, metavar="PORT", help="TCP port (0: any free)"
    )
    console.add_argument(
        "--console-token-file",
        type=Path,
        default=None,
        metavar="FILE",
        help="file whose first line is the token every command must carry (or the environment "
        "variable HYBRID_TUNNEL_CONSOLE_TOKEN; never on the command line, where ps shows it)",
    )
    console.add_argument(
        "--console-allow-remote",
        action="store_true",
        help="allow a bind beyond loopback (needs a token of at least 16 characters)",
    )
    console.add_argument(
        "--console-allow-host",
        action="append",
        default=[],
        metavar="NAME",
        help="a Host name the page may be reached by besides loopback and the bind address "
        "(repeatable; other Hosts are refused against DNS rebinding)",
    )
    console.add_argument(
        "--console-linger",
        type=float,
        default=None,
        metavar="S",
        help="seconds the page stays up after the run (default: until Ctrl-C; 0: closes)",
    )
    console.add_argument(
        "--foxglove",
        action="store_true",
        help="also serve the console's channels to Foxglove (ws://ADDR:--foxglove-port)",
    )
    console.add_argument(
        "--foxglove-port", type=int, default=8765, metavar="PORT", help="Foxglove port (8765)"
    )


def _own_profile(config_path: Path | None, duration_s: float | None, work: Path) -> Path:
    """The free-flight response of the run's config as a motion profile in ``work``: over the
    config's duration, or the run's when that is longer (a shorter run plays its beginning)."""
    from ros_nodes.cli.simulate_cmd import write_freeflight_profile
    from sim_core.run_config import load_run_config, with_changes
    from sim_core.studies.simulation import simulate_freeflight

    config = load_run_config(config_path)
    if duration_s is not None and duration_s > config.loop.duration_s:
        config = with_changes(config, loop={"duration_s": duration_s})
    return write_freeflight_profile(simulate_freeflight(config), config, work / "profile.csv")


def _console_options(args: argparse.Namespace) -> ConsoleOptions | None:
    """The console the run serves (``ConsoleOptions``), its bind checked; None without one."""
    if not (args.console or args.foxglove):
        return None
    from ros_nodes.console.server import check_bind, read_token
    from ros_nodes.launcher.console_phase import ConsoleOptions

    token = read_token(path=args.console_token_file)
    check_bind(args.console_host, token or None, args.console_allow_remote)
    return ConsoleOptions(
        host=args.console_host,
        port=args.console_port,
        token=token,
        hosts=tuple(args.console_allow_host),
        allow_remote=args.console_allow_remote,
        linger_s=args.console_linger if args.console else 0.0,
        operator=args.console,
        foxglove_port=args.foxglove_port if args.foxglove else -1,
    )


def handle(args: argparse.Namespace) -> int:
    from sim_core.run.preflight import check_run, drift_warning
    from sim_core.run_config import load_run_config

    def say(text: str) -> None:
        print(text, flush=True)

    # One validation before anything starts or is written, what `config --check --for run`
    # makes: plausibility, every stage of the loop, and in feedback the envelope.
    config = _with_test_point(load_run_config(args.config), args)
    source = str(args.config) if args.config else None
    check_run(config, source, envelope=args.mode == RunMode.FEEDBACK)
    if args.profile is not None:
        from sim_core.studies.profile import load_profile

        load_profile(args.profile, config.platform.limits())
    if args.mode == RunMode.FEEDBACK:
        warning = drift_warning(config, args.duration)
        if warning:
            print(warning, file=sys.stderr, flush=True)

    console = _console_options(args)
    with tempfile.TemporaryDirectory(prefix="hybrid_tunnel_point_") as work:
        if _test_point(args):  # the nodes (and the report) read the point's own config
            from sim_core.run_config import run_config_text

            args.config = Path(work) / "run_config.yaml"
            args.config.write_text(run_config_text(config), encoding="utf-8")
        return _run_into_new_dir(args, console, say)


TEST_POINT = (
    ("speed", "flight.speed_m_s"),
    ("amplitude", "gust.amplitude_m_s"),
    ("gradient", "gust.gradient_m"),
)
"""The test-point options: option -> the run config's ``section.field``."""


def _test_point(args: argparse.Namespace) -> dict[str, float]:
    return {key: getattr(args, o) for o, key in TEST_POINT if getattr(args, o) is not None}


def _with_test_point(config: RunConfig, args: argparse.Namespace) -> RunConfig:
    """``config`` at the test point of ``--speed``, ``--amplitude`` and ``--gradient``."""
    from sim_core.run_config import with_fields

    return with_fields(config, _test_point(args))


def _run_into_new_dir(
    args: argparse.Namespace, console: ConsoleOptions | None, say: Callable[[str], None]
) -> int:
    new_parent = not args.out.exists()
    run_dir = run_dirs.new_run_dir(args.out, args.mode, args.clock)  # made here, atomically
    try:
        code = _launch_into(args, run_dir, console, say)
    finally:
        if run_dirs.discard_if_empty(run_dir):  # refused before the recorder wrote anything
            if new_parent:
                run_dirs.discard_if_empty(args.out)
        else:
            link = run_dirs.point_latest(run_dir)
            say(f"latest run: {link} -> {run_dir.name}")
    return code


def _launch_into(
    args: argparse.Namespace,
    run_dir: Path,
    console: ConsoleOptions | None,
    say: Callable[[str], None],
) -> int:
    """The run into ``run_dir`` (made, empty), with its own profile when feedforward has none."""
    from ros_nodes.launcher import RunOptions, launch

    with tempfile.TemporaryDirectory(prefix="hybrid_tunnel_profile_") as work:
        profile = args.profile
        if args.mode == RunMode.FEEDFORWARD and profile is None:
            profile = _own_profile(args.config, args.duration, Path(work))
            say(
                "feedforward without --profile: playing the free-flight response of "
                + (str(args.config) if args.config else "the embedded default config")
                + " (what `hybrid-tunnel simulate freeflight` writes as profile.csv), kept as "
                f"{run_dir / 'profile.csv'}"
            )
        options = RunOptions(
            mode=args.mode,
            clock=args.clock,
            duration_s=args.duration,
            config=args.config,
            profile=profile,
            out=run_dir,
            domain_id=args.domain_id,
            namespace=args.namespace,
            rt_priority=args.rt_priority,
            extra_params=({"/**": {"compensation.enabled": False}} if args.no_compensation else {}),
            transport=args.transport,
            peers=tuple(args.peers),
            interface=args.interface,
            remote_nodes=tuple(name for name in args.remote_nodes.split(",") if name),
            external_nodes=tuple(name for name in args.external_nodes.split(",") if name),
            console=console,
        )
        code = launch(options, say)
        if args.profile is None and profile is not None and any(run_dir.iterdir()):
            shutil.copyfile(profile, run_dir / "profile.csv")
    return int(code)
