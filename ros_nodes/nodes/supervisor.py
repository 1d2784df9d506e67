"""Supervisor node: the run state machine of :mod:`sim_core.run.supervisor` on ROS.

States go out latched on ``/supervisor/state``; the services ``/supervisor/arm``, ``start``,
``stop`` and ``estop`` drive the machine (:mod:`ros_nodes.supervisor_services`), which steps on
every balance wrench; its commands go out latched to the setpoint publisher and, in lockstep, as
the verdict of each tick. The liveness watchdogs (:class:`sim_core.run.liveness.RunLiveness`) and
ERROR diagnostics of a required node fault the run. The rules: docs/design.md, "Supervisor".
"""

from __future__ import annotations

import numpy as np
from std_msgs.msg import String
from std_srvs.srv import Trigger

from msgs_py import convert, qos, topics
from ros_nodes import base, names, wire_io
from ros_nodes.activation import ManagedNodes
from ros_nodes.supervisor_services import RunServices
from ros_nodes.tunables import Tunables
from sim_core.config.node_options import SupervisorOptions
from sim_core.run.faults import FaultInjector
from sim_core.run.guard import SetpointReport
from sim_core.run.liveness import RunLiveness
from sim_core.run.modes import ClockMode
from sim_core.run.supervisor import RunState, RunSupervisor, TickInput
from sim_core.run.timebase import S_PER_NS
from sim_core.run_config import RunConfig

_PICKS_THE_RUN = "fixed at start-up: the run's mode and nodes; restart the supervisor to change it"
_BUSY = (RunState.ARMED, RunState.RUNNING, RunState.STOPPING)


