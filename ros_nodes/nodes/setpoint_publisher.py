"""Setpoint publisher node: the envelope guard of :mod:`sim_core.run.guard` on ROS.

On each target (``/model/target`` or the profile player's, stamp ``t_k``) it steps the setpoint
stage (:class:`sim_core.hybrid.setpoint_stage.SetpointStage`, built by
:class:`sim_core.hybrid.builder.LoopBuilder`: the envelope guard, then the run config's command
stage of ``compensation``) under the supervisor's command (in lockstep, the verdict of tick
``k``: :class:`sim_core.ticks.tick_order.TickOrder`), and publishes the command on
``/platform/setpoint`` stamped ``t_k``. In realtime it brakes on stale targets and steps the
stop on its own timer. The rules: docs/design.md, "Setpoint publisher".
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from msgs_py import convert, qos, topics, wire
from ros_nodes import base, names, wire_io
from ros_nodes.tunables import Tunables
from sim_core.hybrid.builder import LoopBuilder
from sim_core.hybrid.setpoint_stage import SetpointStage
from sim_core.loop.setpoints import COMMANDS, SetpointCommand, SetpointConfig
from sim_core.run.modes import ClockMode
from sim_core.run.timebase import S_PER_NS
from sim_core.run.watchdog import StaleWatchdog
from sim_core.ticks.tick_order import TickOrder

_SECTIONS = ("platform", "loop", "faults", "compensation", "guard")


class SetpointPublisher(Node):
    """Target in, guarded jerk-limited platform setpoint out."""

    def __init__(self, *, node_name: str = names.SETPOINT, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self.tunables = Tunables(self)
        self.clock_mode = base.declare_node_options(self.tunables).clock_mode
        self._lockstep = self.clock_mode == ClockMode.LOCKSTEP
        self._config = base.declare_run_config(self.tunables, _SECTIONS)
        self.tunables.declare("setpoint", SetpointConfig())
        self._steady = base.steady_clock()
        self._stale_timer = None
        self._origin_ns: int | None = None  # t_0: the first target's stamp after track
        self._build(self.tunables.sections)
        self._target = np.zeros((3, 2))
        self._order = TickOrder()  # lockstep: targets waiting for their verdicts
        self._verdict, self._setpoint_cdr = "", b""
        self._last_stamp_ns = -1
        self._self_timer = None
        control = qos.to_rclpy(qos.control_qos(self.clock_mode))
        self._publisher = self.create_publisher(
            JointTrajectory, topics.relative(topics.PLATFORM_SETPOINT), control
        )
        self.create_subscription(
            JointTrajectory,
            topics.relative(topics.MODEL_TARGET),
            self._on_target,
            control,
            raw=True,
        )
        if self._lockstep:
            self.create_subscription(
                convert.DiagnosticArray,
                topics.relative(topics.SUPERVISOR_VERDICT),
                self._on_verdict,
                control,
            )
        else:
            latched = qos.to_rclpy(qos.qos_for(topics.SETPOINT_COMMAND))
            self.create_subscription(
                String, topics.relative(topics.SETPOINT_COMMAND), self._on_command, latched
            )
        self._run = base.RunStateWatch(self)
        self.diagnostics = base.Diagnostics(self, names.SETPOINT)
        self.tunables.watch(busy=self._run.busy, check=self._check_config, apply=self._build)
        self._report("configured")

    # --- parameters ----------------------------------------------------------------------------

    def _make_stage(self, sections: Mapping[str, Any]) -> SetpointStage:
        """The stage of ``sections`` (ConfigError: a stopping time the envelope cannot keep)."""
        config = base.with_sections(self._config, sections)
        return LoopBuilder(config).setpoints(sections["setpoint"])

    def _check_config(self, sections: Mapping[str, Any]) -> None:
        self._make_stage(sections)

    def _build(self, sections: Mapping[str, Any]) -> None:
        """The setpoint stage and the stale-target timer."""
        self._stage = stage = self._make_stage(sections)
        self._guard = stage.guard
        self._config = config = base.with_sections(self._config, sections)
        self.period_s = config.loop.period_s
        self._stale = StaleWatchdog(topics.MODEL_TARGET, config.guard.target_timeout_s)
        if self._stale_timer is not None:
            self.destroy_timer(self._stale_timer)
            self._stale_timer = None
        if not self._lockstep:
            period = min(0.02, config.guard.target_timeout_s / 4)
            self._stale_timer = self.create_timer(period, self._check_stale, clock=self._steady)

    def _report(self, message: str, level: convert.DiagnosticLevel | None = None) -> None:
        guard = self._guard
        values: dict[str, object] = {"lifecycle": "configured", "mode": guard.mode.value}
        values.update(guard.report().values())
        values.update(updates=guard.updates, bad_targets=self._stage.bad_targets)
        values.update({f"status_{k.lower()}": v for k, v in guard.status_counts.items()})
        if level is None:
            level = convert.DiagnosticLevel.ERROR if guard.fault else convert.DiagnosticLevel.OK
        self.diagnostics.update(level, message, values, now=True)

    def _apply(self, command: str) -> None:
        self._stage.command(command)
        if command == SetpointCommand.TRACK:
            self._origin_ns = None  # a run (re)starts: its time from its first target
            self._stale.disarm()  # armed again by the first target
        self.get_logger().info(f"command: {command}")
        self._report(self._guard.fault or f"mode {self._guard.mode.value}")

    def _on_command(self, msg: String) -> None:
        if msg.data not in COMMANDS:
            self.get_logger().error(f"unknown command {msg.data!r}; expected one of {COMMANDS}")
            return
        self._apply(msg.data)

    # --- stale targets (realtime) --------------------------------------------------------------

    def _check_stale(self) -> None:
        trip = self._stale.check(self._steady.now().nanoseconds)
        if trip is None or self._self_timer is not None:
            return
        if self._guard.mode is SetpointCommand.TRACK and self._guard.trip(
            f"target stale: {trip.message}"
        ):
            self.get_logger().error(f"{self._guard.fault}: braking")
            self._report(f"{self._guard.fault}: braking")
        if not self._guard.settled:
            self.get_logger().warning("no targets: stepping the stop on the node's own timer")
            self._self_timer = self.create_timer(self.period_s, self._self_step, clock=self._steady)
        else:
            self._stale.arm(self._steady.now().nanoseconds)  # at rest: nothing to do yet

    def _self_step(self) -> None:
        self._step(max(base.now_ns(self), 0), None)
        if self._guard.settled and self._self_timer is not None:
            self.destroy_timer(self._self_timer)
            self._self_timer = None
            self._stale.arm(self._steady.now().nanoseconds)
            self._report(self._guard.fault or "stopped without targets", self.diagnostics.level)

    # --- inputs and the step -------------------------------------------------------------------

    def _on_verdict(self, msg: convert.DiagnosticArray) -> None:
        stamp_ns, command, _ = convert.verdict_from_msg(msg)
        self._order.verdict(stamp_ns, command)
        self._advance()

    def _on_target(self, data: bytes) -> None:
        if not self._lockstep:
            now = self._steady.now().nanoseconds
            if not self._stale.armed and self._guard.command_name == SetpointCommand.TRACK:
                if not self._guard.fault:
                    self._stale.arm(now)
            self._stale.feed(now)
            if self._self_timer is not None:
                return  # a stop without targets is being stepped on the node's own timer
        stamp_ns, problem = wire_io.motion_from_cdr(data, self._target)
        if stamp_ns is None:  # no usable stamp: answer on the node's clock
            stamp_ns = max(base.now_ns(self), 0)
        elif self._lockstep and stamp_ns <= self._last_stamp_ns:
            if stamp_ns == self._last_stamp_ns:  # a repeated target: the same answer again
                self._publisher.publish(self._setpoint_cdr)
            return
        if not self._lockstep:
            self._step(stamp_ns, self._target, problem)
            return
        self._order.target(stamp_ns, self._target, problem)
        self._advance()

    def _advance(self) -> None:
        """Lockstep: step every target whose tick's verdict is in, in stamp order."""
        for stamp_ns, target, problem, command in self._order.ready():
            if command != self._verdict:
                self._verdict = command
                self._apply(command)
            self._step(stamp_ns, target, problem)

    def _step(self, stamp_ns: int, target: np.ndarray | None, problem: str = "") -> None:
        if self._origin_ns is None:
            self._origin_ns = stamp_ns
        t_s = (stamp_ns - self._origin_ns) * S_PER_NS  # run time
        command, _ = self._stage.step(t_s, (target, problem))
        self._last_stamp_ns = max(self._last_stamp_ns, stamp_ns)
        self._setpoint_cdr = wire.MOTION.encode(command, stamp_ns)
        self._publisher.publish(self._setpoint_cdr)
        guard = self._guard
        if self._stage.tripped_now:
            self.get_logger().error(f"{guard.fault}: braking")
            self._report(f"{guard.fault}: braking")
        elif guard.changed and guard.mode is not SetpointCommand.TRACK:
            self._report(guard.fault or f"mode {guard.mode.value}", self.diagnostics.level)
        elif guard.changed or guard.updates % 500 == 0:
            values = {**guard.report().values(), "updates": guard.updates}
            self.diagnostics.set_values(values)


def main(args: list[str] | None = None) -> int:
    return base.main(SetpointPublisher, args)


if __name__ == "__main__":
    raise SystemExit(main())
