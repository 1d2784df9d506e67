"""Profile player node (feedforward): plays a motion profile through ``/model/target``.

The profile file (parameter ``profile_file``, format of :mod:`sim_core.studies.profile`) is loaded
and checked against the platform envelope at start-up; a bad file stops the node with one message
naming the line and the bound (exit 3), no ``profile_file`` at all with exit 2, as any missing
required parameter. Setting ``profile_file`` between runs loads and checks the new file.

The player answers each measured platform state (``/platform/measured``, stamp ``t_k``) with
one target stamped ``t_k``: so it plays at the loop rate in both clocks, and deterministically in
lockstep. Profile time runs from the first measured state after ``start`` (automatic with
``autostart``); at the end it holds the last position at rest, or starts over with ``loop``.
With the run config's compensation on, each axis of the profile is played ahead by its assumed
platform delay plus one period (:meth:`sim_core.hybrid.builder.LoopBuilder.profile_lead_s`) and
the setpoint node inverts the assumed servo, so the played motion matches the profile in time
and amplitude. While stopped it holds the last position at rest. Services
``/profile_player/start`` and ``/profile_player/stop`` (std_srvs/Trigger).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from rclpy.node import Node
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from msgs_py import convert, qos, topics, wire
from ros_nodes import base, names, wire_io
from ros_nodes.tunables import Tunables
from sim_core.config.node_options import ProfilePlayerOptions
from sim_core.errors import ConfigError
from sim_core.hybrid.builder import LoopBuilder
from sim_core.run.timebase import S_PER_NS
from sim_core.studies.profile import Profile, load_profile


class ProfilePlayer(Node):
    """Feedforward target source."""

    def __init__(self, *, node_name: str = names.PROFILE_PLAYER, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self.tunables = Tunables(self)
        self.clock_mode = base.declare_node_options(self.tunables).clock_mode
        self.tunables.declare("", ProfilePlayerOptions())
        sections = ("platform", "loop", "compensation")
        self._config = base.declare_run_config(self.tunables, sections)
        self._build(self.tunables.sections, self._load(self.tunables.sections))
        self._playing = self.autostart
        self._origin_ns: int | None = None
        self._hold = np.zeros((3, 2))
        self._motion = np.zeros((3, 2))
        self._plays = 0
        self._finished = False
        self._measured = np.zeros((3, 2))
        control = qos.to_rclpy(qos.control_qos(self.clock_mode))
        self._publisher = self.create_publisher(
            JointTrajectory, topics.relative(topics.MODEL_TARGET), control
        )
        self.create_subscription(
            JointTrajectory,
            topics.relative(topics.PLATFORM_MEASURED),
            self._on_measured,
            control,
            raw=True,
        )
        self.create_service(Trigger, topics.relative(topics.PROFILE_START), self._on_start)
        self.create_service(Trigger, topics.relative(topics.PROFILE_STOP), self._on_stop)
        self._run = base.RunStateWatch(self)
        self.tunables.watch(busy=self._run.busy, check=self._check_config, apply=self._apply)
        self.diagnostics = base.Diagnostics(self, names.PROFILE_PLAYER)
        self.diagnostics.update(
            convert.DiagnosticLevel.OK,
            "configured",
            {
                "lifecycle": "configured",
                "profile": self._path,
                "duration_s": self._profile.duration_s,
                "playing": self._playing,
            },
        )

    # --- parameters ----------------------------------------------------------------------------

    def _load(self, sections: Mapping[str, Any]) -> Profile:
        """The profile of ``sections``, checked against their platform envelope."""
        path = sections["ProfilePlayerOptions"].profile_file
        if not path:
            raise ConfigError("parameter profile_file: expected a motion profile CSV, got none")
        return load_profile(path, base.with_sections(self._config, sections).platform.limits())

    def _check_config(self, sections: Mapping[str, Any]) -> None:
        self._next_profile = self._load(sections)

    def _apply(self, sections: Mapping[str, Any]) -> None:
        profile, self._next_profile = self._next_profile, None
        assert profile is not None
        self._build(sections, profile)
        self.diagnostics.set_values({"profile": self._path, "duration_s": profile.duration_s})

    def _build(self, sections: Mapping[str, Any], profile: Profile) -> None:
        options = sections["ProfilePlayerOptions"]
        self._config = base.with_sections(self._config, sections)
        # Played ahead by the assumed delay (the setpoint node inverts the servo).
        self._lead_s = LoopBuilder(self._config).profile_lead_s()
        self._path = options.profile_file
        self.autostart = options.autostart
        self.loop = options.loop
        self._profile = profile
        self._next_profile: Profile | None = None

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._playing:
            response.success = False
            response.message = "start refused: already playing"
            return response
        self._playing = True
        self._origin_ns = None
        self._finished = False
        response.success = True
        response.message = "playing"
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if not self._playing:
            response.success = False
            response.message = "stop refused: not playing"
            return response
        self._playing = False
        self._hold[0] = self._motion[0]
        self._hold[1:] = 0.0
        response.success = True
        response.message = "stopped; holding the last position"
        return response

    def _on_measured(self, data: bytes) -> None:
        stamp_ns, problem = wire_io.motion_from_cdr(data, self._measured)  # only its stamp is used
        if stamp_ns is None:
            self.get_logger().error(f"measured state ignored: {problem}", throttle_duration_sec=1.0)
            return
        target = self._hold
        if self._playing:
            if self._origin_ns is None:
                self._origin_ns = stamp_ns
            t_s = (stamp_ns - self._origin_ns) * S_PER_NS
            if t_s > self._profile.duration_s:
                if self.loop:
                    self._origin_ns = stamp_ns
                    self._plays += 1
                    t_s = 0.0
                else:
                    self._playing = False
                    self._finished = True
                    self._hold[0] = self._motion[0]
                    self._hold[1:] = 0.0
                    self.diagnostics.update(
                        convert.DiagnosticLevel.OK,
                        "profile finished: holding",
                        {"playing": False, "finished": True},
                        now=True,
                    )
            if self._playing:
                start = self._profile.start_s
                self._profile.sample_ahead(start + t_s, self._lead_s, self._motion)
                target = self._motion
        self._publisher.publish(wire.MOTION.encode(target, stamp_ns))


def main(args: list[str] | None = None) -> int:
    return base.main(ProfilePlayer, args)


if __name__ == "__main__":
    raise SystemExit(main())
