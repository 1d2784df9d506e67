"""Recorder node: every topic of the run into a rosbag2-compatible MCAP bag.

One raw subscription per topic (the project topics of :mod:`msgs_py.topics`, including
``/rosout``, ``/diagnostics``, ``/clock`` and the supervisor's setpoint command), each with
the topic's QoS and a deep history (:func:`msgs_py.qos.deepened`), by its relative name: under
a namespace (``__ns:=/rig_a``) the rig's own topics, recorded under their canonical names
(``/balance/wrench``), with the namespace in the bag's metadata; of ``/rosout``, the domain's log,
only the lines of the rig's own loggers. The CDR bytes go unchanged
to :meth:`msgs_py.bag.writer.BagWriter.write_serialized`: log time is the receive time on the node's
clock (sim time in lockstep), publish time the sender's source timestamp. The run config text and
the software version are stored in the bag. The bag is finalised (summary, index,
``metadata.yaml``) when the node is closed, which :func:`ros_nodes.base.main` does on SIGINT and
SIGTERM. Closing first takes what the readers still hold: the signal ends the spin between two
batched wake-ups (or while a chunk is written), and the run's last messages (its last step, the
supervisor's ``done``) would otherwise stay in the readers, unrecorded.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

from rclpy.exceptions import InvalidHandle
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from msgs_py import convert, qos, topics
from msgs_py.bag.writer import BagWriter
from ros_nodes import base, names
from ros_nodes.tunables import Tunables
from sim_core import __version__
from sim_core.config.node_options import RecorderOptions
from sim_core.errors import ConfigError
from sim_core.run.modes import ClockMode
from sim_core.run_config import run_config_text

_FIXED = "fixed at start-up: the bag is created when the recorder starts"

DRAIN_LIMIT = 100_000
"""Most messages taken from one reader at the close (a bound, far above any history depth)."""


def message_class(type_name: str) -> Any:
    """The generated Python class of ``pkg/msg/Type``."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def run_topics(clock_mode: str = ClockMode.LOCKSTEP.value) -> dict[str, tuple[str, qos.QosSpec]]:
    """Every topic of a run on that clock: name -> (type, QoS offered by its publishers)."""
    return {
        name: (spec.type_name, qos.qos_for(name, clock_mode))
        for name, spec in topics.TOPICS.items()
    }


