"""Conversions between numpy arrays / plain numbers and the project's ROS messages.

Conventions (frames, signs, joint order) are those of :mod:`msgs_py.topics`. Time is an ``int`` of
nanoseconds (``stamp_ns``) on the node's clock, converted exactly to and from
``builtin_interfaces/Time`` (``sec`` int32, ``nanosec`` in [0, 1e9)).

Importing this module imports the generated message classes of common_interfaces, which do not
import rclpy (checked by ``tests/test_msgs_convert.py``); serialization stays in ``ros_nodes``
(``rclpy.serialization``) or goes through :mod:`msgs_py.bag.writer` (mcap_ros2).

Reading functions (``*_from_msg``) are duck-typed: they accept the rclpy message classes and the
objects decoded from a bag by ``mcap_ros2`` alike (same field names, lists instead of arrays). They
take an optional preallocated ``out`` array and raise :class:`~sim_core.errors.DataError` naming
what was expected when a message does not follow the conventions. Writing functions (``*_to_msg``)
take an optional ``out`` message of the right shape and fill it in place, so a node can reuse one
message per publisher without allocating per tick.

Array layouts: a wrench is ``[Fx, Fy, Fz, Mx, My, Mz]`` (N, N m); joint motion is a ``(3, 2)``
array, rows ``[positions, velocities, accelerations]`` (:data:`POSITION`, :data:`VELOCITY`,
:data:`ACCELERATION`), columns :data:`msgs_py.topics.JOINT_NAMES` (heave m, pitch rad).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from enum import IntEnum
from typing import Any, Final, NamedTuple

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from numpy.typing import ArrayLike, NDArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from msgs_py.topics import BALANCE_FRAME, JOINT_NAMES, N_JOINTS, PLATFORM_FRAME
from sim_core.errors import DataError
from sim_core.run.timebase import NS_PER_S

_INT32_MAX: Final = 2**31 - 1

POSITION: Final = 0
VELOCITY: Final = 1
ACCELERATION: Final = 2
_POINT_FIELDS: Final = (
    (POSITION, "positions"),
    (VELOCITY, "velocities"),
    (ACCELERATION, "accelerations"),
)


# --- time -------------------------------------------------------------------------------------


def stamp_ns_to_time(stamp_ns: int, out: Any = None) -> Time:
    """``builtin_interfaces/Time`` of a stamp in ns (0 <= stamp_ns < 2**31 s); fills ``out``."""
    if not 0 <= stamp_ns <= _INT32_MAX * NS_PER_S + NS_PER_S - 1:
        raise DataError(f"stamp_ns must be in [0, 2**31 s) as ROS time, got {stamp_ns} ns")
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    msg = Time() if out is None else out
    msg.sec = sec
    msg.nanosec = nanosec
    return msg


def time_to_stamp_ns(time: Any) -> int:
    """Stamp in ns of a ``builtin_interfaces/Time`` (or any object with ``sec`` and ``nanosec``)."""
    sec, nanosec = int(time.sec), int(time.nanosec)
    if not 0 <= nanosec < NS_PER_S:
        raise DataError(f"Time.nanosec must be in [0, 1e9), got {nanosec}")
    return sec * NS_PER_S + nanosec


def header_stamp_ns(msg: Any) -> int:
    """Stamp in ns of a stamped message (``msg.header.stamp``)."""
    return time_to_stamp_ns(msg.header.stamp)


def clock_to_msg(stamp_ns: int, out: Any = None) -> Clock:
    """``rosgraph_msgs/Clock`` carrying ``stamp_ns``; fills ``out`` if given."""
    msg = Clock() if out is None else out
    stamp_ns_to_time(stamp_ns, msg.clock)
    return msg


def clock_from_msg(msg: Any) -> int:
    """Time in ns carried by a ``rosgraph_msgs/Clock``."""
    return time_to_stamp_ns(msg.clock)


# --- balance wrench ---------------------------------------------------------------------------


def wrench_to_msg(
    wrench: ArrayLike, stamp_ns: int, *, frame_id: str = BALANCE_FRAME, out: Any = None
) -> WrenchStamped:
    """``WrenchStamped`` of a 6-vector ``[Fx, Fy, Fz, Mx, My, Mz]`` (N, N m); fills ``out``."""
    values = np.asarray(wrench, dtype=np.float64)
    if values.shape != (6,):
        raise DataError(
            f"wrench must be a 6-vector [Fx, Fy, Fz, Mx, My, Mz], got shape {values.shape}"
        )
    msg = WrenchStamped() if out is None else out
    stamp_ns_to_time(stamp_ns, msg.header.stamp)
    msg.header.frame_id = frame_id
    force, torque = msg.wrench.force, msg.wrench.torque
    force.x, force.y, force.z = float(values[0]), float(values[1]), float(values[2])
    torque.x, torque.y, torque.z = float(values[3]), float(values[4]), float(values[5])
    return msg


def wrench_from_msg(
    msg: Any, *, out: NDArray[np.float64] | None = None, frame_id: str | None = BALANCE_FRAME
) -> NDArray[np.float64]:
    """6-vector ``[Fx, Fy, Fz, Mx, My, Mz]`` of a ``WrenchStamped``, frame checked if given."""
    if frame_id is not None and msg.header.frame_id != frame_id:
        raise DataError(
            f"balance wrench must be expressed in frame {frame_id!r}, got {msg.header.frame_id!r}"
        )
    values = np.empty(6) if out is None else out
    force, torque = msg.wrench.force, msg.wrench.torque
    values[0], values[1], values[2] = force.x, force.y, force.z
    values[3], values[4], values[5] = torque.x, torque.y, torque.z
    return values


# --- joint targets, setpoints, measured motion ------------------------------------------------


def _pair(values: ArrayLike, what: str) -> NDArray[np.float64]:
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (N_JOINTS,):
        raise DataError(
            f"{what} must have {N_JOINTS} values {list(JOINT_NAMES)}, got shape {array.shape}"
        )
    return array


def _set_sequence(owner: Any, field: str, values: NDArray[np.float64]) -> None:
    """Write ``values`` into ``owner.field`` in place if it has the right length, else assign."""
    sequence = getattr(owner, field)
    if len(sequence) == len(values):
        for index, value in enumerate(values):
            sequence[index] = float(value)
    else:
        setattr(owner, field, [float(value) for value in values])


def joint_trajectory_to_msg(
    positions: ArrayLike,
    velocities: ArrayLike,
    accelerations: ArrayLike,
    stamp_ns: int,
    *,
    frame_id: str = PLATFORM_FRAME,
    out: Any = None,
) -> JointTrajectory:
    """One-point ``JointTrajectory`` of heave/pitch motion (m, m/s, m/s2; rad, rad/s, rad/s2).

    Used for ``/model/target``, ``/platform/setpoint`` and ``/platform/measured``; the point's
    ``time_from_start`` is zero (the motion holds at ``stamp_ns``). Fills ``out`` if given.
    """
    rows = (
        _pair(positions, "positions"),
        _pair(velocities, "velocities"),
        _pair(accelerations, "accelerations"),
    )
    msg = JointTrajectory() if out is None else out
    stamp_ns_to_time(stamp_ns, msg.header.stamp)
    msg.header.frame_id = frame_id
    if tuple(msg.joint_names) != JOINT_NAMES:
        msg.joint_names = list(JOINT_NAMES)
    if len(msg.points) != 1:
        msg.points = [JointTrajectoryPoint()]
    point = msg.points[0]
    for row, field in _POINT_FIELDS:
        _set_sequence(point, field, rows[row])
    if len(point.effort):
        point.effort = []
    point.time_from_start.sec = 0
    point.time_from_start.nanosec = 0
    return msg


def _check_joint_names(names: Sequence[str], what: str) -> None:
    if tuple(names) != JOINT_NAMES:
        raise DataError(
            f"{what}: expected joint names {list(JOINT_NAMES)} in that order, got {list(names)}"
        )


def joint_trajectory_from_msg(
    msg: Any, *, out: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """``(3, 2)`` array [positions, velocities, accelerations] x [heave, pitch] of a one-point
    ``JointTrajectory``.

    Raises :class:`DataError` unless the joints are exactly ``JOINT_NAMES`` in that order, there is
    exactly one point, its three fields have 2 values each, and every value is finite.
    """
    _check_joint_names(msg.joint_names, "JointTrajectory")
    if len(msg.points) != 1:
        raise DataError(f"JointTrajectory: expected exactly 1 point, got {len(msg.points)}")
    point = msg.points[0]
    motion = np.empty((3, N_JOINTS)) if out is None else out
    for row, field in _POINT_FIELDS:
        values = getattr(point, field)
        if len(values) != N_JOINTS:
            raise DataError(
                f"JointTrajectory point: expected {N_JOINTS} {field} {list(JOINT_NAMES)}, "
                f"got {len(values)}"
            )
        motion[row, 0] = values[0]
        motion[row, 1] = values[1]
    check_motion_finite(motion)
    return motion


def check_motion_finite(motion: NDArray[np.float64]) -> None:
    """:class:`DataError` naming the values unless every value of ``motion`` is finite."""
    if not np.isfinite(motion).all():
        raise DataError(f"JointTrajectory point has non-finite values: {motion.tolist()}")


def joint_state_to_msg(
    positions: ArrayLike, velocities: ArrayLike, stamp_ns: int, *, out: Any = None
) -> JointState:
    """``JointState`` of the measured heave/pitch position and velocity; ``effort`` empty."""
    position, velocity = _pair(positions, "positions"), _pair(velocities, "velocities")
    msg = JointState() if out is None else out
    stamp_ns_to_time(stamp_ns, msg.header.stamp)
    msg.header.frame_id = PLATFORM_FRAME
    if tuple(msg.name) != JOINT_NAMES:
        msg.name = list(JOINT_NAMES)
    _set_sequence(msg, "position", position)
    _set_sequence(msg, "velocity", velocity)
    if len(msg.effort):
        msg.effort = []
    return msg


def joint_state_from_msg(
    msg: Any, *, out: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """``(2, 2)`` array [position, velocity] x [heave, pitch] of a ``JointState``.

    As JointState semantics allow, joints are matched by name in any order (extra joints are
    ignored); both project joints must be present with a position and a velocity, finite.
    """
    names = list(msg.name)
    state = np.empty((2, N_JOINTS)) if out is None else out
    if len(msg.position) != len(names) or len(msg.velocity) != len(names):
        raise DataError(
            f"JointState: position and velocity must have one value per name ({len(names)}), "
            f"got {len(msg.position)} and {len(msg.velocity)}"
        )
    for column, joint in enumerate(JOINT_NAMES):
        if names.count(joint) != 1:
            raise DataError(f"JointState: expected joint {joint!r} exactly once, got names {names}")
        index = names.index(joint)
        state[0, column] = msg.position[index]
        state[1, column] = msg.velocity[index]
    if not np.isfinite(state).all():
        raise DataError(f"JointState has non-finite values: {state.tolist()}")
    return state


# --- diagnostics ------------------------------------------------------------------------------


class DiagnosticLevel(IntEnum):
    """``diagnostic_msgs/DiagnosticStatus`` levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


