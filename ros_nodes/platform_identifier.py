"""Platform identification over ROS: drive the platform node (or the real driver that replaces it)
with the identification excitation on its setpoint topic and record what it measures, and for
specimen identification the balance wrench of every measured tick too (``record_wrench``).

Every measured state stamped ``t_k`` is answered with the excitation's sample ``k`` stamped
``t_k`` on ``/platform/setpoint``, as the setpoint publisher does in a run; in lockstep the
identifier is also the clock. A managed platform is activated before and deactivated after.
Numerics stay in :mod:`sim_core.studies.identify`. The rules: docs/design.md, "Platform
identifier".
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from msgs_py import convert, qos, topics, wire
from ros_nodes import names, wire_io
from ros_nodes.base import make_executor
from ros_nodes.launcher import RunError
from ros_nodes.lifecycle_client import LifecycleClient
from sim_core.studies.identify import Record
from sim_core.studies.multisine import Excitation

_RESEND_S = 0.1
"""Lockstep: wall time after which a waiting step's /clock is published again."""


class PlatformIdentifier:
    """An in-process rclpy client (own context) that records one identification run."""

    def __init__(
        self,
        excitation: Excitation,
        clock_mode: str,
        *,
        domain_id: int | None = None,
        platform_node: str = names.PLATFORM,
        stall_timeout_s: float = 10.0,
        record_wrench: bool = False,
    ) -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from trajectory_msgs.msg import JointTrajectory

        self.excitation = excitation
        self.clock_mode = clock_mode
        self.platform_node = platform_node
        self.stall_timeout_s = stall_timeout_s
        self.period_ns = round(excitation.period_s * 1e9)
        n = excitation.n_ticks
        self.measured = np.full((n + 1, 3, 2), np.nan)
        self.stamps_ns = np.full(n + 1, -1, dtype=np.int64)
        self.record_wrench = record_wrench
        self.wrench = np.full((n + 1, 6), np.nan)
        """The balance wrench of each measured tick (``record_wrench``; filled at the end of
        :meth:`record`), NaN where none came."""
        self._wrenches: dict[int, np.ndarray] = {}  # by stamp: one may come before its state
        self._wrench_in = np.zeros(6)
        self._incoming = np.zeros((3, 2))
        self._first_ns: int | None = None
        self._next_step_ns: int | None = None  # lockstep: a step measured, its clock not sent
        self._clock_ns = 0  # lockstep: the last clock sent
        self._last_k = -1
        self.problem = ""
        self._context = Context()
        if domain_id is None:
            domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0"))
        rclpy.init(
            context=self._context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self.node = rclpy.create_node("platform_identifier", context=self._context)
        self._executor = make_executor(self._context)
        self._executor.add_node(self.node)
        control = qos.to_rclpy(qos.control_qos(clock_mode))
        self._setpoint_pub = self.node.create_publisher(
            JointTrajectory, topics.relative(topics.PLATFORM_SETPOINT), control
        )
        self._clock_pub = self.node.create_publisher(
            Clock, topics.relative(topics.CLOCK_TOPIC), qos.to_rclpy(qos.CLOCK)
        )
        self._clock_msg = Clock()
        self.node.create_subscription(
            JointTrajectory,
            topics.relative(topics.PLATFORM_MEASURED),
            self._on_measured,
            control,
            raw=True,
        )
        if record_wrench:
            from geometry_msgs.msg import WrenchStamped

            self.node.create_subscription(
                WrenchStamped,
                topics.relative(topics.BALANCE_WRENCH),
                self._on_wrench,
                control,
                raw=True,
            )

    # --- the run -----------------------------------------------------------------------------

    def record(self, connect_timeout_s: float = 30.0) -> Record:
        """Connect, activate the platform if managed, drive it, deactivate; the record."""
        self._wait_connected(connect_timeout_s)
        targets = [self.platform_node] + ([names.LOAD_SOURCE] if self.record_wrench else [])
        managed = []
        try:
            for target in reversed(targets):  # the balance listening before the platform moves
                client = LifecycleClient(self.node, target, self._spin_until)
                if client.transition("activate", connect_timeout_s):
                    managed.append(client)
            self._drive()
            if self.record_wrench:
                self._collect_wrenches()
        finally:
            for client in managed:
                client.transition("deactivate", 5.0)
        return Record(
            self.excitation.command.copy(),
            self.measured,
            self.stamps_ns,
            self.excitation.period_s,
        )

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._context.try_shutdown()

    def _wait_connected(self, timeout_s: float) -> None:
        def connected() -> bool:
            return (
                self.node.count_subscribers(topics.relative(topics.PLATFORM_SETPOINT)) > 0
                and self.node.count_publishers(topics.relative(topics.PLATFORM_MEASURED)) > 0
            )

        if not self._spin_until(connected, timeout_s):
            raise RunError(
                f"no platform on ROS domain {self._context.get_domain_id()}: nothing subscribes "
                f"{topics.PLATFORM_SETPOINT} and publishes {topics.PLATFORM_MEASURED} within "
                f"{timeout_s:g} s"
            )
        balance = topics.relative(topics.BALANCE_WRENCH)
        if self.record_wrench and not self._spin_until(
            lambda: self.node.count_publishers(balance) > 0, timeout_s
        ):
            raise RunError(
                f"no balance on ROS domain {self._context.get_domain_id()}: nothing publishes "
                f"{topics.BALANCE_WRENCH} within {timeout_s:g} s"
            )

    def _collect_wrenches(self, timeout_s: float = 10.0) -> None:
        """Wait (bounded) for the wrench of the last measured tick, then file every wrench under
        the tick of its stamp; a realtime record may still miss some (best effort), which the
        record's check names."""
        last = int(self.stamps_ns[np.nonzero(self.stamps_ns >= 0)[0][-1]])
        self._spin_until(lambda: last in self._wrenches, timeout_s)
        for k, stamp_ns in enumerate(self.stamps_ns):
            wrench = self._wrenches.get(int(stamp_ns))
            if wrench is not None:
                self.wrench[k] = wrench

    def _drive(self) -> None:
        n = self.excitation.n_ticks
        last_progress = time.monotonic()
        last_send = 0.0
        progress = -2
        while self._last_k < n:
            if self.problem:
                raise RunError(self.problem)
            if self._last_k != progress:
                progress = self._last_k
                last_progress = time.monotonic()
            now = time.monotonic()
            if now - last_progress > self.stall_timeout_s:
                raise RunError(
                    f"the platform stopped answering at tick {progress + 1} of {n + 1} "
                    f"(no {topics.PLATFORM_MEASURED} for {self.stall_timeout_s:g} s)"
                )
            if self.clock_mode == "lockstep" and now - last_send > _RESEND_S:
                self._publish_clock(self._clock_ns)  # the step asked for, again
                last_send = now
            self._executor.spin_once(timeout_sec=0.02)

    # --- callbacks ---------------------------------------------------------------------------

    def _on_measured(self, data: bytes) -> None:
        stamp_ns, problem = wire_io.motion_from_cdr(data, self._incoming)
        if stamp_ns is None:
            self.problem = f"{topics.PLATFORM_MEASURED}: malformed message ({problem})"
            return
        if self._first_ns is None:
            self._first_ns = stamp_ns
        k = round((stamp_ns - self._first_ns) / self.period_ns)
        n = self.excitation.n_ticks
        if k > n:  # past the end (realtime: the last state was missed)
            self._last_k = n
            return
        if k <= self._last_k:
            return  # a repeated (re-sent) or late state
        self.measured[k] = self._incoming
        self.stamps_ns[k] = stamp_ns
        self._last_k = k
        if k < n:
            self._setpoint_pub.publish(wire.MOTION.encode(self.excitation.command[k], stamp_ns))
            if self.clock_mode == "lockstep":
                self._next_step_ns = stamp_ns
                self._advance()

    def _on_wrench(self, data: bytes) -> None:
        stamp_ns, problem = wire_io.wrench_from_cdr(data, self._wrench_in)
        if stamp_ns is None or problem:
            self.problem = f"{topics.BALANCE_WRENCH}: malformed message ({problem})"
            return
        self._wrenches[stamp_ns] = self._wrench_in.copy()
        if self.clock_mode == "lockstep":
            self._advance()

    def _advance(self) -> None:
        """Lockstep: the next step once this one is complete, its state measured and, with
        ``record_wrench``, its wrench in (the clock waits for the balance as a run's does)."""
        done = self._next_step_ns
        if done is None or (self.record_wrench and done not in self._wrenches):
            return
        self._next_step_ns = None
        self._clock_ns = done + self.period_ns
        self._publish_clock(self._clock_ns)

    def _publish_clock(self, stamp_ns: int) -> None:
        self._clock_pub.publish(convert.clock_to_msg(stamp_ns, self._clock_msg))

    def _spin_until(self, done: Any, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                return False
            self._executor.spin_once(timeout_sec=0.05)
        return True