class Recorder(Node):
    """Writes the run's bag."""

    def __init__(self, *, node_name: str = names.RECORDER, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self.tunables = Tunables(self)
        clock_mode = base.declare_node_options(self.tunables).clock_mode
        config = base.declare_run_config(self.tunables, ())
        options = self.tunables.declare("", RecorderOptions(), read_only=_FIXED)
        bag_path, mode = options.bag_path, options.mode
        if not bag_path:
            raise ConfigError("parameter bag_path: expected a bag directory to create, got none")
        self._count = 0
        self._last_log_ns = 0
        self._subscriptions_by_topic: dict[str, Any] = {}
        self._writer: BagWriter | None = BagWriter(
            bag_path,
            config_text=run_config_text(config),
            software_version=__version__,
            custom_data={
                "mode": str(mode),
                "clock": str(clock_mode),
                "namespace": self.get_namespace(),
            },
        )
        # /rosout is the domain's: under a namespace only this rig's loggers (``rig_a.<node>``)
        namespace = self.get_namespace().strip("/")
        self._log_prefix = namespace.replace("/", ".") + "." if namespace else ""
        try:
            self._subscribe(clock_mode, bag_path)
        except BaseException:
            # a signal (or an error) while subscribing: the bag is finalised all the same
            self.close()
            raise

    def _subscribe(self, clock_mode: str, bag_path: str) -> None:
        """One raw subscription per topic of the run, and the recorder's own reporting."""
        assert self._writer is not None
        self._control_subscriptions: dict[str, Any] = {}
        recorded = run_topics(clock_mode)
        for topic, (type_name, offered) in sorted(recorded.items()):
            self._writer.add_topic(topic, type_name, offered)
            subscription = self.create_subscription(
                message_class(type_name),
                topics.relative(topic),
                lambda data, info, topic=topic: self._on_message(topic, data, info),
                qos.to_rclpy(qos.deepened(offered)),
                raw=True,
            )
            self._subscriptions_by_topic[topic] = subscription
            if topic in qos.CONTROL_TOPICS:
                self._control_subscriptions[topic] = subscription
        self.diagnostics = base.Diagnostics(self, names.RECORDER)
        self._unmatched = ",".join(sorted(self._control_subscriptions))
        self.diagnostics.update(
            convert.DiagnosticLevel.OK,
            "recording; waiting for the control topics' publishers",
            {
                "lifecycle": "configured",
                "bag": str(bag_path),
                "messages": 0,
                "unmatched_topics": self._unmatched,
            },
        )
        self.create_timer(1.0, self._report, clock=base.steady_clock())
        self._match_timer = self.create_timer(0.05, self._check_matched, clock=base.steady_clock())
        self.get_logger().info(f"recording {len(recorded)} topics to {bag_path}")

    def _on_message(self, topic: str, data: bytes, info: dict[str, int]) -> None:
        if self._writer is None:
            return
        try:
            stamp_ns = max(base.now_ns(self), 0)
        except (_rclpy.RCLError, RuntimeError, InvalidHandle):  # the clock is gone at shutdown
            stamp_ns = self._last_log_ns
        self._last_log_ns = stamp_ns
        if topic == topics.ROSOUT and self._log_prefix and not self._ours(data):
            return
        publish_ns = int(info.get("source_timestamp", stamp_ns)) if info else stamp_ns
        self._writer.write_serialized(topic, stamp_ns, data, publish_time_ns=publish_ns)
        self._count += 1

    def _ours(self, data: bytes) -> bool:
        """A /rosout line of a logger in this rig's namespace."""
        from rcl_interfaces.msg import Log
        from rclpy.serialization import deserialize_message

        return str(deserialize_message(data, Log).name).startswith(self._log_prefix)

    def _check_matched(self) -> None:
        """Report which control topics have no matched publisher yet. DDS matches endpoints
        after the nodes appear; the supervisor arms only once this is empty, so the bag holds a
        run's first messages too (a volatile sample sent before the match is not delivered)."""
        unmatched = ",".join(
            sorted(
                t for t, sub in self._control_subscriptions.items() if not sub.get_publisher_count()
            )
        )
        if unmatched != self._unmatched:
            self._unmatched = unmatched
            message = "recording" if not unmatched else "recording; waiting for publishers"
            self.diagnostics.update(
                convert.DiagnosticLevel.OK, message, {"unmatched_topics": unmatched}, now=True
            )

    def _report(self) -> None:
        if self._writer is not None:
            self.diagnostics.set_values(
                {"messages": self._count, "durable": self._writer.durable_message_count}
            )

    def _drain(self) -> int:
        """Record every message the readers still hold; returns how many."""
        taken_total = 0
        for topic, subscription in self._subscriptions_by_topic.items():
            for _ in range(DRAIN_LIMIT):
                try:
                    taken = subscription.handle.take_message(subscription.msg_type, True)
                except (_rclpy.RCLError, RuntimeError, InvalidHandle) as error:
                    message = f"[recorder] could not take the rest of {topic}: {error}"
                    print(message, file=sys.stderr)
                    break
                if taken is None:
                    break
                self._on_message(topic, taken[0], taken[1])
                taken_total += 1
        return taken_total

    def close(self) -> None:
        """Record what the readers still hold, then finalise the bag (idempotent)."""
        if self._writer is not None:
            drained = self._drain()
            writer, self._writer = self._writer, None
            writer.close()
            # the context may be shut down already (signal): no rosout logging here
            print(
                f"[recorder] bag finalised: {writer.path} ({self._count} messages, {drained} of "
                "them taken at the close)",
                file=sys.stderr,
            )


def main(args: list[str] | None = None) -> int:
    return base.main(Recorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
