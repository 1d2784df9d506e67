"""The console in a run started by the launcher (``hybrid-tunnel run --console``).

The console is an extra process, never a required node: it is not in the supervisor's list, and
its death is logged but ends nothing. With a console the launcher does not arm and start the run
itself: it waits for the operator to do it from the page (or from the command line, through the
same services), and after the run keeps the console serving the summary and plots until Ctrl-C
(or ``linger_s``).

The token reaches the console process in its environment (``HYBRID_TUNNEL_CONSOLE_TOKEN``),
never in its parameters file (which ends in the run directory's ``logs/``) nor on a command line.
"""

from __future__ import annotations

import dataclasses
import math
import signal
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import yaml

from ros_nodes import names
from ros_nodes.console.server import HOSTS_ENV, TOKEN_ENV, TOKEN_FILE_ENV
from ros_nodes.launcher.errors import RunError
from ros_nodes.launcher.processes import NodeProcess, start_node, stop_nodes, tail


class Launch(Protocol):
    """What the console phase uses of a run (:class:`ros_nodes.launcher.phases.Launch`)."""

    options: Any
    bag: Path
    work_dir: Path
    console: NodeProcess | None
    console_url: str
    client: Any
    nodes: Any
    interrupted: bool

    def say(self, line: str) -> None: ...


NODE_NAME = "console"
MODULE = "ros_nodes.nodes.console"


@dataclass(frozen=True)
class ConsoleOptions:
    host: str = "127.0.0.1"
    port: int = 8080
    """TCP port; 0 picks a free one (the launcher chooses it before the start, to print it)."""
    token: str = ""
    """Never written to a file nor a command line: the console gets it in its environment."""
    allow_remote: bool = False
    hosts: tuple[str, ...] = ()
    """Further ``Host`` names the page answers to (DNS rebinding: docs/console.md)."""
    linger_s: float | None = None
    """After the run: how long the console keeps serving (None: until Ctrl-C; 0: it closes)."""
    operator_timeout_s: float = 3600.0
    """How long the launcher waits for the operator to start the run from the page."""
    operator: bool = True
    """The operator arms and starts the run (``--console``); else the launcher does
    (``--foxglove`` alone)."""
    foxglove_port: int = -1
    """Port of the Foxglove live server (-1: none; 0: any free port)."""

    def url(self, port: int) -> str:
        query = f"?token={self.token}" if self.token else ""
        return f"http://{self.host}:{port}/{query}"


def free_port(host: str) -> int:
    """A TCP port free on ``host`` now (the console binds it a moment later)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        return int(probe.getsockname()[1])


def accepts(host: str, port: int) -> bool:
    """Whether something accepts TCP connections on ``host:port`` now."""
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


WAKE_INTERVAL_S = 0.01
"""The console's ``executor_wake_interval_s`` (:mod:`ros_nodes.executor`): it takes the 1 kHz
topics in batches, waking at most every 10 ms, instead of preempting the loop's processes once
per message (a sample then waits up to 10 ms before it goes to the page)."""


def params_file(
    options: ConsoleOptions,
    port: int,
    runs_dir: Path,
    base: dict[str, object],
    path: Path,
    *,
    duration_s: float | None = None,
    namespace: str = "",
) -> Path:
    """Write the console's parameters (``base``: the run's common ones) to ``path``: never the
    token (:func:`console_env` carries it)."""
    values = {
        "host": options.host,
        "port": port,
        "allow_remote": options.allow_remote,
        "runs_dir": str(runs_dir.resolve()),
        "foxglove_port": options.foxglove_port,
        "executor_wake_interval_s": WAKE_INTERVAL_S,
    }
    if duration_s is not None:  # the page's time axis and reference follow --duration
        values["loop.duration_s"] = float(duration_s)
    document = {  # the run's common parameters as the run's nodes have them: for every node
        "/**": {"ros__parameters": dict(base)},
        names.qualified(NODE_NAME, namespace): {"ros__parameters": values},
    }
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def console_env(options: ConsoleOptions, env: dict[str, str]) -> dict[str, str]:
    """The console process's environment: ``env`` with the token of ``options`` (else the one
    the launcher's own environment holds, read by the console itself) and its further Host
    names."""

    own = dict(env)
    if options.token:
        own.pop(TOKEN_FILE_ENV, None)
        own[TOKEN_ENV] = options.token
    if options.hosts:
        given = [own.get(HOSTS_ENV, ""), *options.hosts]
        own[HOSTS_ENV] = ",".join(name for name in given if name)
    return own


CONSOLE_START_TIMEOUT_S = 30.0
"""How long the launcher waits for the console's page to answer before it says so."""


