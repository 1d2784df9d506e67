"""What every node of the runtime shares: run config from parameters, clock mode, diagnostics,
and the ``main()`` wrapper (init / spin / destroy / shutdown).

Clock modes (DESIGN.md section 3): ``realtime`` (the platform ticks on a wall timer at the loop
rate, everything else is data-driven) and ``lockstep`` (every node runs with ``use_sim_time`` on
the ``/clock`` of :mod:`ros_nodes.nodes.lockstep_clock` and is purely data-driven). Nodes stamp
their outputs with the stamp of the input they answer, so a step's messages all carry ``t_k``.
"""

from __future__ import annotations

import ctypes
import dataclasses
import faulthandler
import gc
import inspect
import os
import signal
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from std_msgs.msg import String

from msgs_py import convert, qos, topics
from ros_nodes import names
from ros_nodes.executor import LeanExecutor
from ros_nodes.teardown import participant_teardown
from ros_nodes.tunables import Tunables
from sim_core.config.node_options import NodeOptions
from sim_core.errors import ConfigError, HybridTunnelError
from sim_core.run.timebase import NS_PER_S
from sim_core.run_config import RunConfig, load_run_config

DIAGNOSTICS_PERIOD_S = 0.5
EXECUTOR_ENV = "HYBRID_TUNNEL_EXECUTOR"
"""Environment variable choosing the executor of :func:`main`: ``lean`` (default,
:class:`LeanExecutor`) or ``rclpy`` (rclpy's own ``SingleThreadedExecutor``, for comparison)."""
CLOCK_REMAP = "/clock:=clock"
"""The remap every node adds after its own arguments (:func:`main`): sim time from its rig's
clock."""
STOP_POLL_S = 0.05
"""Longest wait of a node's executor between two looks at a stop signal (:class:`StopSignals`)."""


