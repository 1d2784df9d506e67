"""Motion platform node (managed): :class:`sim_core.run.platform_stage.PlatformStage` on ROS.

Subscribes ``/platform/setpoint``, publishes ``/platform/joint_states`` and ``/platform/measured``
with the same stamp, once per tick: on a steady timer at the loop period on a fixed grid
(:class:`sim_core.run.timebase.TickGrid`, realtime), or when ``/clock`` and the setpoint allow
(:class:`sim_core.ticks.platform_ticks.PlatformTicks`, lockstep): each tick steps the stage and
publishes the state. Its parameters are the run
config's ``platform``, ``loop``, ``hold``, ``tracking`` and ``overrun`` sections, settable while
the node is not active; each fault is an ERROR on /diagnostics. The rules: docs/design.md,
"Motion platform".
"""

from __future__ import annotations

import dataclasses

import numpy as np
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from msgs_py import convert, qos, topics, wire
from ros_nodes import base, names, wire_io
from ros_nodes.tunables import Tunables
from sim_core.errors import HybridTunnelError
from sim_core.hybrid.builder import LoopBuilder
from sim_core.run.modes import ClockMode
from sim_core.run.platform_stage import PlatformStage
from sim_core.run.timebase import TickGrid, s_to_ns
from sim_core.run.watchdog import OverrunWatchdog
from sim_core.run_config import RunConfig
from sim_core.ticks.platform_ticks import PlatformTicks

_SECTIONS = ("platform", "loop", "hold", "tracking", "overrun")


