"""Node names, their modules and the supervisor's state names: the ROS runtime's own vocabulary
(the states themselves are the run state machine's, :class:`sim_core.run.supervisor.RunState`).

Topics, services and their QoS (the supervisor's command topic and its ``arm`` service too) live in
:mod:`msgs_py.topics` and :mod:`msgs_py.qos`.
"""

from __future__ import annotations

import re
import signal
from typing import Final

from sim_core.errors import ConfigError
from sim_core.run.modes import ClockMode, RunMode
from sim_core.run.states import ENDED as ENDED_STATES
from sim_core.run.states import RunState

LAUNCHER_PID_ENV: Final = "HYBRID_TUNNEL_LAUNCHER_PID"
"""Set by the launcher in its nodes' environment: its pid (the nodes end with it:
:func:`ros_nodes.base.die_with_launcher`)."""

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
CONSOLE: Final = "console"
"""The operator console (never a required node: a run goes on without it)."""

MODULES: Final[dict[str, str]] = {
    LOAD_SOURCE: "ros_nodes.nodes.load_source",
    MODEL: "ros_nodes.nodes.aeroelastic_model",
    SETPOINT: "ros_nodes.nodes.setpoint_publisher",
    PLATFORM: "ros_nodes.nodes.motion_platform",
    PROFILE_PLAYER: "ros_nodes.nodes.profile_player",
    SUPERVISOR: "ros_nodes.nodes.supervisor",
    RECORDER: "ros_nodes.nodes.recorder",
    LOCKSTEP: "ros_nodes.nodes.lockstep_clock",
    CONSOLE: "ros_nodes.nodes.console",
}
"""Node name -> module run as ``python -m MODULE``."""

STACK_DUMP_SIGNAL: Final = signal.SIGUSR1
"""Makes a node write every thread's stack to its log (``faulthandler``, set up by
:func:`ros_nodes.base.main`); the launcher sends it to a node that did not exit in time, before
SIGKILL."""

LIFECYCLE_NODES: Final = (LOAD_SOURCE, PLATFORM)
"""Managed nodes (they stand for hardware): configured at start-up, activated by the supervisor."""


def required_nodes(mode: str, clock: str) -> tuple[str, ...]:
    """Nodes a run of ``mode`` (feedback|feedforward) on ``clock`` (realtime|lockstep) needs."""
    source = MODEL if mode == RunMode.FEEDBACK else PROFILE_PLAYER
    nodes = (LOAD_SOURCE, source, SETPOINT, PLATFORM, SUPERVISOR, RECORDER)
    return (*nodes, LOCKSTEP) if clock == ClockMode.LOCKSTEP else nodes


# --- supervisor states (the run state machine's, sim_core.run.supervisor.RunState) -----------
IDLE: Final = RunState.IDLE.value
ARMED: Final = RunState.ARMED.value
RUNNING: Final = RunState.RUNNING.value
STOPPING: Final = RunState.STOPPING.value
DONE: Final = RunState.DONE.value
ESTOPPED: Final = RunState.ESTOPPED.value
"""The run was ended by ``/supervisor/estop`` (braked to rest): not a success."""
FAULT: Final = RunState.FAULT.value
STATES: Final = tuple(state.value for state in RunState)
ENDED: Final = tuple(state.value for state in ENDED_STATES)
"""The states a run ends in."""


NAME_TOKEN: Final = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
"""One token of a ROS name (a namespace is tokens joined by ``/``)."""


def check_namespace(namespace: str) -> str:
    """``namespace`` as ROS writes it (``rig_a`` -> ``/rig_a``; "" or ``/``: the root, "");
    ``ConfigError`` saying what a ROS namespace may hold otherwise."""
    if namespace in ("", "/"):
        return ""
    full = namespace if namespace.startswith("/") else "/" + namespace
    tokens = full[1:].split("/")
    if not all(NAME_TOKEN.fullmatch(token) for token in tokens):
        raise ConfigError(
            f"--namespace {namespace!r}: expected a ROS namespace, tokens of letters, digits and "
            "underscores, each not starting with a digit, separated by '/' (e.g. /rig_a)"
        )
    return full


def qualified(node: str, namespace: str) -> str:
    """``node``'s fully qualified name under ``namespace`` (its section's key in a
    ``--params-file``; the bare name at the root, as before namespaces)."""
    return f"{namespace}/{node}" if namespace else node