def steady_clock() -> Clock:
    """A monotonic clock for watchdog and diagnostics timers (independent of sim time)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def now_ns(node: Node) -> int:
    """The node's time in ns (sim time in lockstep, system time in realtime).

    Reads the clock handle directly: ``Clock.now()`` builds and validates a ``Time`` object,
    a noticeable cost in callbacks that run a thousand times a second.
    """
    handle = node.get_clock().handle
    with handle:
        return int(handle.get_now().nanoseconds)


FIXED_AT_START = (
    "fixed at start-up (it shapes the process: clock, subscriptions, executor, scheduling); "
    "restart the node with -p NAME:=VALUE"
)
"""Why the node options are read-only (shown by ``ros2 param describe``)."""


def declare_node_options(tunables: Tunables) -> NodeOptions:
    """The options every node has (``clock_mode``, ``config_file``, ...), read-only."""
    options: NodeOptions = tunables.declare("", NodeOptions(), read_only=FIXED_AT_START)
    return options


def declare_run_config(tunables: Tunables, sections: Sequence[str]) -> RunConfig:
    """Load the run config of parameter ``config_file`` and expose ``sections`` as parameters.

    ``config_file`` empty means the shipped default run. Each named section of
    :class:`~sim_core.run_config.RunConfig` (``platform``, ``supervisor``, ...) is
    declared field by field (:func:`ros_nodes.params.declare_config`) with the file's values as
    defaults, and read back, so parameters override the file. Sections declared before (a
    managed node configured again) keep their parameters' current values.
    """
    options = declare_node_options(tunables)
    config = load_run_config(options.config_file or None)
    for section in sections:
        tunables.declare(section, getattr(config, section))
    return with_sections(config, tunables.sections)


def with_sections(config: RunConfig, sections: Mapping[str, Any]) -> RunConfig:
    """``config`` with the run-config sections among ``sections`` put in (validated again)."""
    fields = {field.name for field in dataclasses.fields(config)}
    changes = {key: value for key, value in sections.items() if key in fields}
    return dataclasses.replace(config, **changes) if changes else config


def watch_run_config(
    tunables: Tunables,
    current: Callable[[], RunConfig],
    apply: Callable[[RunConfig], None],
    *,
    busy: Callable[[], str],
    check: Callable[[RunConfig], None] | None = None,
) -> None:
    """Watch a node's run-config parameters (:meth:`Tunables.watch`): a set is put into the
    run config ``current()`` (validated as a config file is), then given to ``check`` (raising
    ConfigError refuses it), and the accepted run config is handed to ``apply``."""

    def checked(sections: Mapping[str, Any]) -> None:
        config = with_sections(current(), sections)
        if check is not None:
            check(config)

    def accepted(sections: Mapping[str, Any]) -> None:
        apply(with_sections(current(), sections))

    tunables.watch(busy=busy, check=checked, apply=accepted)


class Diagnostics:
    """One ``DiagnosticStatus`` per node on ``/diagnostics``: periodic (steady timer) and at once
    when the level or message changes (at most every ``min_interval_s``)."""

    def __init__(
        self,
        node: Node,
        name: str,
        *,
        period_s: float = DIAGNOSTICS_PERIOD_S,
        min_interval_s: float = 0.02,
    ) -> None:
        self._node = node
        self._name = name
        self._publisher = node.create_publisher(
            convert.DiagnosticArray,
            topics.relative(topics.DIAGNOSTICS),
            qos.to_rclpy(qos.DIAGNOSTICS),
        )
        self._clock = steady_clock()
        self._timer = node.create_timer(period_s, self.publish, clock=self._clock)
        self._min_interval_ns = int(min_interval_s * NS_PER_S)
        self._last_publish_ns = -(2**62)
        self._level = convert.DiagnosticLevel.OK
        self._message = "starting"
        self._values: dict[str, object] = {}
        self._pending = False

    @property
    def level(self) -> convert.DiagnosticLevel:
        return self._level

    def update(
        self,
        level: convert.DiagnosticLevel,
        message: str,
        values: Mapping[str, object] | None = None,
        *,
        now: bool = False,
    ) -> None:
        """Set the status; publish at once if it changed (throttled) or ``now``."""
        changed = level != self._level or message != self._message
        self._level = convert.DiagnosticLevel(level)
        self._message = message
        if values is not None:
            self._values.update(values)
        if changed or now:
            self._pending = True
            elapsed = self._clock.now().nanoseconds - self._last_publish_ns
            if now or elapsed >= self._min_interval_ns:
                self.publish()

    def set_values(self, values: Mapping[str, object]) -> None:
        """Update key/values without publishing (they go out with the next status)."""
        self._values.update(values)

    def publish(self) -> None:
        status = convert.diagnostic_status(
            self._level, self._name, self._message, self._values, hardware_id=self._name
        )
        stamp = max(now_ns(self._node), 0)
        self._publisher.publish(convert.diagnostic_array([status], stamp))
        self._last_publish_ns = self._clock.now().nanoseconds
        self._pending = False


def release_endpoints(node: Node, endpoints: Sequence[Any]) -> None:
    """Destroy ``node``'s publishers and subscriptions in ``endpoints`` (a managed node's
    cleanup: configure again creates them anew)."""
    for endpoint in endpoints:
        if isinstance(endpoint, Subscription):
            node.destroy_subscription(endpoint)
        else:
            node.destroy_publisher(endpoint)


def nodes_in_namespace(node: Node) -> set[str]:
    """The names of the nodes in ``node``'s namespace (a rig under ``/rig_a`` does not count
    ``/rig_b``'s supervisor as its own)."""
    own = node.get_namespace()
    return {name for name, namespace in node.get_node_names_and_namespaces() if namespace == own}


def readers_matched(node: Node, publishers: Mapping[str, Any]) -> bool:
    """Every reader of each topic -> publisher in ``publishers`` that ``node`` knows of is matched
    to that publisher. A reader can see a writer before the writer sees it; a sample sent in
    between is lost, so a first sample that must arrive waits for this."""
    return all(
        publisher.get_subscription_count() >= node.count_subscribers(topics.relative(topic))
        for topic, publisher in publishers.items()
    )


def configure_failed(node: Node, what: str, exc: BaseException) -> TransitionCallbackReturn:
    """Log why a lifecycle transition failed (rclpy would not) and return FAILURE; the error is
    kept on the node, so :func:`main` exits with its message and code at start-up."""
    node.get_logger().error(f"{what} failed: {exc}")
    node._transition_error = exc  # type: ignore[attr-defined]
    return TransitionCallbackReturn.FAILURE


class ConfigureError(HybridTunnelError):
    """A managed node could not be configured at start-up."""

    exit_code = 2


