"""The launcher's own rclpy node: the supervisor's services, its state and the diagnostics.

:class:`SupervisorClient` lives in its own :class:`rclpy.context.Context` (no signal handlers:
the launcher handles SIGINT and SIGTERM itself), calls ``/supervisor/arm``, ``start``, ``stop``
and ``estop``, and keeps the last supervisor state, its reason and every node's diagnostics
values. Every wait is bounded and runs a check between callbacks (a node death, an interrupt).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

from msgs_py import topics
from ros_nodes import names
from ros_nodes.launcher.errors import RunError
from ros_nodes.launcher.transport import PROFILE_ENV

TRANSPORT_VARIABLES = (PROFILE_ENV, "ROS_STATIC_PEERS")

SERVICES = (topics.SUPERVISOR_ARM, topics.SUPERVISOR_START, topics.SUPERVISOR_STOP)
"""The services the launcher holds clients of from the start. Its estop client exists only while
it estops (:meth:`SupervisorClient.emergency_stop`): the supervisor names an estop's caller from
the clients of the service in the graph, and a standing client would be a suspect every time."""
ESTOP_READY_TIMEOUT_S = 2.0


class SupervisorClient:
    """The supervisor as seen from the launcher (module doc); ``check`` runs on every spin."""

    def __init__(
        self,
        domain_id: int,
        check: Callable[[], None] = lambda: None,
        environment: dict[str, str] | None = None,
        *,
        namespace: str = "",
    ) -> None:
        """``environment``: the nodes' transport variables (the same Fast DDS profile and static
        peers as the nodes); absent ones are removed from this process's environment."""
        self.check = check
        self._environment = environment or {}
        self.state = ""
        self.reason = ""
        self.reason_state = ""
        """The state the last diagnostics ``reason`` belongs to."""
        self.lockstep_finished = False
        self.node_values: dict[str, dict[str, str]] = {}
        """The last diagnostics values of every node (e.g. the platform's loop timing)."""
        self._node: Any = None
        self._init_ros(domain_id, namespace)

    def _init_ros(self, domain_id: int, namespace: str) -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        for name in TRANSPORT_VARIABLES:
            if name in self._environment:
                os.environ[name] = self._environment[name]
            else:
                os.environ.pop(name, None)
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import String
        from std_srvs.srv import Trigger

        from msgs_py import convert, qos

        self._context = Context()
        rclpy.init(
            context=self._context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self._node = rclpy.create_node(
            names.LAUNCHER, namespace=namespace or None, context=self._context
        )
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._Trigger = Trigger
        self._clients = {
            service: self._node.create_client(Trigger, topics.relative(service))
            for service in SERVICES
        }

        def on_state(msg: String) -> None:
            self.state = msg.data

        def on_diagnostics(msg: Any) -> None:
            for status in msg.status:
                record = convert.diagnostic_from_msg(status)
                self.node_values.setdefault(record.name, {}).update(record.values)
                if record.name == names.SUPERVISOR:
                    self.reason = record.values.get("reason", "")
                    self.reason_state = record.values.get("state", "")
                elif record.name == names.LOCKSTEP and record.values.get("finished") == "True":
                    self.lockstep_finished = True

        self._node.create_subscription(
            String, topics.relative(topics.SUPERVISOR_STATE), on_state, qos.to_rclpy(qos.LATCHED)
        )
        self._node.create_subscription(
            convert.DiagnosticArray,
            topics.relative(topics.DIAGNOSTICS),
            on_diagnostics,
            qos.to_rclpy(qos.DIAGNOSTICS),
        )

    @property
    def is_open(self) -> bool:
        return self._node is not None

    def close(self) -> None:
        if self._node is not None:
            self._executor.shutdown(timeout_sec=1.0)
            self._node.destroy_node()
            self._context.try_shutdown()
            self._node = None

    def spin_until(self, done: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Spin until ``done()`` (bounded); :attr:`check` runs before every spin and may raise
        (a node death, an interrupt as ``KeyboardInterrupt``): between callbacks, never inside a
        pybind call."""
        deadline = time.monotonic() + timeout_s
        while not done():
            self.check()
            if time.monotonic() > deadline:
                raise RunError(f"timed out after {timeout_s:.0f} s waiting for {what}")
            self._executor.spin_once(timeout_sec=0.05)

    def call(self, service: str, timeout_s: float = 10.0) -> tuple[bool, str]:
        client = self._clients[service]
        self.spin_until(client.service_is_ready, timeout_s, f"service {service}")
        future = client.call_async(self._Trigger.Request())
        self.spin_until(future.done, timeout_s, f"the answer of {service}")
        result = future.result()
        return bool(result.success), str(result.message)

    def missing_nodes(self, required: tuple[str, ...]) -> list[str]:
        own = self._node.get_namespace()
        present = {n for n, ns in self._node.get_node_names_and_namespaces() if ns == own}
        return [node for node in required if node not in present]

    def emergency_stop(self, say: Callable[[str], None]) -> None:
        """Best effort, bounded, no checks: estop through the supervisor before the nodes go
        down."""
        if self._node is None:
            return
        try:
            client = self._node.create_client(
                self._Trigger, topics.relative(topics.SUPERVISOR_ESTOP)
            )
            end = time.monotonic() + ESTOP_READY_TIMEOUT_S
            while not client.service_is_ready() and time.monotonic() < end:
                self._executor.spin_once(timeout_sec=0.05)
            if client.service_is_ready():
                future = client.call_async(self._Trigger.Request())
                end = time.monotonic() + 2.0
                while not future.done() and time.monotonic() < end:
                    self._executor.spin_once(timeout_sec=0.05)
            self._node.destroy_client(client)
        except Exception as error:
            say(f"estop failed: {error}")

    def await_fault(self, timeout_s: float) -> None:
        """After a node died: give the supervisor's own watchdogs (stale data, heartbeat) a
        bounded time to detect it and fault with the reason, before the launcher's estop."""
        if self._node is None:
            return
        end = time.monotonic() + timeout_s

        def waiting() -> bool:  # for the fault, then for its reason (it follows on /diagnostics)
            if self.state in (names.RUNNING, names.STOPPING):
                return True
            return self.state == names.FAULT and self.reason_state != names.FAULT

        while waiting() and time.monotonic() < end:
            self._executor.spin_once(timeout_sec=0.05)
