"""Raw (CDR) takes of the loop's messages: :mod:`msgs_py.wire` first, rclpy's general path second.

The loop's subscriptions are ``raw=True`` and hand their callbacks the serialized bytes. A message
of the loop's own layout is read by :mod:`msgs_py.wire` (a few us); any other valid message (a
foreign publisher with another joint order, frame, extra point, ...) is deserialized by rclpy and
read by :mod:`msgs_py.convert`, whose checks and messages are the reference. Each reader returns
``(stamp_ns, problem)``: the stamp (``None`` if the header itself is unusable) and an empty string,
or what was wrong with the message (``out`` then holds NaN where values were refused).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from numpy.typing import NDArray
from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import JointTrajectory

from msgs_py import convert, wire
from sim_core.errors import DataError


def motion_from_cdr(data: bytes, out: NDArray[np.float64]) -> tuple[int | None, str]:
    """A one-point heave/pitch ``JointTrajectory`` into ``out`` (3, 2): (stamp_ns, problem)."""
    stamp_ns = wire.MOTION.decode(data, out)
    if stamp_ns is None:
        return _general(data, JointTrajectory, convert.joint_trajectory_from_msg, out)
    try:
        convert.check_motion_finite(out)
    except DataError as exc:
        out[:] = np.nan
        return stamp_ns, str(exc)
    return stamp_ns, ""


def wrench_from_cdr(data: bytes, out: NDArray[np.float64]) -> tuple[int | None, str]:
    """A balance ``WrenchStamped`` into ``out`` (6,): (stamp_ns, problem). Non-finite values are
    passed on (the model reports them), a wrong frame is a problem."""
    stamp_ns = wire.WRENCH.decode(data, out)
    if stamp_ns is None:
        return _general(data, WrenchStamped, convert.wrench_from_msg, out)
    return stamp_ns, ""


def _general(
    data: bytes, msg_type: Any, read: Callable[..., Any], out: NDArray[np.float64]
) -> tuple[int | None, str]:
    """rclpy's deserialization and the :mod:`msgs_py.convert` reader ``read(msg, out=out)``."""
    msg = deserialize_message(data, msg_type)
    stamp_ns: int | None = None
    try:
        stamp_ns = convert.header_stamp_ns(msg)
        read(msg, out=out)
    except DataError as exc:
        out[:] = np.nan
        return stamp_ns, str(exc)
    return stamp_ns, ""