def make_executor(context: Any = None) -> Executor:
    """The executor a node process spins: :class:`~ros_nodes.executor.LeanExecutor`, or rclpy's
    ``SingleThreadedExecutor`` when :data:`EXECUTOR_ENV` is ``rclpy``."""
    choice = os.environ.get(EXECUTOR_ENV, "lean").strip().lower()
    if choice == "rclpy":
        return SingleThreadedExecutor(context=context)
    if choice not in ("", "lean"):
        raise ConfigError(f"{EXECUTOR_ENV} = {choice!r}: expected lean or rclpy")
    return LeanExecutor(context=context)


REALTIME_PRIORITY_PARAMETER = "realtime_priority"


def _node_options(node: Node) -> NodeOptions:
    tunables = getattr(node, "tunables", None)
    return declare_node_options(tunables if isinstance(tunables, Tunables) else Tunables(node))


def apply_realtime_priority(node: Node, priority: int) -> bool:
    """Put every thread of this process under ``SCHED_FIFO`` at ``priority`` (if > 0).

    ``sched_setscheduler`` acts on one thread, so each task of ``/proc/self/task`` is set: the
    executor's and the DDS transport and event threads that deliver its messages. Threads started
    later inherit the policy. Returns whether it was applied; refusal (no permission, not Linux)
    is a warning, not an error: the node then runs under normal scheduling, with more jitter.
    """
    if priority <= 0:
        return False
    try:
        tasks = [int(tid) for tid in os.listdir("/proc/self/task")]
        for tid in tasks:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        node.get_logger().warning(
            f"real-time scheduling unavailable ({exc}): running under normal scheduling, expect "
            f"more jitter and lost cycles; grant CAP_SYS_NICE or an rtprio limit, or set "
            f"{REALTIME_PRIORITY_PARAMETER} to 0 to silence this"
        )
        return False
    node.get_logger().info(f"real-time scheduling: SCHED_FIFO {priority} on {len(tasks)} threads")
    return True


def apply_normal_scheduling() -> None:
    """Every thread of this process back to ``SCHED_OTHER`` (best effort, never raises)."""
    try:
        for tid in os.listdir("/proc/self/task"):
            os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass


def settle_garbage_collector() -> None:
    """Move everything built at start-up out of the collector's reach (``gc.freeze``).

    A node allocates its message, kernel and parameter objects once; afterwards the cyclic
    collector would rescan those tens of thousands of objects on every full collection, a pause
    of milliseconds inside the loop. Frozen objects are never scanned (nor freed, which they are
    not meant to be); objects allocated per message are short-lived and stay collectable.
    """
    gc.collect()
    gc.freeze()


def configure_at_start(node: LifecycleNode) -> None:
    """Configure a managed node, raising the error its configure failed with (exit code)."""
    if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
        error = getattr(node, "_transition_error", None)
        if isinstance(error, HybridTunnelError):
            raise error
        raise ConfigureError("configure failed (see the log)")


ROS_OWN_PARAMETERS = ("use_sim_time", "start_type_description_service", "qos_overrides.")
"""Parameters rclpy declares itself (or on demand), never an unknown override."""


def addressed_overrides(node: Node, argv: Sequence[str]) -> list[str]:
    """The parameter names ``argv`` gives ``node`` by name: ``-p NAME:=VALUE`` and the sections
    of its ``--params-file`` files keyed by its own name (not ``/**``, which holds what a whole
    run shares and each node takes what it declares of)."""
    own = {node.get_name(), node.get_fully_qualified_name(), node.get_fully_qualified_name()[1:]}
    found: list[str] = []
    ros = False
    items = iter(argv)
    for item in items:
        if item == "--ros-args":
            ros = True
        elif item == "--":
            ros = False
        elif ros and item in ("-p", "--param"):
            found.append(next(items, "").split(":=", 1)[0])
        elif ros and item == "--params-file":
            found += _params_file_names(next(items, ""), own)
    return found


def _params_file_names(path: str, own: set[str]) -> list[str]:
    import yaml

    try:
        with open(path, encoding="utf-8") as stream:
            document = yaml.safe_load(stream) or {}
    except (OSError, yaml.YAMLError):
        return []  # rcl read it already, or failed with its own error
    names_found: list[str] = []
    for key, section in document.items() if isinstance(document, dict) else ():
        if str(key) not in own or not isinstance(section, dict):
            continue
        names_found += _flatten(section.get("ros__parameters") or {}, "")
    return names_found