class MotionPlatform(LifecycleNode):
    """The simulated heave-pitch platform."""

    def __init__(self, *, node_name: str = names.PLATFORM, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self.tunables = Tunables(self)
        self.clock_mode = base.declare_node_options(self.tunables).clock_mode
        self._endpoints: list[object] = []
        self._stage: PlatformStage | None = None
        self._overrun: OverrunWatchdog | None = None
        self._ticks = PlatformTicks(1)  # its period: from the config, at configure
        self._timer, self._active = None, False
        self._incoming, self._motion = np.zeros((3, 2)), np.zeros((3, 2))
        self._bad_setpoints = 0
        self._measured_cdr = b""
        self._steady = base.steady_clock()
        self._grid: TickGrid | None = None  # realtime: the ticks' grid from the first tick
        self.diagnostics = base.Diagnostics(self, names.PLATFORM)
        self._report("unconfigured")

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._build(base.declare_run_config(self.tunables, _SECTIONS))
        except HybridTunnelError as exc:
            return base.configure_failed(self, "configure", exc)
        control = qos.to_rclpy(qos.control_qos(self.clock_mode))
        self._state_pubs = {
            topics.PLATFORM_MEASURED: self.create_publisher(
                JointTrajectory, topics.relative(topics.PLATFORM_MEASURED), control
            ),
            topics.PLATFORM_JOINT_STATES: self.create_publisher(
                convert.JointState, topics.relative(topics.PLATFORM_JOINT_STATES), control
            ),
        }
        self._measured_pub = self._state_pubs[topics.PLATFORM_MEASURED]
        self._joint_state_pub = self._state_pubs[topics.PLATFORM_JOINT_STATES]
        self._endpoints = [
            *self._state_pubs.values(),
            self.create_subscription(
                JointTrajectory,
                topics.relative(topics.PLATFORM_SETPOINT),
                self._on_setpoint,
                control,
                raw=True,
            ),
        ]
        if self.clock_mode == ClockMode.LOCKSTEP:
            clock_qos = qos.to_rclpy(qos.CLOCK)
            self._endpoints.append(
                self.create_subscription(
                    Clock, topics.relative(topics.CLOCK_TOPIC), self._on_clock, clock_qos
                )
            )
        base.watch_run_config(
            self.tunables,
            lambda: self._config,
            self._build,
            busy=self._busy,
            check=lambda config: self._build(config, dry_run=True),
        )
        self._report("inactive")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        self._report("unconfigured")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._active:
            self.on_deactivate(state)
        self._release()
        self._report("finalized")
        return TransitionCallbackReturn.SUCCESS

    def _release(self) -> None:
        """Undo :meth:`on_configure`: its publishers and subscriptions, the stage."""
        base.release_endpoints(self, self._endpoints)
        self._endpoints = []
        self._stage = self._overrun = None
        self._ticks.clear()

    def _busy(self) -> str:
        return "the platform is active (a run is on); deactivate it first" if self._active else ""

    def _build(self, config: RunConfig, *, dry_run: bool = False) -> None:
        """The stage (command hold, servo axes, following error) and the overrun watchdog of
        ``config`` (``dry_run``: only validate)."""
        build = LoopBuilder(config)
        period_s = build.period_s
        stage = build.platform(subject=topics.PLATFORM_SETPOINT)
        overrun = config.overrun.watchdog(period_s)
        if dry_run:
            return
        self._config, self._stage, self._overrun = config, stage, overrun
        self.period_s, self._ticks.period_ns = period_s, s_to_ns(period_s)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        assert self._stage is not None and self._overrun is not None
        self._active = True
        self._grid = None
        self._ticks.begin()
        self._stage.restart()
        self._overrun.restart()
        if self.clock_mode == ClockMode.REALTIME:
            self._timer = self.create_timer(self.period_s, self._on_timer, clock=self._steady)
        self._report("active")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        self._report("inactive")
        return TransitionCallbackReturn.SUCCESS

    def _values(self) -> dict[str, object]:
        """Counts, and the loop timing (realtime): ticks skipped, late, and answered late."""
        overrun, stage = self._overrun, self._stage
        return {
            "ticks": self._ticks.k,
            **(stage.counts if stage else {}),
            "bad_setpoints": self._bad_setpoints,
            "caught_up_ticks": self._grid.caught_up if self._grid else 0,
            "late_ticks": overrun.late_cycles if overrun else 0,
            "late_setpoints": stage.hold.late_setpoints if stage else 0,
        }

    def _report(self, lifecycle: str) -> None:
        fault = self._stage.fault if self._stage else ""
        level = convert.DiagnosticLevel.ERROR if fault else convert.DiagnosticLevel.OK
        holding = self._stage.hold.holding if self._stage else False
        values = {"lifecycle": lifecycle, **self._values(), "holding": holding, "fault": fault}
        self.diagnostics.update(level, fault or lifecycle, values, now=True)

    def _on_setpoint(self, data: bytes) -> None:
        stamp_ns, problem = wire_io.motion_from_cdr(data, self._incoming)
        if stamp_ns is None or problem:
            self._bad_setpoints += 1
            self.get_logger().warning(f"setpoint refused: {problem}", throttle_duration_sec=1.0)
            self._latch(f"setpoint refused: {problem} (last command kept)")
            return
        self._stage.hold.setpoint(self._incoming)
        self._ticks.setpoint(stamp_ns)
        if self.clock_mode == ClockMode.LOCKSTEP:
            self._lockstep_tick()

    # --- the ticks: what drives them, and one tick ------------------------------------------

    def _latch(self, fault: str) -> None:
        assert self._stage is not None
        if self._stage.latch(fault):
            self.get_logger().error(fault)
            self._report("active" if self._active else "inactive")

    def _on_clock(self, msg: Clock) -> None:
        if self._ticks.clock(convert.clock_from_msg(msg), self._steady.now().nanoseconds):
            self._measured_pub.publish(self._measured_cdr)  # our first state was lost: again
        self._lockstep_tick()

    def _on_timer(self) -> None:
        steady_ns = self._steady.now().nanoseconds
        assert self._overrun is not None
        trip = self._overrun.tick(steady_ns)
        if trip is not None:  # told in run time: the steady time since the first tick
            trip = dataclasses.replace(trip, stamp_ns=self._ticks.run_ns(steady_ns))
            self._latch(f"{trip.watchdog}: {trip.message}")
        if self._grid is None:
            self._grid = TickGrid(self._ticks.period_ns, base.now_ns(self), steady_ns)
            self._tick(self._grid.stamp_ns(0))
            return
        for k in self._grid.due(steady_ns):
            self._tick(self._grid.stamp_ns(k))

    def _lockstep_tick(self) -> None:
        """Tick 0 waits until every reader of the state topics is matched to its writer (the
        next /clock, re-sent while it waits, tries again); the others as the ticks allow."""
        stamp_ns = self._ticks.due() if self._active else None
        if stamp_ns is not None and (self._ticks.k or base.readers_matched(self, self._state_pubs)):
            self._tick(stamp_ns)

    def _tick(self, stamp_ns: int) -> None:
        assert self._stage is not None
        motion, ticks = self._motion, self._ticks
        first = ticks.k == 0
        steady_ns = self._steady.now().nanoseconds if first or ticks.origin_ns is None else 0
        run_time_s, age = ticks.start(stamp_ns, steady_ns)
        if first:
            motion[:] = 0.0
        else:
            fault = self._stage.fault
            motion[:] = self._stage.step(run_time_s, age)[0]
            if self._stage.fault != fault:
                self.get_logger().error(self._stage.fault)
                self._report("active")
        self._measured_cdr = wire.MOTION.encode(motion, stamp_ns)
        self._joint_state_pub.publish(wire.JOINT_STATE.encode(motion[0], motion[1], stamp_ns))
        self._measured_pub.publish(self._measured_cdr)
        ticks.done(stamp_ns, self._steady.now().nanoseconds if first else 0)
        if ticks.k % 500 == 0:
            self.diagnostics.set_values(self._values())


def main(args: list[str] | None = None) -> int:
    return base.main(MotionPlatform, args)


if __name__ == "__main__":
    raise SystemExit(main())
