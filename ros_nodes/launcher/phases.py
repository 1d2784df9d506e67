"""The phases of one run: start the nodes, arm and start, run for the duration, stop, shut down.

:class:`Launch` holds the processes, the domain lease and the :class:`SupervisorClient`;
:func:`ros_nodes.launcher.orchestration.launch` drives it and turns its outcome into the exit code.
"""

from __future__ import annotations

import shlex
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import yaml

from msgs_py import topics
from ros_nodes import names
from ros_nodes.launcher import console_phase, firewall, sockets
from ros_nodes.launcher.client import TRANSPORT_VARIABLES, SupervisorClient
from ros_nodes.launcher.domains import DomainLease, node_environment, reserve_domain_id
from ros_nodes.launcher.errors import NodeDied, RunError
from ros_nodes.launcher.params_file import RunOptions, run_params
from ros_nodes.launcher.processes import NodeProcess, node_command, start_node, stop_nodes
from ros_nodes.launcher.transport import (
    Network,
    Transport,
    apply_transport,
    describe,
    parse_transport,
)
from sim_core.errors import ConfigError
from sim_core.run.modes import CLOCK_MODES, RUN_MODES, ClockMode, RunMode

READY_WAIT_S = 20.0
"""How long the launcher waits for the nodes' own reports of readiness before it arms (then it
arms anyway, retrying while the supervisor refuses)."""


def _default_out(mode: str, clock: str) -> Path:
    """A new run directory under ``runs`` (made atomically, as ``hybrid-tunnel run`` makes it)."""
    from ros_nodes import run_dirs

    return run_dirs.new_run_dir(run_dirs.DEFAULT_PARENT, mode, clock)


FIDELITY_KEY = "fidelity_root_moment"
"""The model's diagnostics value the run summary's fidelity section needs
(:func:`sim_core.run.fidelity.fidelity_summary`)."""


EXTERNAL_NEVER = (names.SUPERVISOR, names.RECORDER, names.LOCKSTEP)
"""Nodes a run never leaves to someone else: they run the test, they are not a rig's."""


def external_command(name: str, params_file: Path, env: dict[str, str], namespace: str) -> str:
    """What the launcher prints for an external node: the environment and the command that
    start the simulated one in the run's domain and transport, which a driver matches."""
    variables = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", *TRANSPORT_VARIABLES)
    assignments = [f"{key}={shlex.quote(env[key])}" for key in variables if key in env]
    command = shlex.join(node_command(name, params_file, namespace))
    return (
        f"external node {name}: not started here; waiting for it in the graph. The simulated "
        f"one would be: {' '.join(assignments)} {command}"
    )


def remove_domain_table(domain_id: int, table: str) -> bool:
    """Remove nft table ``table`` of ``domain_id`` unless a run of the domain still runs; whether
    it was removed. The loopback-only table is the domain's, not one run's (runs under different
    namespaces share a domain): the last run out removes it. The domain's lock, taken exclusively
    for a moment, says whether another run holds it (a process of a run still alive holding the
    lease it inherited counts too: the table then stays, and the domain's next run declares it
    anew)."""
    try:
        probe = reserve_domain_id(domain_id)
    except RunError:
        return False
    try:
        firewall.remove(table)
    finally:
        probe.release()
    return True