class Supervisor(RunServices):
    """Run state machine with start/stop/estop services and watchdogs."""

    def __init__(self, *, node_name: str = names.SUPERVISOR, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self.tunables = Tunables(self)
        self._declare_run()
        self._steady = base.steady_clock()
        self._inp = TickInput(wrench=np.zeros(6))
        self._origin_ns: int | None = None
        self._last_stamp_ns, self._verdict = -1, None
        self._managed = ManagedNodes(self, self.required)
        self._live = RunLiveness(
            self.required, self._run.supervisor, self._wrench_timeout_s(), recorder=names.RECORDER
        )
        self._graph_timer = None
        self.machine = RunSupervisor(
            on_state=self._on_state,
            on_command=lambda command: self._command_pub.publish(String(data=command)),
        )
        self._apply_config(self._run)
        self._create_interfaces()
        base.watch_run_config(self.tunables, lambda: self._run, self._apply_config, busy=self._busy)
        self._on_state(RunState.IDLE, "")

    def _declare_run(self) -> None:
        """The fixed options (clock, mode, required nodes) and the run config's sections."""
        self.clock_mode = base.declare_node_options(self.tunables).clock_mode
        options = self.tunables.declare("", SupervisorOptions(), read_only=_PICKS_THE_RUN)
        self.mode = options.mode
        self.required = list(options.required_nodes) or [
            n for n in names.required_nodes(self.mode, self.clock_mode) if n != names.SUPERVISOR
        ]
        self._lockstep = self.clock_mode == ClockMode.LOCKSTEP
        self._detail = f"{self.mode} run, {self.clock_mode} clock"
        self._run = base.declare_run_config(self.tunables, ("loop", "faults", "supervisor"))

    # --- parameters ----------------------------------------------------------------------------

    def _apply_config(self, run: RunConfig) -> None:
        """The machine's rules and the liveness watchdogs of ``run`` (start-up, and a set)."""
        self._run = run
        self.config = config = run.supervisor
        self.machine.config = config
        self.machine.faults = FaultInjector(run.faults, run.loop.period_s)
        self._live.retune(config, self._wrench_timeout_s())
        if self._graph_timer is not None:
            self.destroy_timer(self._graph_timer)
        self._graph_timer = self.create_timer(
            config.graph_check_period_s, self._graph_watchdog, clock=self._steady
        )

    def _wrench_timeout_s(self) -> float:
        return self._run.supervisor.wrench_timeout(self._lockstep, self._run.loop.period_s)

    def _busy(self) -> str:
        if self.machine.state in _BUSY or self._managed.pending:
            state = "activating" if self._managed.pending else self.machine.state
            return f"a run is {state}; set it between runs"
        return ""

    def _create_interfaces(self) -> None:
        self._state_pub = self.create_publisher(
            String, topics.relative(topics.SUPERVISOR_STATE), qos.to_rclpy(qos.LATCHED)
        )
        command_qos = qos.to_rclpy(qos.qos_for(topics.SETPOINT_COMMAND))
        self._command_pub = self.create_publisher(
            String, topics.relative(topics.SETPOINT_COMMAND), command_qos
        )
        control = qos.to_rclpy(qos.control_qos(self.clock_mode))
        if self._lockstep:
            self._verdict_pub = self.create_publisher(
                convert.DiagnosticArray, topics.relative(topics.SUPERVISOR_VERDICT), control
            )
        self.diagnostics = base.Diagnostics(self, names.SUPERVISOR)
        diagnostics_qos = qos.to_rclpy(qos.DIAGNOSTICS)
        self.create_subscription(
            convert.DiagnosticArray,
            topics.relative(topics.DIAGNOSTICS),
            self._on_diagnostics,
            diagnostics_qos,
        )
        self.create_subscription(
            convert.WrenchStamped,
            topics.relative(topics.BALANCE_WRENCH),
            self._on_wrench,
            control,
            raw=True,
        )
        for service, handler in (
            (topics.SUPERVISOR_ARM, self._on_arm),
            (topics.SUPERVISOR_START, self._on_start),
            (topics.SUPERVISOR_STOP, self._on_stop),
            (topics.SUPERVISOR_ESTOP, self._on_estop),
        ):
            self.create_service(Trigger, topics.relative(service), handler)
        self.create_timer(0.05, self._watchdog, clock=self._steady)

    def _on_state(self, state: RunState, reason: str) -> None:
        self._state_pub.publish(String(data=str(state)))
        fault = state == RunState.FAULT
        level = convert.DiagnosticLevel.ERROR if fault else convert.DiagnosticLevel.OK
        text = f"{state}: {reason}" if reason else str(state)
        values = {"lifecycle": "configured", "state": state, "mode": self.mode, "reason": reason}
        self.diagnostics.update(level, text, values, now=True)
        self._live.on_state(state, reason, self._steady.now().nanoseconds)
        if fault:  # rclpy refuses one call site logging at two severities
            self.get_logger().error(f"state {text}")  # first: the log has it whatever follows
            self._managed.cancel()
        else:
            self.get_logger().info(f"state {text}")
        history = self.machine.history
        ended = state in (RunState.DONE, RunState.ESTOPPED)
        if ended and len(history) > 1 and history[-2][0] == RunState.STOPPING:
            self._managed.deactivate()

    def _on_wrench(self, data: bytes) -> None:
        inp = self._inp
        assert inp.wrench is not None
        stamp_ns, inp.wrench_problem = wire_io.wrench_from_cdr(data, inp.wrench)
        seen_ns = stamp_ns if stamp_ns is not None else base.now_ns(self)
        self._live.wrench.feed(seen_ns)
        lockstep = self._lockstep and stamp_ns is not None
        if lockstep and seen_ns <= self._last_stamp_ns:  # a re-sent tick: its verdict again
            if seen_ns == self._last_stamp_ns:
                self._verdict_pub.publish(self._verdict)
            return
        if self._origin_ns is None and self.machine.active:
            self._origin_ns = seen_ns
        command, _ = self.machine.step((seen_ns - (self._origin_ns or 0)) * S_PER_NS, inp)
        if lockstep:
            self._last_stamp_ns = seen_ns
            self._verdict = convert.verdict_to_msg(seen_ns, command, self.machine.state)
            self._verdict_pub.publish(self._verdict)

    def _on_diagnostics(self, msg: convert.DiagnosticArray) -> None:
        machine = self.machine
        for status in msg.status:
            record = convert.diagnostic_from_msg(status)
            node = record.name
            if node == names.SUPERVISOR:
                continue
            self._live.nodes.seen(node, record.values, self._steady.now().nanoseconds)
            if node == names.LOCKSTEP and record.values.get("finished") == "True":
                machine.clock_finished()
            error = record.level == convert.DiagnosticLevel.ERROR and node in self.required
            if error and (machine.active or self._managed.pending):
                machine.fault(f"{node}: {record.message}")
            if node == names.SETPOINT:
                machine.observe(SetpointReport.from_values(record.values))

    def _watchdog(self) -> None:
        machine, pending = self.machine, self._managed.pending
        if not machine.active and not pending:
            return
        wrench = machine.active and not machine.clock_done and not pending
        wrench_now_ns = base.now_ns(self) if wrench and names.LOAD_SOURCE in self.required else None
        reason = self._live.check(self._steady.now().nanoseconds, wrench_now_ns)
        if reason:
            machine.fault(reason)

    def _graph_watchdog(self) -> None:
        if self.machine.active or self._managed.pending:
            present = base.nodes_in_namespace(self)
            reason = self._live.nodes.missing(present)
            if reason:
                self.machine.fault(reason)


def main(args: list[str] | None = None) -> int:
    return base.main(Supervisor, args)


if __name__ == "__main__":
    raise SystemExit(main())