def start_console(run: Launch, params_path: Path, env: dict[str, str]) -> None:
    """Start the console process of ``run`` (announced once its page answers)."""

    console = run.options.console
    assert console is not None and run.client is not None
    from ros_nodes.console.foxglove_live import HOST as FOXGLOVE_HOST

    port = console.port or free_port(console.host)
    if console.foxglove_port == 0:
        console = dataclasses.replace(console, foxglove_port=free_port(FOXGLOVE_HOST))
    common = yaml.safe_load(params_path.read_text())["/**"]["ros__parameters"]
    common = {**common, "mode": run.options.mode}
    own = params_file(
        console,
        port,
        run.bag.parent,
        common,
        run.work_dir / "console_params.yaml",
        duration_s=run.duration_s,
        namespace=run.options.namespace,
    )
    process = run.console = start_node(
        names.CONSOLE,
        own,
        console_env(console, env),
        run.work_dir,
        namespace=run.options.namespace,
        keep_fds=run.lease.fds if run.lease else (),
    )
    run.console_url = console.url(port)
    try:  # a console that dies or does not answer is only reported: the run goes on
        run.client.spin_until(
            lambda: process.returncode is not None or accepts(console.host, port),
            CONSOLE_START_TIMEOUT_S,
            "the console",
        )
    except RunError as error:
        run.say(f"console: not serving ({error}); the run goes on without it")
    if process.returncode is not None:
        run.say(
            f"console: exited with code {process.returncode}; the run goes on without it; "
            f"last log lines:\n{tail(process.log_path)}"
        )
    if console.foxglove_port >= 0:
        run.say(f"foxglove live: ws://{FOXGLOVE_HOST}:{console.foxglove_port} (loopback only)")
    note = " (arm and start the run there)" if console.operator else ""
    run.say(f"console: {run.console_url}{note}")


def await_operator(run: Launch) -> None:
    """With a console the operator arms and starts the run (the page or the services)."""

    client = run.client
    assert client is not None and run.options.console is not None
    client.spin_until(
        lambda: client.state in (names.RUNNING, *names.ENDED),
        run.options.console.operator_timeout_s,
        "the operator to start the run",
    )
    if client.state != names.RUNNING:
        try:  # the reason comes on /diagnostics, shortly after the state
            client.spin_until(lambda: client.reason_state == client.state, 2.0, "the reason")
        except RunError:
            pass
        raise RunError(f"the run did not start: {client.state} ({client.reason})")
    run.say(f"running ({', '.join(run.nodes)}), started from the console")


def report_exit(run: Launch, when: str) -> bool:
    """Say so if the console process has exited (``when``: "during the run", ...); True then."""

    if run.console is None or run.console.returncode is None:
        return False
    run.say(
        f"console: exited with code {run.console.returncode} {when}; the run went on without "
        f"it; last log lines:\n{tail(run.console.log_path)}"
    )
    return True


RELAY_TIMEOUT_S = 5.0
"""How long the launcher waits, after the run, for the console to relay the final state."""


def relayed(run: Launch) -> None:
    """Wait (bounded) until the console has relayed the run's final state to its pages: closed at
    once (``linger_s`` 0), a console that lagged behind the run never showed the end."""

    client = run.client
    if client is None or not client.is_open or run.console is None:
        return
    if report_exit(run, "during the run"):
        return

    def shown() -> bool:
        """The console relays the supervisor's final state and, once the supervisor has given
        it, the reason for it (an e-stop's reason names its caller a moment after the state)."""
        if run.console is None or run.console.returncode is not None:
            return True
        values = client.node_values.get(NODE_NAME, {})
        if values.get("state") != client.state:
            return False
        return client.reason_state != client.state or values.get("reason") == client.reason

    try:
        client.spin_until(shown, RELAY_TIMEOUT_S, "the console to show the end of the run")
    except RunError:
        run.say(f"console: the final state not relayed within {RELAY_TIMEOUT_S:g} s")


def linger(run: Launch) -> None:
    """After the report: keep serving the page until Ctrl-C (SIGINT or SIGTERM) or ``linger_s``,
    then stop it. The signals are caught here whatever this process inherited: a launcher
    started in the background by a shell ignores SIGINT from birth, and ``kill -INT`` must
    still end the linger."""

    if run.console is None:
        return
    linger_s = run.options.console.linger_s if run.options.console else 0.0
    if run.console.returncode is None and linger_s != 0:
        run.say(f"console still at {run.console_url} (Ctrl-C to close)")
        end = time.monotonic() + (linger_s if linger_s is not None else math.inf)
        stop = threading.Event()
        previous = {
            sig: signal.signal(sig, lambda signum, frame: stop.set())
            for sig in (signal.SIGINT, signal.SIGTERM)
        }
        try:
            while time.monotonic() < end and not (stop.is_set() or run.interrupted):
                if report_exit(run, "after the run"):
                    break
                stop.wait(0.2)  # nothing to spin: only waiting for the operator's Ctrl-C
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    stop_nodes([run.console])