class Launch:
    """One run: processes, the launcher's own rclpy node, and the orderly shutdown."""

    def __init__(self, options: RunOptions, printer: Callable[[str], None] = print) -> None:
        from sim_core.run_config import load_run_config

        if options.mode not in RUN_MODES:
            raise ConfigError(f"mode = {options.mode!r}: expected feedback or feedforward")
        if options.clock not in CLOCK_MODES:
            raise ConfigError(f"--clock = {options.clock!r}: expected realtime or lockstep")
        if options.mode == RunMode.FEEDFORWARD and options.profile is None:
            raise ConfigError("feedforward needs --profile FILE (a motion profile CSV)")
        self.options = options
        self.say = printer
        self.config = load_run_config(options.config)  # bad config: refused before any process
        if options.profile is not None:
            from sim_core.studies.profile import load_profile

            load_profile(options.profile, self.config.platform.limits())
        self.duration_s = (
            options.duration_s if options.duration_s is not None else self.config.loop.duration_s
        )
        if self.duration_s <= 0:
            raise ConfigError(f"--duration = {self.duration_s}: expected > 0 s")
        if not 0 <= options.rt_priority <= 99:
            raise ConfigError(f"--rt-priority = {options.rt_priority}: expected 0 to 99")
        self.bag = options.out or _default_out(options.mode, options.clock)
        if self.bag.exists() and (not self.bag.is_dir() or any(self.bag.iterdir())):
            # an empty directory is the run's own (ros_nodes.run_dirs made it, atomically)
            raise ConfigError(f"--out {self.bag}: exists already and is not empty; not overwriting")
        self.nodes = names.required_nodes(options.mode, options.clock)
        self.transport = parse_transport(options.transport)
        self.network = Network(tuple(options.peers), options.interface)
        self.network.addresses()  # an interface without IPv4: refused before any process
        unknown = [node for node in options.remote_nodes if node not in self.nodes]
        if unknown:
            raise ConfigError(
                f"--remote-nodes {','.join(unknown)}: not nodes of this run (expected some of "
                f"{', '.join(self.nodes)})"
            )
        if options.remote_nodes and not self.network.distributed:
            raise ConfigError("--remote-nodes needs --peers and --interface (a distributed run)")
        unknown = [node for node in options.external_nodes if node not in self.nodes]
        if unknown:
            raise ConfigError(
                f"--external-nodes {','.join(unknown)}: not nodes of this run (expected some of "
                f"{', '.join(n for n in self.nodes if n not in EXTERNAL_NEVER)})"
            )
        kept = [node for node in options.external_nodes if node in EXTERNAL_NEVER]
        if kept:
            raise ConfigError(
                f"--external-nodes {','.join(kept)}: the launcher's own (the supervisor, the "
                "recorder and the lockstep clock run the test; drivers replace the load source, "
                "the platform and the model)"
            )
        self.processes: list[NodeProcess] = []
        self.lease: DomainLease | None = None
        self.firewall_table = ""
        """The nft table the launcher installed for the run (removed at the end; "" none)."""
        self.work_dir = Path(tempfile.mkdtemp(prefix="hybrid_tunnel_run_"))
        self.client: SupervisorClient | None = None
        self.console: NodeProcess | None = None
        """The console's process (not in :attr:`processes`: its death ends nothing)."""
        self.console_url = ""
        self.exit_codes: dict[str, int] = {}
        self.died: NodeProcess | None = None
        self.interrupted = False
        """SIGINT or SIGTERM arrived (the run stops at the next wait)."""
        self.interrupt_stopping = False
        """The orderly stop of an interrupt is under way: a further signal brakes instead."""
        self.interrupt_count = 0
        """Signals that arrived (set by :func:`launch`'s handlers)."""
        self.interrupt_signal = ""
        """The first of them by name (``SIGINT``, ``SIGTERM``), or ``""``."""
        self.started_wall: float | None = None
        self.ended_wall: float | None = None

    # --- what the supervisor said (empty before the launcher's node is up) -----------------

    @property
    def state(self) -> str:
        return self.client.state if self.client else ""

    @property
    def reason(self) -> str:
        return self.client.reason if self.client else ""

    @property
    def reason_state(self) -> str:
        """The state the supervisor's last reason was given for (it follows the state)."""
        return self.client.reason_state if self.client else ""

    @property
    def node_values(self) -> dict[str, dict[str, str]]:
        """The last diagnostics values of every node (e.g. the platform's loop timing)."""
        return self.client.node_values if self.client else {}

    def _check(self) -> None:
        """Between two spins: a node that died ends the wait, and so does an interrupt
        (:attr:`interrupted`, set by :func:`launch`'s signal handlers)."""
        for process in self.processes:
            if process.returncode is not None and process.stop_signal_sent is None:
                self.died = process
                raise NodeDied(process)
        if self.interrupted and (not self.interrupt_stopping or self.interrupt_count > 1):
            raise KeyboardInterrupt

    # --- phases ----------------------------------------------------------------------------

    def start(self) -> None:
        options = self.options
        self.lease = reserve_domain_id(options.domain_id, namespace=options.namespace)
        domain_id = self.lease.domain_id
        params_file = self.work_dir / "params.yaml"
        params_file.write_text(
            yaml.safe_dump(run_params(options, self.bag, self.duration_s), sort_keys=False)
        )
        env = node_environment(domain_id)
        profile = apply_transport(env, self.transport, self.network, self.work_dir)
        self.say(
            f"hybrid-tunnel run {options.mode} ({options.clock} clock, {self.duration_s:g} s), "
            f"ROS_DOMAIN_ID={domain_id}, bag {self.bag}"
        )
        self.say(describe(self.network, profile))
        self._install_firewall(domain_id)
        transport_env = {name: env[name] for name in TRANSPORT_VARIABLES if name in env}
        client = self.client = SupervisorClient(
            domain_id, self._check, transport_env, namespace=options.namespace
        )
        self.bag.parent.mkdir(parents=True, exist_ok=True)
        outside = (*self.options.remote_nodes, *self.options.external_nodes)
        local = [n for n in self.nodes if n not in outside]
        order = sorted(local, key=lambda name: name != names.RECORDER)  # the recorder first
        for name in order:
            self.processes.append(
                start_node(
                    name,
                    params_file,
                    env,
                    self.work_dir,
                    namespace=options.namespace,
                    keep_fds=self.lease.fds,
                )
            )
        for name in options.external_nodes:
            self.say(external_command(name, params_file, env, options.namespace))
        try:
            client.spin_until(
                lambda: not client.missing_nodes(self.nodes), options.graph_timeout_s, "the nodes"
            )
        except RunError as error:
            if isinstance(error, NodeDied):
                raise
            raise RunError(
                f"the graph is incomplete after {options.graph_timeout_s:.0f} s: missing "
                + ", ".join(client.missing_nodes(self.nodes))
            ) from None
        self._check_confinement(domain_id)
        if options.console is not None:
            console_phase.start_console(self, params_file, env)
        if options.console is not None and options.console.operator:
            console_phase.await_operator(self)
        else:
            self._arm_and_start(client)
            self.say(f"running ({', '.join(self.nodes)})")
        self.started_wall = time.monotonic()

    def _install_firewall(self, domain_id: int) -> None:
        """A single-machine confined run, where the launcher may (root, ``nft``): the domain's
        DDS ports dropped on every interface but loopback for the run's lifetime
        (:func:`ros_nodes.launcher.firewall.local_rules`), a second wall behind the profile."""
        if self.network.distributed and not self.options.namespace and firewall.can_install():
            # the domain is this run's alone: a loopback-only table of it is one a killed
            # single-machine run left, and would drop the peers' traffic
            firewall.remove(firewall.local_table_name(domain_id))
        if self.network.distributed or self.transport != Transport.CONFINED:
            return
        if not firewall.can_install():
            return
        problem = firewall.install(firewall.local_rules(domain_id))
        if problem:
            self.say(f"firewall: not installed ({problem}); the profile alone confines the run")
            return
        self.firewall_table = firewall.local_table_name(domain_id)
        self.say(
            f"firewall: DDS ports of domain {domain_id} dropped on every interface but loopback "
            f"for the run (nft table inet {self.firewall_table})"
        )

    def remove_firewall(self) -> None:
        """At the very end (the nodes and the console gone): the domain's loopback-only table
        goes, unless another run of the domain still runs (:func:`remove_domain_table`)."""
        if self.firewall_table and self.lease is not None:
            if remove_domain_table(self.lease.domain_id, self.firewall_table):
                self.firewall_table = ""

    def _check_confinement(self, domain_id: int) -> None:
        """Before anything arms: no node's DDS socket bound beyond loopback (and the peer
        interface's address), read from /proc (:mod:`ros_nodes.launcher.sockets`). The confined
        transport refuses to arm otherwise; the rmw's own (``--transport rmw``) says what is
        reachable."""
        nodes = {process.name: process.popen.pid for process in self.processes}
        block, fixed = firewall.domain_ports(domain_id), (firewall.UNIQUE_FLOW_PORTS,)
        found = sockets.exposed(nodes, block, fixed, self.network.addresses())
        if not found:
            return
        listed = "; ".join(str(entry) for entry in found)
        if self.transport == Transport.CONFINED:
            raise RunError(
                f"refusing to arm: the confinement does not hold, DDS ports of domain {domain_id} "
                f"bound beyond {', '.join(self.network.addresses())}: {listed}"
            )
        self.say(f"DDS sockets reachable from the network (--transport rmw): {listed}")

    def _unready(self, client: SupervisorClient) -> list[str]:
        """The nodes whose diagnostics do not yet say they are ready for a run (configured, and
        for the recorder every control topic matched): what the supervisor's arm checks."""
        from sim_core.run.liveness import CONFIGURED

        values = client.node_values
        unready = [
            node
            for node in self.nodes
            if node != names.SUPERVISOR
            and values.get(node, {}).get("lifecycle", "") not in CONFIGURED
        ]
        if names.RECORDER in self.nodes and values.get(names.RECORDER, {}).get(
            "unmatched_topics", "?"
        ):
            unready.append(names.RECORDER)
        return unready

    def _arm_and_start(self, client: SupervisorClient) -> None:
        deadline = time.monotonic() + self.options.graph_timeout_s
        try:  # the nodes' own reports first: an arm sent before would only be refused (and logged)
            client.spin_until(
                lambda: not self._unready(client), READY_WAIT_S, "the nodes to be ready"
            )
        except RunError as error:
            if isinstance(error, NodeDied):
                raise
        while True:  # arming waits for every node to report itself configured
            ok, message = client.call(topics.SUPERVISOR_ARM)
            if ok:
                break
            if time.monotonic() > deadline:
                raise RunError(f"the supervisor did not arm: {message}")
            end = time.monotonic() + 0.25
            client.spin_until(lambda end=end: time.monotonic() > end, 1.0, "arming")
        ok, message = client.call(topics.SUPERVISOR_START)
        if not ok:
            raise RunError(f"the supervisor refused to start: {message}")
        client.spin_until(lambda: client.state in (names.RUNNING, *names.ENDED), 30.0, "running")
        if client.state != names.RUNNING:
            raise RunError(f"the run did not start: {client.state} ({client.reason})")

    def stop_on_interrupt(self) -> None:
        """Ctrl-C (or SIGTERM) while running: the stop of the end of a run (``/supervisor/stop``,
        the platform back to neutral), waited for as at the end, so the supervisor ends ``done``
        and the bag holds the whole stop. Before the run runs (or on a second signal, or if the
        stop is refused) nothing is done here: :meth:`shutdown` brakes with the e-stop."""
        client = self.client
        if client is None or client.state not in (names.RUNNING, names.STOPPING):
            return
        self.interrupt_stopping = True
        if client.state == names.RUNNING:
            ok, message = client.call(topics.SUPERVISOR_STOP)
            if not ok and client.state == names.RUNNING:
                raise RunError(f"stop refused: {message}")
        self._await_end(client)

    def run(self) -> None:
        client = self.client
        assert client is not None, "run() before start()"
        ended = names.ENDED
        if self.options.clock == ClockMode.REALTIME:
            end = time.monotonic() + self.duration_s
            client.spin_until(
                lambda: time.monotonic() >= end or client.state in ended,
                self.duration_s + 5.0,
                "the end of the run",
            )
        else:
            client.spin_until(
                lambda: client.lockstep_finished or client.state in ended,
                max(120.0, self.duration_s * 200.0),
                "the lockstep clock to finish",
            )
        if client.state == names.RUNNING:
            ok, message = client.call(topics.SUPERVISOR_STOP)
            if not ok and client.state == names.RUNNING:
                raise RunError(f"stop refused: {message}")
        self._await_end(client)

    def _await_end(self, client: SupervisorClient) -> None:
        """Wait (bounded) for the end of a stop, its reason, the platform's final report and the
        model's final figures (each wait on its own: one that times out skips no other)."""
        ended = names.ENDED
        client.spin_until(
            lambda: client.state in ended, self.options.stop_timeout_s, "the run to stop"
        )
        self.ended_wall = time.monotonic()
        values = client.node_values  # updated in place as diagnostics come
        waits: list[tuple[Callable[[], bool], str]] = [
            # the reason comes on /diagnostics, shortly after the state
            (lambda: client.reason_state == client.state, "the final status"),
        ]
        if client.state == names.DONE and names.PLATFORM in self.nodes:
            # the platform's final tick counts come with its deactivation, after done
            waits.append(
                (
                    lambda: values.get(names.PLATFORM, {}).get("lifecycle") == "inactive",
                    "its report",
                )
            )
        if names.MODEL in self.nodes:  # the model's figures (the summary's fidelity) at the stop
            waits.append((lambda: FIDELITY_KEY in values.get(names.MODEL, {}), "its figures"))
        for condition, what in waits:
            try:
                client.spin_until(condition, 2.0, what)
            except RunError:
                pass
        if self.console is not None:  # before the nodes stop: the page shows the end
            console_phase.relayed(self)

    def shutdown(self) -> None:
        """Stop every node (recorder last), release the domain, move the logs into the bag."""
        if self.client is not None:
            if self.died is not None:
                self.client.await_fault(self.options.node_death_fault_timeout_s)
            if self.client.state in (names.RUNNING, names.STOPPING):
                self.client.emergency_stop(self.say)
        others = [p for p in self.processes if p.name != names.RECORDER]
        recorders = [p for p in self.processes if p.name == names.RECORDER]
        for process in self.processes:
            process.stop_signal_sent = time.monotonic()
        self.exit_codes.update(stop_nodes(list(reversed(others))))
        self.exit_codes.update(stop_nodes(recorders, timeout_s=20.0))
        if self.died is not None:
            self.exit_codes[self.died.name] = self.died.returncode or 0
        if self.client is not None:
            self.client.close()
        if self.lease is not None:
            self.lease.release()
        if self.bag.is_dir():
            logs = self.bag / "logs"
            logs.mkdir(exist_ok=True)
            for path in self.work_dir.iterdir():
                path.replace(logs / path.name)
            self.work_dir.rmdir()