def _flatten(values: Mapping[str, Any], prefix: str) -> list[str]:
    found: list[str] = []
    for key, value in values.items():
        name = f"{prefix}{key}"
        found += _flatten(value, name + ".") if isinstance(value, dict) else [name]
    return found


def check_overrides(node: Node, argv: Sequence[str]) -> None:
    """A parameter given to ``node`` by name that it does not declare (a misspelling) is a
    ``ConfigError`` naming it and the declared names closest to it: ROS would ignore it."""
    import difflib

    declared = set(node.list_parameters([], 0).names)
    unknown = [
        name
        for name in dict.fromkeys(addressed_overrides(node, argv))
        if name not in declared and not name.startswith(ROS_OWN_PARAMETERS)
    ]
    if unknown:
        hints = []
        for name in unknown:
            close = difflib.get_close_matches(name, sorted(declared), n=1, cutoff=0.6)
            hints.append(f"{name}" + (f" (did you mean {', '.join(close)}?)" if close else ""))
        raise ConfigError(
            f"no such parameter: {'; '.join(hints)}; `ros2 param list {node.get_name()}` lists "
            "the node's parameters"
        )


PR_SET_PDEATHSIG = 1


def die_with_launcher() -> bool:
    """A node the launcher started (:data:`ros_nodes.names.LAUNCHER_PID_ENV`, and still its
    child) gets SIGTERM when the launcher ends, however it ends (``prctl(PR_SET_PDEATHSIG)``):
    a launcher killed with SIGKILL leaves no node running, ticking a loop nobody watches (the
    recorder still finalises its bag on the SIGTERM). True if set."""
    launcher = os.environ.get(names.LAUNCHER_PID_ENV, "")
    if (
        not launcher.isdigit()
        or os.getppid() != int(launcher)
        or not sys.platform.startswith("linux")
    ):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) == 0


def _default_name(factory: Callable[[], Node]) -> str:
    """The node name ``factory`` gives by default (its ``node_name`` keyword), for errors raised
    before the node exists."""
    try:
        default = inspect.signature(factory).parameters["node_name"].default
    except (KeyError, TypeError, ValueError):
        default = inspect.Parameter.empty
    return default if isinstance(default, str) else getattr(factory, "__name__", "node")


