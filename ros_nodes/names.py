"""Node names and the few extra topics and services of the ROS runtime (not in :mod:`msgs_py`).

The topics and services here are the runtime's own control plane: what the supervisor uses to
command the setpoint publisher, the extra supervisor service ``arm`` and the profile player's
start/stop. They are candidates to move to :mod:`msgs_py.topics`; until then every node takes them
from here.
"""

from __future__ import annotations

from typing import Final

from msgs_py import qos

# --- node names (one process each) ---------------------------------------------------------
LOAD_SOURCE: Final = "load_source"
MODEL: Final = "aeroelastic_model"
SETPOINT: Final = "setpoint_publisher"
PLATFORM: Final = "motion_platform"
PROFILE_PLAYER: Final = "profile_player"
SUPERVISOR: Final = "supervisor"
RECORDER: Final = "recorder"
LOCKSTEP: Final = "lockstep_clock"
LAUNCHER: Final = "run_launcher"

MODULES: Final[dict[str, str]] = {
    LOAD_SOURCE: "ros_nodes.load_source",
    MODEL: "ros_nodes.model_node",
    SETPOINT: "ros_nodes.setpoint_node",
    PLATFORM: "ros_nodes.platform_node",
    PROFILE_PLAYER: "ros_nodes.profile_player",
    SUPERVISOR: "ros_nodes.supervisor",
    RECORDER: "ros_nodes.recorder",
    LOCKSTEP: "ros_nodes.lockstep",
}
"""Node name -> module run as ``python -m MODULE``."""

LIFECYCLE_NODES: Final = (LOAD_SOURCE, PLATFORM)
"""Managed nodes (they stand for hardware): configured at start-up, activated by the supervisor."""


def required_nodes(mode: str, clock: str) -> tuple[str, ...]:
    """Nodes a run of ``mode`` (feedback|feedforward) on ``clock`` (realtime|lockstep) needs."""
    source = MODEL if mode == "feedback" else PROFILE_PLAYER
    nodes = (LOAD_SOURCE, source, SETPOINT, PLATFORM, SUPERVISOR, RECORDER)
    return (*nodes, LOCKSTEP) if clock == "lockstep" else nodes


# --- extra topics and services -------------------------------------------------------------
SETPOINT_COMMAND: Final = "/setpoint_publisher/command"
"""std_msgs/String, latched: ``track`` | ``brake`` | ``return_to_neutral`` (from the supervisor)."""
SETPOINT_COMMAND_QOS: Final = qos.LATCHED
SETPOINT_COMMANDS: Final = ("track", "brake", "return_to_neutral")

SUPERVISOR_ARM: Final = "/supervisor/arm"
"""std_srvs/Trigger: check the graph and that every node is configured; idle -> armed."""
PROFILE_START: Final = "/profile_player/start"
PROFILE_STOP: Final = "/profile_player/stop"

EXTRA_TOPICS: Final[dict[str, tuple[str, qos.QosSpec]]] = {
    SETPOINT_COMMAND: ("std_msgs/msg/String", SETPOINT_COMMAND_QOS),
}
"""Runtime topics outside :data:`msgs_py.topics.TOPICS`: name -> (type, QoS); recorded too."""

# --- supervisor states ---------------------------------------------------------------------
IDLE: Final = "idle"
ARMED: Final = "armed"
RUNNING: Final = "running"
STOPPING: Final = "stopping"
DONE: Final = "done"
FAULT: Final = "fault"
STATES: Final = (IDLE, ARMED, RUNNING, STOPPING, DONE, FAULT)
