"""The supervisor's services: arm, start, stop and e-stop answered from the run state machine.

A mixin of :class:`ros_nodes.nodes.supervisor.Supervisor`: each handler asks the machine
(:class:`sim_core.run.supervisor.RunSupervisor`) and the node watch (:mod:`sim_core.run.liveness`)
and answers std_srvs/Trigger with success and the reason in words.
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.node import Node
from std_srvs.srv import Trigger

from msgs_py import topics
from ros_nodes import base, names
from ros_nodes.activation import ManagedNodes
from sim_core.run.liveness import RunLiveness
from sim_core.run.supervisor import RunState, RunSupervisor, SupervisorConfig

_Response = Trigger.Response


class RunServices(Node):
    """Trigger handlers of the supervisor (module docstring)."""

    machine: RunSupervisor
    config: SupervisorConfig
    _detail: str
    _live: RunLiveness
    _managed: ManagedNodes
    _steady: Any

    def _answer(
        self, response: _Response, what: str, refusal: str, done: str, *, not_ready: bool = False
    ) -> _Response:
        """``not_ready``: the refusal is a node not ready yet, what a launcher's start-up retries
        meet: logged as information, not as a warning."""
        response.success = not refusal
        response.message = f"{what} refused: {refusal}" if refusal else done
        if refusal and not_ready:
            self.get_logger().info(f"{response.message} (not ready yet)")
        elif refusal:
            self.get_logger().warning(response.message)
        return response

    def _readiness(self) -> str:
        present = base.nodes_in_namespace(self)
        return self._live.nodes.readiness(present, self._steady.now().nanoseconds)

    def _on_arm(self, request: Trigger.Request, response: _Response) -> _Response:
        if self.machine.state == RunState.ARMED:
            return self._answer(response, "arm", "", "already armed")
        state = self.machine.state
        refusal = f"state is {state}" if state != RunState.IDLE else self._readiness()
        if not refusal:
            self.machine.arm(self._detail)
        not_ready = bool(refusal) and state == RunState.IDLE
        return self._answer(response, "arm", refusal, "armed", not_ready=not_ready)

    def _on_start(self, request: Trigger.Request, response: _Response) -> _Response:
        busy = "a start is already in progress" if self._managed.pending else ""
        refusal = busy or self.machine.start_refusal() or self._readiness()
        if refusal:
            return self._answer(response, "start", refusal, "")
        self.machine.arm(self._detail)
        lifecycle = self._live.nodes.lifecycle
        inactive = [n for n in names.LIFECYCLE_NODES if lifecycle(n) != "active"]
        now = self._steady.now().nanoseconds
        self._live.nodes.arm(now)
        self._managed.activate(inactive, now, self._on_activated, self.machine.fault)
        pending = self._managed.pending
        waiting = ": activating " + ", ".join(pending) if pending else ""
        self._live.activation.start(now)
        return self._answer(response, "start", "", f"starting{waiting}")

    def _on_activated(self) -> None:
        self._live.activation.clear()
        self._live.wrench.start(base.now_ns(self))
        self.machine.run(self._detail)

    def _on_stop(self, request: Trigger.Request, response: _Response) -> _Response:
        refusal = self.machine.stop()
        return self._answer(response, "stop", refusal, f"stopping: {self.config.stop_reaction}")

    def _on_estop(self, request: Trigger.Request, response: _Response) -> _Response:
        self._managed.cancel()
        response.success = True
        caller = estop_callers(self)
        response.message = self.machine.estop(caller)  # the brake is commanded here, at once
        if caller == UNNAMED:
            named = _wait_for_caller_name(self, NAME_WAIT_S)
            if named:  # before the stop can end (its report waits for this callback)
                self.machine.name_caller(UNNAMED, named)
                values = {"state": self.machine.state, "reason": self.machine.reason}
                self.diagnostics.update(
                    self.diagnostics.level,
                    f"{self.machine.state}: {self.machine.reason}",
                    values,
                    now=True,
                )
        self.get_logger().warning(response.message)
        return response


UNNAMED = "a caller not yet named in the graph"
NAME_WAIT_S = 0.5
"""How long an e-stop waits, after braking, for its caller's node name to reach the graph."""


def _wait_for_caller_name(node: Node, timeout_s: float) -> str:
    """The caller's name once the graph has it (rmw's threads fill the graph, not the
    executor), or "" after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        time.sleep(0.01)
        name = estop_callers(node)
        if name != UNNAMED:
            return name
    return ""


def estop_callers(node: Node) -> str:
    """Who holds a client of ``/supervisor/estop``, as the ROS graph tells (the request writers
    of the service's DDS topic); a caller outside the graph cannot be named."""
    service = node.resolve_service_name(topics.relative(topics.SUPERVISOR_ESTOP))
    request_topic = f"rq{service}Request"
    infos = node.get_publishers_info_by_topic(request_topic, no_mangle=True)
    # an endpoint whose node's name has not arrived yet (rmw's _NODE_NAME_UNKNOWN_ placeholder)
    named = [info for info in infos if "_UNKNOWN_" not in info.node_name + info.node_namespace]
    found = sorted({f"{info.node_namespace.rstrip('/')}/{info.node_name}" for info in named})
    if not found:
        return UNNAMED if infos else "a caller not in the graph"
    return found[0] if len(found) == 1 else "one of " + ", ".join(found)