class StopSignals:
    """SIGINT and SIGTERM as a request to stop, taken on the main thread between two waits.

    rclpy's own handlers are not installed (``SignalHandlerOptions.NO``, as the launcher's client
    does). They act on a thread of their own, racing the main thread's tear-down: that thread
    triggers every executor's signal guard condition through a list it reads without a lock (a
    guard condition the tear-down has just freed: SIGSEGV in ``rcl_trigger_guard_condition``, seen
    at the end of runs) and shuts the context down under the spinning executor. They also chain to
    Python's SIGINT handler, so a second SIGINT (a terminal's Ctrl-C and the launcher's stop both
    reach a node) raised ``KeyboardInterrupt`` inside the tear-down, and a second SIGTERM after
    rclpy restored the default handler killed the process there: the recorder's bag unfinalised.

    Here a signal only records itself (the first one; later ones change nothing): the spin looks at
    least every :data:`STOP_POLL_S` and returns, and the tear-down then runs to its end, in order,
    on the main thread.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: int | None = None

    def install(self) -> None:
        for signum in self.SIGNALS:
            signal.signal(signum, self._on_signal)

    def _on_signal(self, signum: int, frame: object) -> None:
        if self.received is None:
            self.received = signum

    def ignore_from_now(self) -> None:
        """Ignore the stop signals (the node is done): the interpreter's finalisation restores the
        default action of a signal a Python handler took, and a late signal then killed the
        process on its way out (its exit code the signal's, not the node's)."""
        for signum in self.SIGNALS:
            signal.signal(signum, signal.SIG_IGN)


def spin_until_stopped(executor: Executor, stop: StopSignals) -> None:
    """Spin ``executor`` until a stop signal arrives or its context is shut down."""
    while stop.received is None and executor.context.ok():
        executor.spin_once(timeout_sec=STOP_POLL_S)


@dataclasses.dataclass
class _Process:
    """What :func:`main` has built so far, for its tear-down to undo."""

    node: Node | None = None
    executor: Executor | None = None
    realtime: bool = False

    def start(self, factory: Callable[[], Node], argv: Sequence[str]) -> Executor:
        """Build the node (configured if managed), check the parameters ``argv`` gives it by
        name, build its executor and its scheduling."""
        self.node = node = factory()
        if isinstance(node, LifecycleNode):
            configure_at_start(node)
        check_overrides(node, argv)
        self.executor = executor = make_executor()
        options = _node_options(node)
        if isinstance(executor, LeanExecutor):
            executor.wake_interval_s = options.executor_wake_interval_s
        executor.add_node(node)
        self.realtime = apply_realtime_priority(node, options.realtime_priority)
        settle_garbage_collector()
        return executor

    def tear_down(self) -> None:
        """Undo :meth:`start` as far as it went, then shut rclpy down."""
        if self.realtime:  # tear down under normal scheduling, as everything else is torn down
            apply_normal_scheduling()
        if self.executor is not None:
            # Release the executor's wait set before the node's entities go: destroying them
            # under a live wait set is a use-after-free in rcl (seen as SIGSEGV at exit).
            try:
                self.executor.shutdown(timeout_sec=1.0)
            except (_rclpy.RCLError, RuntimeError):
                pass  # the context is already gone: nothing left to release
        if self.node is not None:
            close = getattr(self.node, "close", None)
            if close is not None:
                close()
        # The endpoints and the DDS participant go one process of the domain at a time: Fast DDS
        # 2.14 can spin forever destroying a participant while another one changes its endpoints
        # (ros_nodes.teardown).
        with participant_teardown():
            if self.node is not None:
                self.node.destroy_node()
            rclpy.try_shutdown()
        # Free the frozen start-up objects while the interpreter is whole: left to its shutdown,
        # nanobind (ruckig) reports the setpoint generator's objects as leaked instances.
        self.node = self.executor = None
        gc.unfreeze()
        gc.collect()


def main(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the node, (configure it if managed), spin, then destroy and shut down.

    SIGINT and SIGTERM end the spin (:class:`StopSignals`: a clean exit 0, however many arrive).
    A node may define ``close()`` (e.g. the recorder finalising its bag), called before the node is
    destroyed. A project error while building the node prints one line and exits with its exit
    code.
    """
    # SIGUSR1 writes every thread's stack to stderr (the node's log): the launcher sends it to a
    # node that has not exited in time, before SIGKILL, so a hang leaves its place behind.
    faulthandler.register(names.STACK_DUMP_SIGNAL, all_threads=True)
    faulthandler.enable(all_threads=True)  # a crash (SIGSEGV at exit, seen rarely) leaves its stack
    stop = StopSignals()
    stop.install()
    die_with_launcher()
    # rclpy's TimeSource reads the absolute /clock: the rig's own clock (``clock`` resolved in the
    # node's namespace, what the lockstep clock publishes) instead; a user's remap comes first
    argv = [*(list(args) if args is not None else sys.argv), "--ros-args", "-r", CLOCK_REMAP]
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    process = _Process()
    exit_code = 0
    try:
        spin_until_stopped(process.start(factory, argv), stop)
    except ExternalShutdownException:
        pass  # the context was shut down (not by a signal: those only stop the spin)
    except HybridTunnelError as exc:
        node = process.node
        name = node.get_name() if node is not None else _default_name(factory)
        print(f"{name}: error: {exc}", file=sys.stderr)
        exit_code = exc.exit_code
    finally:
        process.tear_down()
        stop.ignore_from_now()
    return exit_code


class RunStateWatch:
    """The supervisor's latched state (``/supervisor/state``) as a node off the supervisor sees
    it: while a run is armed, running or stopping, the node's tunables are not to be changed."""

    BUSY = (names.ARMED, names.RUNNING, names.STOPPING)

    def __init__(self, node: Node, on_state: Callable[[str], None] | None = None) -> None:
        self.state = ""
        self._on_state = on_state
        node.create_subscription(
            String,
            topics.relative(topics.SUPERVISOR_STATE),
            self._on_message,
            qos.to_rclpy(qos.LATCHED),
        )

    def _on_message(self, msg: String) -> None:
        self.state = msg.data
        if self._on_state is not None:
            self._on_state(msg.data)

    def busy(self) -> str:
        """Why the node's tunables cannot be set now (empty: they can)."""
        if self.state in self.BUSY:
            return f"a run is {self.state} (supervisor state); set it between runs"
        return ""