class DiagnosticRecord(NamedTuple):
    """A ``DiagnosticStatus`` as plain data."""

    level: DiagnosticLevel
    name: str
    message: str
    hardware_id: str
    values: dict[str, str]


def _format_value(value: object) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def diagnostic_status(
    level: DiagnosticLevel | int,
    name: str,
    message: str,
    values: Mapping[str, object] | None = None,
    *,
    hardware_id: str = "",
) -> DiagnosticStatus:
    """A ``DiagnosticStatus``; ``values`` become key/value strings (floats with ``repr``)."""
    status = DiagnosticStatus()
    status.level = bytes([DiagnosticLevel(level)])
    status.name = name
    status.message = message
    status.hardware_id = hardware_id
    status.values = [
        KeyValue(key=str(key), value=_format_value(value)) for key, value in (values or {}).items()
    ]
    return status


def diagnostic_array(statuses: Iterable[DiagnosticStatus], stamp_ns: int) -> DiagnosticArray:
    """A ``DiagnosticArray`` stamped ``stamp_ns`` holding ``statuses``."""
    msg = DiagnosticArray()
    stamp_ns_to_time(stamp_ns, msg.header.stamp)
    msg.status = list(statuses)
    return msg


def diagnostic_from_msg(status: Any) -> DiagnosticRecord:
    """Plain :class:`DiagnosticRecord` of a ``DiagnosticStatus`` (rclpy: level is ``bytes``)."""
    raw = status.level
    level = raw[0] if isinstance(raw, bytes | bytearray) else int(raw)
    try:
        typed_level = DiagnosticLevel(level)
    except ValueError:
        raise DataError(f"DiagnosticStatus.level must be 0..3 (OK..STALE), got {level}") from None
    return DiagnosticRecord(
        typed_level,
        str(status.name),
        str(status.message),
        str(status.hardware_id),
        {str(kv.key): str(kv.value) for kv in status.values},
    )


def verdict_to_msg(stamp_ns: int, command: str, state: str) -> DiagnosticArray:
    """The supervisor's verdict on the tick stamped ``stamp_ns`` (``/supervisor/verdict``)."""
    status = diagnostic_status(DiagnosticLevel.OK, "supervisor", command, {"state": state})
    return diagnostic_array([status], stamp_ns)


def verdict_from_msg(msg: Any) -> tuple[int, str, str]:
    """``(stamp_ns, command, state)`` of a verdict message; ``DataError`` if it is not one."""
    if len(msg.status) != 1:
        raise DataError(f"verdict: expected one status, got {len(msg.status)}")
    record = diagnostic_from_msg(msg.status[0])
    return header_stamp_ns(msg), record.message, record.values.get("state", "")
