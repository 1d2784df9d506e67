"""Topic names, message types, frames, joints and sign conventions: the single source of truth.

Every node, driver, recorder and replay tool takes its names from here. A real balance or platform
driver replaces a simulated node by publishing and subscribing exactly these topics with exactly
these types, frames and signs.

Frames and signs
----------------
``balance`` frame (:data:`BALANCE_FRAME`), fixed to the wing root at the balance reference point
(on the elastic axis at the root section), moving with the platform:

- X chordwise, positive aft (towards the trailing edge);
- Y spanwise, positive from root to tip (the beam axis of ``sim_core``);
- Z positive up; (X, Y, Z) is right-handed.

The balance wrench is the load the wing applies to the balance, i.e. the resultant of the
aerodynamic and inertial loads on the wing, reduced to the reference point and expressed in the
``balance`` frame; force in N, moment in N m. It is tared (zero at zero airspeed with the platform
at rest), so the wing's weight is not in it. With these axes:

- ``Fz > 0``: lift (upward load on the wing); ``Fx > 0``: drag (aft load);
- ``Mx > 0``: root bending moment bending the wing tip up; an upward load at span ``y > 0`` gives
  ``Mx = y Fz > 0``. This ``Mx`` is the root bending moment of the metrics (J4-J9);
- ``My > 0``: nose-up pitching moment (rotation about +Y turns the leading edge up);
- ``Mz > 0``: moment turning the tip forward (lead); a drag load at the tip gives ``Mz < 0``.

Platform joints (:data:`JOINT_NAMES`, always in this order): ``heave`` in m, positive up (+Z of
``balance``), and ``pitch`` in rad, positive nose-up (rotation about +Y of ``balance``, the same
sign as ``theta_y`` of the beam root node).

Measured platform motion
------------------------
``sensor_msgs/JointState`` has no acceleration field, and repurposing ``effort`` would break every
standard tool reading ``/platform/joint_states``. So the platform publishes, with the same stamp:

- :data:`PLATFORM_JOINT_STATES` (``sensor_msgs/JointState``): ``position`` and ``velocity`` with
  their standard meaning, ``effort`` left empty;
- :data:`PLATFORM_MEASURED` (``trajectory_msgs/JointTrajectory`` with one point): the full measured
  kinematic state, ``positions``, ``velocities`` and ``accelerations``, ``time_from_start`` zero.
  This mirrors the ``feedback`` point of ros2_control's ``JointTrajectoryControllerState`` using
  common_interfaces types only. Consumers that need the acceleration subscribe here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

JOINT_NAMES: Final[tuple[str, str]] = ("heave", "pitch")
"""Platform joints, in the order of every array: heave (m, up), pitch (rad, nose-up)."""
JOINT_UNITS: Final[tuple[str, str]] = ("m", "rad")
N_JOINTS: Final = 2

BALANCE_FRAME: Final = "balance"
"""Frame of the balance wrench (X aft, Y span, Z up; at the wing root reference point)."""
PLATFORM_FRAME: Final = "platform_base"
"""Frame id of joint-space messages (targets, setpoints, joint states): the platform base."""

WRENCH_COMPONENTS: Final = (
    "force_x_n",
    "force_y_n",
    "force_z_n",
    "moment_x_nm",
    "moment_y_nm",
    "moment_z_nm",
)
"""Order of a wrench 6-vector ``[Fx, Fy, Fz, Mx, My, Mz]`` in N and N m."""

# Message type names (ROS 2 canonical ``pkg/msg/Type`` form, also the MCAP schema name).
WRENCH_STAMPED: Final = "geometry_msgs/msg/WrenchStamped"
JOINT_TRAJECTORY: Final = "trajectory_msgs/msg/JointTrajectory"
JOINT_STATE: Final = "sensor_msgs/msg/JointState"
DIAGNOSTIC_ARRAY: Final = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK: Final = "rosgraph_msgs/msg/Clock"
LOG: Final = "rcl_interfaces/msg/Log"
STRING: Final = "std_msgs/msg/String"
TRIGGER: Final = "std_srvs/srv/Trigger"

RECORDED_TYPES: Final = (
    WRENCH_STAMPED,
    JOINT_TRAJECTORY,
    JOINT_STATE,
    DIAGNOSTIC_ARRAY,
    CLOCK,
    LOG,
    STRING,
)
"""Every message type the recorder may write (each has an MCAP schema in :mod:`msgs_py.schemas`)."""

# Topics: the canonical names, as a run at the root namespace has them and as the bag records
# them. A node creates each one by its relative name (:func:`relative`), so ``-r __ns:=/rig_a``
# (the launcher's ``--namespace``) moves a whole rig, topics, services and lifecycle clients, under
# ``/rig_a`` and two rigs share a ROS domain without seeing each other.
BALANCE_WRENCH: Final = "/balance/wrench"
MODEL_TARGET: Final = "/model/target"
PLATFORM_SETPOINT: Final = "/platform/setpoint"
PLATFORM_JOINT_STATES: Final = "/platform/joint_states"
PLATFORM_MEASURED: Final = "/platform/measured"
DIAGNOSTICS: Final = "/diagnostics"
CLOCK_TOPIC: Final = "/clock"
ROSOUT: Final = "/rosout"
SUPERVISOR_STATE: Final = "/supervisor/state"
SETPOINT_COMMAND: Final = "/setpoint_publisher/command"
SUPERVISOR_VERDICT: Final = "/supervisor/verdict"

# Services (std_srvs/srv/Trigger).
SUPERVISOR_START: Final = "/supervisor/start"
SUPERVISOR_STOP: Final = "/supervisor/stop"
SUPERVISOR_ESTOP: Final = "/supervisor/estop"
SUPERVISOR_ARM: Final = "/supervisor/arm"
"""Check the graph and that every node is configured; idle -> armed."""
PROFILE_START: Final = "/profile_player/start"
PROFILE_STOP: Final = "/profile_player/stop"
SERVICES: Final = (
    SUPERVISOR_ARM,
    SUPERVISOR_START,
    SUPERVISOR_STOP,
    SUPERVISOR_ESTOP,
    PROFILE_START,
    PROFILE_STOP,
)


@dataclass(frozen=True, slots=True)
class TopicSpec:
    """One topic: name, message type, frame put in ``header.frame_id`` and what it carries."""

    name: str
    type_name: str
    frame_id: str
    description: str


TOPICS: Final[dict[str, TopicSpec]] = {
    spec.name: spec
    for spec in (
        TopicSpec(
            BALANCE_WRENCH,
            WRENCH_STAMPED,
            BALANCE_FRAME,
            "root load of the wing on the balance, N and N m, balance frame (see module doc)",
        ),
        TopicSpec(
            MODEL_TARGET,
            JOINT_TRAJECTORY,
            PLATFORM_FRAME,
            "free-flight root motion from the numerical substructure: one point, heave/pitch "
            "positions, velocities, accelerations",
        ),
        TopicSpec(
            PLATFORM_SETPOINT,
            JOINT_TRAJECTORY,
            PLATFORM_FRAME,
            "jerk-limited platform command: one point, heave/pitch positions, velocities, "
            "accelerations, limits enforced",
        ),
        TopicSpec(
            PLATFORM_JOINT_STATES,
            JOINT_STATE,
            PLATFORM_FRAME,
            "measured platform position and velocity (effort empty)",
        ),
        TopicSpec(
            PLATFORM_MEASURED,
            JOINT_TRAJECTORY,
            PLATFORM_FRAME,
            "measured platform kinematic state: one point with positions, velocities, "
            "accelerations; same stamp as joint_states",
        ),
        TopicSpec(DIAGNOSTICS, DIAGNOSTIC_ARRAY, "", "node health, watchdogs, faults"),
        TopicSpec(CLOCK_TOPIC, CLOCK, "", "simulated time in lockstep mode (use_sim_time)"),
        TopicSpec(ROSOUT, LOG, "", "log records of every node"),
        TopicSpec(
            SUPERVISOR_STATE,
            STRING,
            "",
            "run state machine state name, latched (transient local)",
        ),
        TopicSpec(
            SETPOINT_COMMAND,
            STRING,
            "",
            "the supervisor's mode command to the setpoint publisher, latched: track | brake | "
            "return_to_neutral (sim_core.loop.setpoints.COMMANDS)",
        ),
        TopicSpec(
            SUPERVISOR_VERDICT,
            DIAGNOSTIC_ARRAY,
            "",
            "lockstep: the supervisor's verdict on each tick, stamped with the tick's balance "
            "wrench: one status, message = the command in force, value state; the setpoint "
            "publisher applies the command of tick k to the target of tick k",
        ),
    )
}
"""Every published topic by name."""


def topic_spec(name: str) -> TopicSpec:
    """The :class:`TopicSpec` of a project topic; ``KeyError`` naming the known topics otherwise."""
    try:
        return TOPICS[name]
    except KeyError:
        raise KeyError(f"unknown topic {name!r}; known topics: {', '.join(TOPICS)}") from None


def relative(name: str) -> str:
    """The name a node creates for the project topic or service ``name``: relative, so ROS
    resolves it under the node's namespace (``/balance/wrench`` at the root, ``/rig_a/balance/
    wrench`` under ``__ns:=/rig_a``). ``/rosout`` stays absolute: rcl's logger publishes there
    whatever the namespace."""
    if not name.startswith("/"):
        raise ValueError(f"{name!r}: expected a project topic or service (absolute, canonical)")
    return name if name == ROSOUT else name[1:]
