"""Bag player node: feeds a recorded run's inputs to a live model node, step by step.

For each recorded step that has both a measured platform state and a balance wrench it publishes
``/platform/measured`` and ``/balance/wrench`` as recorded, stamped as recorded: in lockstep
(``pace: lockstep``, ``/clock`` first, the next step once the model's target of this one is in)
or one step per recorded period (``pace: rate``). At the end it reports ``finished`` and the
largest difference of the received targets to the recorded ones on diagnostics. The rules:
docs/design.md, "Bag player".
"""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from msgs_py import convert, qos, topics
from msgs_py.bag.arrays import BagArrays, read_bag_arrays
from ros_nodes import base
from ros_nodes.tunables import Tunables
from sim_core.config.node_options import BagPlayerOptions
from sim_core.errors import ConfigError, DataError
from sim_core.run.timebase import S_PER_NS
from sim_core.studies.replay import motions_at, worst_difference

NODE_NAME = "bag_player"
_FIXED = "fixed at start-up: the bag is read and played once"


class BagPlayer(Node):
    """Publishes a bag's recorded model inputs; collects the live model's targets."""

    def __init__(
        self, *, node_name: str = NODE_NAME, arrays: BagArrays | None = None, **kwargs: Any
    ) -> None:
        super().__init__(node_name, **kwargs)
        self.tunables = Tunables(self)
        options = self.tunables.declare("", BagPlayerOptions(), read_only=_FIXED)
        bag_path = options.bag_path
        self.pace = options.pace
        self.step_timeout_s = options.step_timeout_s
        self.start_timeout_s = options.start_timeout_s
        self.wait_for_model = options.wait_for_model
        if arrays is None:
            if not bag_path:
                raise ConfigError("parameter bag_path: expected a bag directory, got none")
            arrays = read_bag_arrays(bag_path)
        self.stamps_ns, inputs = arrays.aligned((topics.PLATFORM_MEASURED, topics.BALANCE_WRENCH))
        if self.stamps_ns.size == 0:
            raise DataError(f"bag {arrays.path}: no step with both a measured state and a wrench")
        self.measured = inputs[topics.PLATFORM_MEASURED]
        self.wrench = inputs[topics.BALANCE_WRENCH]
        self.recorded_targets: np.ndarray | None = None
        if topics.MODEL_TARGET in arrays.topics:
            self.recorded_targets = arrays.topics[topics.MODEL_TARGET].at_stamps(self.stamps_ns)
        self.n_steps = int(self.stamps_ns.size)
        self.received: dict[int, np.ndarray] = {}
        self.k = -1
        self.finished = False
        self.stalled = False
        self._steady = base.steady_clock()
        self._created_ns = self._steady.now().nanoseconds
        self._sent_ns = self._created_ns
        control = qos.to_rclpy(qos.CONTROL)
        self._clock_pub = self.create_publisher(
            Clock, topics.relative(topics.CLOCK_TOPIC), qos.to_rclpy(qos.CLOCK)
        )
        self._measured_pub = self.create_publisher(
            JointTrajectory, topics.relative(topics.PLATFORM_MEASURED), control
        )
        self._wrench_pub = self.create_publisher(
            WrenchStamped, topics.relative(topics.BALANCE_WRENCH), control
        )
        self.create_subscription(
            JointTrajectory, topics.relative(topics.MODEL_TARGET), self._on_target, control
        )
        self._clock_msg = Clock()
        self._measured_msg = JointTrajectory()
        self._wrench_msg = WrenchStamped()
        self._target = np.zeros((3, 2))
        self.diagnostics = base.Diagnostics(self, NODE_NAME)
        self.diagnostics.update(
            convert.DiagnosticLevel.OK,
            "waiting for the model",
            {"bag": str(arrays.path), "n_steps": self.n_steps, "step": 0, "finished": False},
        )
        if self.pace == "rate" and self.n_steps > 1:
            period_s = float(np.median(np.diff(self.stamps_ns))) * S_PER_NS
        else:
            period_s = 0.01
        self._timer = self.create_timer(period_s, self._tick, clock=self._steady)

    # --- playback --------------------------------------------------------------------------

    def ready(self) -> bool:
        """Every input has a subscriber and /model/target a publisher (or no wait asked)."""
        if not self.wait_for_model:
            return True
        return (
            self._measured_pub.get_subscription_count() > 0
            and self._wrench_pub.get_subscription_count() > 0
            and self.count_publishers(topics.relative(topics.MODEL_TARGET)) > 0
        )

    def _publish_step(self, k: int) -> None:
        stamp_ns = int(self.stamps_ns[k])
        if self.pace == "lockstep":
            convert.clock_to_msg(stamp_ns, out=self._clock_msg)
            self._clock_pub.publish(self._clock_msg)
        motion = self.measured[k]
        convert.joint_trajectory_to_msg(
            motion[0], motion[1], motion[2], stamp_ns, out=self._measured_msg
        )
        self._measured_pub.publish(self._measured_msg)
        convert.wrench_to_msg(self.wrench[k], stamp_ns, out=self._wrench_msg)
        self._wrench_pub.publish(self._wrench_msg)
        self._sent_ns = self._steady.now().nanoseconds

    def _advance(self) -> None:
        self.k += 1
        if self.k >= self.n_steps:
            self._finish()
            return
        self._publish_step(self.k)
        if self.k % 500 == 0:
            self.diagnostics.set_values({"step": self.k})

    def _tick(self) -> None:
        if self.finished or self.stalled:
            return
        now = self._steady.now().nanoseconds
        if self.k < 0:
            if self.ready():
                self.get_logger().info(f"playing {self.n_steps} steps ({self.pace})")
                self.diagnostics.update(convert.DiagnosticLevel.OK, "playing", {"step": 0})
                self._advance()
            elif (now - self._created_ns) * S_PER_NS > self.start_timeout_s:
                self._stall(f"the model's topics were not matched within {self.start_timeout_s} s")
            return
        if self.pace == "rate":
            self._advance()
            return
        if (now - self._sent_ns) * S_PER_NS > self.step_timeout_s:
            self._stall(
                f"no target for step {self.k} (t = {self._run_time_s(self.k):.6f} s) within "
                f"{self.step_timeout_s} s"
            )

    def _stall(self, why: str) -> None:
        self.stalled = True
        self.get_logger().error(f"bag player stalled: {why}")
        self.diagnostics.update(convert.DiagnosticLevel.ERROR, f"stalled: {why}", now=True)

    def _run_time_s(self, k: int) -> float:
        """Run time of step ``k``: seconds since the bag's first step, as the nodes log it."""
        return int(self.stamps_ns[k] - self.stamps_ns[0]) * 1e-9

    def _on_target(self, msg: JointTrajectory) -> None:
        stamp_ns = convert.header_stamp_ns(msg)
        try:
            target = convert.joint_trajectory_from_msg(msg, out=self._target)
        except DataError as error:
            self.get_logger().error(f"target refused: {error}", throttle_duration_sec=1.0)
            target = np.full((3, 2), np.nan)
        self.received.setdefault(stamp_ns, target.copy())
        if (
            self.pace == "lockstep"
            and 0 <= self.k < self.n_steps
            and stamp_ns == int(self.stamps_ns[self.k])
        ):
            self._advance()

    # --- results ---------------------------------------------------------------------------

    def received_targets(self) -> np.ndarray:
        """``(n, 3, 2)`` received targets at the played stamps (NaN where none arrived)."""
        return motions_at(self.received, self.stamps_ns)

    def _finish(self) -> None:
        self.finished = True
        values: dict[str, object] = {"finished": True, "step": self.n_steps}
        message = f"finished: {self.n_steps} steps, {len(self.received)} targets"
        if self.recorded_targets is not None:
            worst = worst_difference("target", self.received_targets(), self.recorded_targets)
            values["max_abs_target_difference"] = worst.max_abs
            values["max_rel_target_difference"] = worst.max_rel
            values["worst_signal"] = worst.name
            message += f"; largest difference {worst.name} {worst.max_rel:.3g} of its peak"
        self.get_logger().info(message)
        self.diagnostics.update(convert.DiagnosticLevel.OK, message, values, now=True)


def main(args: list[str] | None = None) -> int:
    return base.main(BagPlayer, args)


if __name__ == "__main__":
    raise SystemExit(main())
