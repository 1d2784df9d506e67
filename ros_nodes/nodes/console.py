"""Console node: the run's topics decimated for a screen, the page's commands to the supervisor.

Keeps the newest value of the target, the setpoint, the measured state, the wrench, the
supervisor's state and ``/diagnostics`` (:class:`msgs_py.console_status.StatusBoard`). A
``samples`` frame goes to every page when a new balance sample arrives, at most
``update_rate_hz`` times a second (no new sample, no frame), stamped with run time: 0 at the
first balance sample of the run (in lockstep the sim time, which starts at 0). A ``status``
frame goes out at once on every change of the supervisor's state or reason, and else on a steady
timer (with the age of everything heard, so a silent node or supervisor shows as stale).
Commands from a page go only through the supervisor's services
(:class:`ros_nodes.console.commands.CommandRelay`). The console holds no state of the run and is
never required by it. The token comes from the environment (:func:`server.read_token`), never a
ROS parameter. The rules: docs/design.md, "Console".
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from msgs_py import console_protocol as protocol
from msgs_py import convert, qos, topics
from msgs_py.console_status import StatusBoard
from ros_nodes import base, names, wire_io
from ros_nodes.console.commands import CommandRelay
from ros_nodes.console.foxglove_live import FoxgloveLive
from ros_nodes.console.server import HOSTS_ENV, ConsoleServer, check_bind, read_token
from ros_nodes.tunables import Tunables
from sim_core.config.node_options import ConsoleOptions
from sim_core.studies import simulation

NAME = "console"
STATUS_PERIOD_S = 0.2
"""A status frame at least this often (the page's heartbeat of the console)."""
HEARTBEAT_S = 4 * base.DIAGNOSTICS_PERIOD_S
"""A node (the supervisor too) not heard for longer is stale (its diagnostics come every
``DIAGNOSTICS_PERIOD_S``)."""
_DATA_STATES = (names.RUNNING,)
"""States in which balance samples are expected (else their silence is no alarm)."""
_SERVING = "fixed at start-up: the page is served from it; restart the console to change it"


class Console(Node):
    """Decimated live view of a run and the page's buttons (module docstring)."""

    def __init__(self, *, node_name: str = NAME, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.tunables = Tunables(self)
        self.clock_mode = base.declare_node_options(self.tunables).clock_mode
        # the token is not an option (ros2 param get would show it): read_token, below
        options = self.tunables.declare("", ConsoleOptions(), read_only=_SERVING)
        self.mode = options.mode
        host, port, token = options.host, options.port, read_token()
        runs_dir, rate_hz = options.runs_dir, options.update_rate_hz
        check_bind(host, token or None, options.allow_remote)
        hosts = os.environ.get(HOSTS_ENV, "").split(",")
        config = base.declare_run_config(self.tunables, ("loop",))
        self.duration_s = float(config.loop.duration_s)
        limits = config.platform.limits()
        self._limits = {
            axis: (lim.stroke_min, lim.stroke_max)
            for axis, lim in zip(topics.JOINT_NAMES, limits, strict=True)
        }
        # The offline free-flight run of this config: what feedback should reproduce and what a
        # feedforward profile from `simulate freeflight` plays.
        self._reference = protocol.reference_series(simulation.freeflight_reference(config))
        self._latest = np.full(len(protocol.SERIES), np.nan)
        self._motion = np.zeros((3, 2))
        self._raw_motion: dict[tuple[int, int], bytes] = {}
        self._wrench = np.zeros(6)
        self._stamp_s = math.nan
        self._t0_s: float | None = 0.0 if self.clock_mode == "lockstep" else None
        """The stamp of the run's start (lockstep: sim time 0; realtime: the first balance
        sample while running)."""
        self._send_period_s = 1.0 / rate_hz
        self._last_send_s = -math.inf
        self._state = names.IDLE
        self._sent_status = ("", "")
        self._last_status_s = -math.inf
        self._board = StatusBoard(names.SUPERVISOR, HEARTBEAT_S)
        self.foxglove: FoxgloveLive | None = None
        if options.foxglove_port >= 0:
            self.foxglove = FoxgloveLive(options.foxglove_port)
            self.get_logger().info(
                f"foxglove live on ws://{self.foxglove.host}:{self.foxglove.port}"
            )
        self._commands = CommandRelay(self)
        self.server = ConsoleServer(
            host=host,
            port=port,
            token=token or None,
            runs_dir=Path(runs_dir),
            hello=self._hello,
            on_command=self._commands.put,
            hosts=hosts,
        )
        self.port = self.server.start()
        self._subscribe()
        self.get_logger().info(f"console on http://{host}:{self.port}/")
        self.create_timer(STATUS_PERIOD_S, self._tick, clock=base.steady_clock())
        self.create_timer(0.02, self._commands.run, clock=base.steady_clock())
        self.diagnostics = base.Diagnostics(self, NAME)
        self.diagnostics.update(convert.DiagnosticLevel.OK, "serving", {"port": str(self.port)})

    # --- inputs ------------------------------------------------------------------------------

    def _subscribe(self) -> None:
        control = qos.to_rclpy(qos.control_qos(self.clock_mode))
        for topic, columns in (
            (topics.MODEL_TARGET, (0, 3)),
            (topics.PLATFORM_SETPOINT, (1, 4)),
            (topics.PLATFORM_MEASURED, (2, 5)),
        ):
            self.create_subscription(
                convert.JointTrajectory,
                topics.relative(topic),
                lambda data, columns=columns: self._on_motion(data, columns),
                control,
                raw=True,
            )
        self.create_subscription(
            convert.WrenchStamped,
            topics.relative(topics.BALANCE_WRENCH),
            self._on_wrench,
            control,
            raw=True,
        )
        self.create_subscription(
            String,
            topics.relative(topics.SUPERVISOR_STATE),
            self._on_state,
            qos.to_rclpy(qos.STATE_HISTORY),
        )
        self.create_subscription(
            convert.DiagnosticArray,
            topics.relative(topics.DIAGNOSTICS),
            self._on_diagnostics,
            qos.to_rclpy(qos.DIAGNOSTICS),
        )

    def _on_motion(self, data: bytes, columns: tuple[int, int]) -> None:
        self._raw_motion[columns] = data  # parsed only when a sample goes out (20 Hz, not 1 kHz)

    def _on_wrench(self, data: bytes) -> None:
        now = time.monotonic()
        self._board.sample(now)
        if self._t0_s is not None and now - self._last_send_s < self._send_period_s:
            return  # decimated: not parsed
        stamp_ns, problem = wire_io.wrench_from_cdr(data, self._wrench)
        if problem or stamp_ns is None:
            return
        self._stamp_s = stamp_ns * 1e-9
        if self._t0_s is None:
            if self._state != names.RUNNING:
                return
            self._t0_s = self._stamp_s  # realtime: the run's first balance sample is t = 0
        self._last_send_s = now
        self._latest[6] = self._wrench[3]  # Mx
        self._latest[7] = self._wrench[2]  # Fz
        self._latest[8] = self._wrench[4]  # My
        for columns, raw in self._raw_motion.items():
            _, motion_problem = wire_io.motion_from_cdr(raw, self._motion)
            if not motion_problem:
                self._latest[columns[0]] = self._motion[0, 0]
                self._latest[columns[1]] = self._motion[0, 1]
        self._send_sample()

    def _send_sample(self) -> None:
        """The newest values as one sample, at once (no timer between the balance and the page)."""
        assert self._t0_s is not None
        t_s = self._stamp_s - self._t0_s
        row = [float(v) for v in self._latest]
        self.server.broadcast(
            protocol.samples_frame([t_s], [row], [self._stamp_s], sent_s=time.time())
        )
        if self.foxglove is not None:
            values = {
                name: (v if math.isfinite(v) else None)
                for name, v in zip(protocol.SERIES, row, strict=True)
            }
            self.foxglove.log_sample(t_s, self._stamp_s, values)

    def _on_state(self, msg: String) -> None:
        if self._state in names.ENDED and msg.data not in names.ENDED:
            self._t0_s = 0.0 if self.clock_mode == "lockstep" else None  # a new run
        self._state = msg.data
        self._broadcast_status(msg.data)  # at once: every transition reaches the page

    def _on_diagnostics(self, msg: Any) -> None:
        now = time.monotonic()
        stamp_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        changed = False
        for status in msg.status:
            changed |= self._board.seen(convert.diagnostic_from_msg(status), now, stamp_s)
        if changed:  # the supervisor's reason (or state) changed: the page hears it now
            self._broadcast_status(self._state)

    # --- outputs -----------------------------------------------------------------------------

    def _hello(self, read_only: bool) -> str:
        return protocol.hello_frame(
            read_only=read_only,
            mode=self.mode,
            clock=self.clock_mode,
            limits=self._limits,
            reference=self._reference,
            duration_s=self.duration_s,
            heartbeat_s=HEARTBEAT_S,
        )

    def _tick(self) -> None:
        if time.monotonic() - self._last_status_s >= STATUS_PERIOD_S * 0.9:
            self._broadcast_status(self._state)

    def _broadcast_status(self, state: str) -> None:
        now = time.monotonic()
        self._last_status_s = now
        frame = self._board.frame(state, now, data_expected=state in _DATA_STATES)
        self.server.broadcast(frame, status=True)
        self.diagnostics.set_values(
            {
                "state": state,  # relayed to the pages (the launcher waits for it)
                "reason": self._board.reason,  # and the supervisor's reason with it
                "port": str(self.port),
                "dropped_frames": str(self.server.dropped_frames),
                "refused_messages": str(self.server.refused_messages),
            }
        )
        if self.foxglove is not None and (state, self._board.reason) != self._sent_status:
            self._sent_status = (state, self._board.reason)
            stamp = self._stamp_s if math.isfinite(self._stamp_s) else 0.0
            self.foxglove.log_state(stamp, state, self._board.reason)

    def close(self) -> None:
        self.server.stop()
        if self.foxglove is not None:
            self.foxglove.stop()


def main(args: list[str] | None = None) -> int:
    return base.main(Console, args)


if __name__ == "__main__":
    raise SystemExit(main())
