"""Setpoint publisher node: guarded ruckig setpoints inside the platform envelope.

On each target (``/model/target`` or the profile player's, stamp ``t_k``) it runs
:meth:`sim_core.setpoints.SetpointGenerator.update` and publishes the setpoint on
``/platform/setpoint`` stamped ``t_k``: one setpoint per target, always inside the envelope (a
malformed or non-finite target brakes, as the generator does for NaN). The supervisor commands
the mode on :data:`ros_nodes.names.SETPOINT_COMMAND` (latched std_msgs/String): ``track``,
``brake`` (jerk-limited stop, then hold) or ``return_to_neutral``. Diagnostics report the mode,
whether the platform command is at rest / at neutral (published at once when that changes) and
the count of each status.
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from msgs_py import convert, qos, topics
from ros_nodes import base, names, params
from sim_core.errors import HybridTunnelError
from sim_core.setpoints import SetpointConfig, SetpointGenerator, SetpointMode, SetpointStatus

_NAN2 = (math.nan, math.nan)
_SETPOINT_EXCLUDE = ("period_s", "heave_limits", "pitch_limits")


class SetpointPublisher(Node):
    """Target in, jerk-limited platform setpoint out."""

    def __init__(self, *, node_name: str = names.SETPOINT, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self.clock_mode = base.declare_clock_mode(self)
        config = base.declare_run_config(self, ("platform", "loop"))
        defaults = SetpointConfig.from_platform(config.platform)
        params.declare_config(self, "setpoint", defaults, exclude=_SETPOINT_EXCLUDE)
        setpoint_config = params.read_config(self, "setpoint", defaults, exclude=_SETPOINT_EXCLUDE)
        self._generator = SetpointGenerator(setpoint_config)
        self._target = np.zeros((3, 2))
        self._status_counts = {status.name: 0 for status in SetpointStatus}
        self._bad_targets = 0
        self._updates = 0
        self._at_rest = True
        self._at_neutral = True
        self._command = "track"
        self._setpoint_msg = JointTrajectory()
        control = qos.to_rclpy(qos.CONTROL)
        self._publisher = self.create_publisher(JointTrajectory, topics.PLATFORM_SETPOINT, control)
        self.create_subscription(JointTrajectory, topics.MODEL_TARGET, self._on_target, control)
        self.create_subscription(
            String,
            names.SETPOINT_COMMAND,
            self._on_command,
            qos.to_rclpy(names.SETPOINT_COMMAND_QOS),
        )
        self.diagnostics = base.Diagnostics(self, names.SETPOINT)
        self._report("configured", convert.DiagnosticLevel.OK)

    def _values(self) -> dict[str, object]:
        values: dict[str, object] = {
            "lifecycle": "configured",
            "mode": self._generator.mode.value,
            "command": self._command,
            "at_rest": self._at_rest,
            "at_neutral": self._at_neutral,
            "updates": self._updates,
            "bad_targets": self._bad_targets,
        }
        values.update({f"status_{k.lower()}": v for k, v in self._status_counts.items()})
        return values

    def _report(self, message: str, level: convert.DiagnosticLevel) -> None:
        self.diagnostics.update(level, message, self._values(), now=True)

    def _on_command(self, msg: String) -> None:
        command = msg.data
        if command not in names.SETPOINT_COMMANDS:
            self.get_logger().error(
                f"unknown command {command!r}; expected one of {names.SETPOINT_COMMANDS}"
            )
            return
        self._command = command
        if command == "track":
            self._generator.resume()
        elif command == "brake":
            self._generator.brake()
        else:
            self._generator.return_to_neutral()
        self.get_logger().info(f"command: {command}")
        self._report(f"mode {self._generator.mode.value}", self.diagnostics.level)

    def _on_target(self, msg: JointTrajectory) -> None:
        stamp_ns = convert.header_stamp_ns(msg)
        try:
            target = convert.joint_trajectory_from_msg(msg, out=self._target)
            setpoint, status = self._generator.update(target[0], target[1], target[2])
        except HybridTunnelError as exc:
            self._bad_targets += 1
            self.get_logger().error(f"target refused, braking: {exc}", throttle_duration_sec=1.0)
            setpoint, status = self._generator.update(_NAN2, _NAN2, _NAN2)
        convert.joint_trajectory_to_msg(
            setpoint.position,
            setpoint.velocity,
            setpoint.acceleration,
            stamp_ns,
            out=self._setpoint_msg,
        )
        self._publisher.publish(self._setpoint_msg)
        self._updates += 1
        self._status_counts[status.name] += 1
        at_rest = self._generator.at_rest
        at_neutral = self._generator.at_neutral
        if status == SetpointStatus.NONFINITE_INPUT:
            self._at_rest, self._at_neutral = at_rest, at_neutral
            self.diagnostics.update(  # throttled: a burst of NaN targets is one status
                convert.DiagnosticLevel.ERROR, "non-finite target: braking", self._values()
            )
        elif at_rest != self._at_rest or at_neutral != self._at_neutral:
            self._at_rest, self._at_neutral = at_rest, at_neutral
            if self._generator.mode is not SetpointMode.TRACKING:
                self._report(f"mode {self._generator.mode.value}", self.diagnostics.level)
            else:
                self.diagnostics.set_values(self._values())
        elif self._updates % 500 == 0:
            self.diagnostics.set_values(self._values())


def main(args: list[str] | None = None) -> int:
    return base.main(SetpointPublisher, args)


if __name__ == "__main__":
    raise SystemExit(main())
