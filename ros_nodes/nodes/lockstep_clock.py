"""Lockstep clock node: deterministic simulated time on ``/clock``.

It publishes ``t_{k+1} = (k + 1) T`` only once every stage has answered ``t_k``
(:class:`sim_core.ticks.step_gate.StepGate`), stops after ``loop.duration_s`` (or, with
``lockstep.run_until_done``, when the supervisor is done), reports ``configured`` once every stage
topic has a matched publisher, and ERROR naming the missing stage after
``lockstep.step_timeout_s``. The rules and why: docs/design.md, "Lockstep clock".
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from msgs_py import convert, qos, topics
from ros_nodes import base, names
from ros_nodes.tunables import Tunables
from sim_core.run.timebase import S_PER_NS, s_to_ns
from sim_core.ticks.step_gate import StepGate

_STAGES = (
    (topics.PLATFORM_MEASURED, "motion platform"),
    (topics.BALANCE_WRENCH, "load source"),
    (topics.MODEL_TARGET, "model or profile player"),
    (topics.PLATFORM_SETPOINT, "setpoint publisher"),
)


class LockstepClock(Node):
    """Advances /clock one loop period per completed data flow."""

    def __init__(self, *, node_name: str = names.LOCKSTEP, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self.tunables = Tunables(self)
        self._k = -1
        self._resend_timer = None
        self._steady = base.steady_clock()
        self._config = base.declare_run_config(self.tunables, ("loop", "lockstep"))
        self._apply(self.tunables.sections)
        self._clock_pub = self.create_publisher(
            Clock, topics.relative(topics.CLOCK_TOPIC), qos.to_rclpy(qos.CLOCK)
        )
        self._clock_msg = Clock()
        self._finished = False
        self._stalled = False
        self._last_progress_ns = self._steady.now().nanoseconds
        self._last_resend_ns = self._last_progress_ns
        self._gate = StepGate([topic for topic, _ in _STAGES])
        control = qos.to_rclpy(qos.CONTROL)
        self.create_subscription(
            String,
            topics.relative(topics.SUPERVISOR_STATE),
            self._on_state,
            qos.to_rclpy(qos.LATCHED),
        )
        self._stage_subscriptions = {
            topic: self.create_subscription(
                WrenchStamped if topic == topics.BALANCE_WRENCH else JointTrajectory,
                topics.relative(topic),
                lambda msg, topic=topic: self._on_stage(topic, msg),
                control,
            )
            for topic, _ in _STAGES
        }
        self._match_timer = self.create_timer(0.05, self._check_matched, clock=self._steady)
        self.tunables.watch(busy=self._busy, check=self._check_config, apply=self._retune)
        self.diagnostics = base.Diagnostics(self, names.LOCKSTEP)
        self.diagnostics.update(
            convert.DiagnosticLevel.OK,
            "waiting for the stages' publishers",
            {"lifecycle": "unconfigured", "step": 0, "n_steps": self.n_steps, "finished": False},
        )

    def _check_matched(self) -> None:
        """Report ``configured`` (the supervisor arms only then) once every stage topic has a
        matched publisher: a stage's first sample, sent before the match, never reaches this node
        (volatile), and the clock would wait for step 0 until its stall timeout."""
        unmatched = [
            t for t, sub in self._stage_subscriptions.items() if not sub.get_publisher_count()
        ]
        if unmatched:
            return
        self.destroy_timer(self._match_timer)
        self.diagnostics.update(
            convert.DiagnosticLevel.OK, "waiting for running", {"lifecycle": "configured"}, now=True
        )

    # --- parameters ----------------------------------------------------------------------------

    def _busy(self) -> str:
        if self._k >= 0 and not self._finished:
            return f"the clock is running (step {self._k})"
        return ""

    def _check_config(self, sections: Mapping[str, Any]) -> None:
        base.with_sections(self._config, sections)

    def _apply(self, sections: Mapping[str, Any]) -> None:
        """Period, step count and the stall watchdog's timing from the tunables."""
        self._config = config = base.with_sections(self._config, sections)
        self.period_ns = s_to_ns(config.loop.period_s)
        duration_ns = s_to_ns(config.loop.duration_s)
        self.n_steps = 0 if config.lockstep.run_until_done else round(duration_ns / self.period_ns)
        self.step_timeout_s = config.lockstep.step_timeout_s
        self.resend_period_s = config.lockstep.resend_period_s
        if self._resend_timer is not None:
            self.destroy_timer(self._resend_timer)
        self._resend_timer = self.create_timer(
            config.lockstep.resend_period_s / 2, self._watchdog, clock=self._steady
        )

    def _retune(self, sections: Mapping[str, Any]) -> None:
        self._apply(sections)
        self.diagnostics.set_values({"n_steps": self.n_steps})

    @property
    def time_ns(self) -> int:
        return self._k * self.period_ns

    def _publish_clock(self) -> None:
        convert.clock_to_msg(self.time_ns, out=self._clock_msg)
        self._clock_pub.publish(self._clock_msg)
        self._last_resend_ns = self._steady.now().nanoseconds

    def _advance(self) -> None:
        self._k += 1
        self._gate.begin(self.time_ns)
        self._last_progress_ns = self._steady.now().nanoseconds
        self._publish_clock()
        if self._k % 1000 == 0:
            self.diagnostics.set_values({"step": self._k})

    def _finish(self, why: str) -> None:
        self._finished = True
        self.diagnostics.update(
            convert.DiagnosticLevel.OK,
            f"finished: {why}",
            {"step": self._k, "finished": True, "time_s": self.time_ns * S_PER_NS},
            now=True,
        )
        self.get_logger().info(f"lockstep finished at step {self._k}: {why}")

    def _on_state(self, msg: String) -> None:
        if msg.data == names.RUNNING and self._k < 0:
            self.diagnostics.update(convert.DiagnosticLevel.OK, "running", {"step": 0})
            self._advance()
        elif msg.data in (names.DONE, names.ESTOPPED) and self._k >= 0 and not self._finished:
            self._finish("supervisor done")

    def _on_stage(self, topic: str, msg: object) -> None:
        completed = self._gate.record(topic, convert.header_stamp_ns(msg))
        if not completed or self._finished or self._k < 0:
            return
        if self._stalled:
            self._stalled = False
            self.diagnostics.update(convert.DiagnosticLevel.OK, "running", {"step": self._k})
        if self.n_steps and self._k + 1 >= self.n_steps:
            self._finish(f"{self.n_steps} steps")
            return
        self._advance()

    def _watchdog(self) -> None:
        if self._k < 0 or self._finished:
            return
        now = self._steady.now().nanoseconds
        waited_s = (now - self._last_progress_ns) * S_PER_NS
        if waited_s >= self.step_timeout_s and not self._stalled:
            self._stalled = True
            waiting = set(self._gate.missing())
            missing = ", ".join(f"{topic} ({who})" for topic, who in _STAGES if topic in waiting)
            seen = ", ".join(
                f"{topic}={self._gate.last_stamp_ns[topic] * S_PER_NS:.6f}s" for topic, _ in _STAGES
            )
            message = (
                f"lockstep stalled at step {self._k} (t = {self.time_ns * S_PER_NS:.6f} s) for "
                f"{waited_s:.1f} s: waiting for {missing or 'nothing'}; last stamps: {seen}"
            )
            self.get_logger().error(message)
            self.diagnostics.update(convert.DiagnosticLevel.ERROR, message, now=True)
        if (now - self._last_resend_ns) * S_PER_NS >= self.resend_period_s:
            self._publish_clock()


def main(args: list[str] | None = None) -> int:
    return base.main(LockstepClock, args)


if __name__ == "__main__":
    raise SystemExit(main())
