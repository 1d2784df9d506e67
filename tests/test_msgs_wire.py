"""The loop's CDR wire codecs against rclpy's own serialization (the independent reference).

Values, stamps and every layout variant the fast path must refuse (and hand to the general path)
are checked in both directions: rclpy bytes -> :mod:`msgs_py.wire`, and wire bytes -> rclpy.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from msgs_py import convert, topics, wire
from ros_nodes import wire_io
from sim_core.errors import DataError

RNG_SEEDS = (1, 2, 3)
STAMPS_NS = (0, 1, 999_999_999, 1_000_000_000, 1_797_142_805_598_506_123, (2**31 - 1) * 10**9)


def _motion(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(scale=10.0 ** rng.integers(-6, 4), size=(3, 2))


@pytest.mark.parametrize("seed", RNG_SEEDS)
@pytest.mark.parametrize("stamp_ns", STAMPS_NS)
def test_motion_round_trips_through_rclpy(seed: int, stamp_ns: int) -> None:
    motion = _motion(seed)
    reference = convert.joint_trajectory_to_msg(motion[0], motion[1], motion[2], stamp_ns)
    out = np.empty((3, 2))
    assert wire.MOTION.decode(serialize_message(reference), out) == stamp_ns
    np.testing.assert_array_equal(out, motion)
    decoded = deserialize_message(wire.MOTION.encode(motion, stamp_ns), JointTrajectory)
    assert decoded == reference


@pytest.mark.parametrize("seed", RNG_SEEDS)
@pytest.mark.parametrize("stamp_ns", STAMPS_NS)
def test_wrench_round_trips_through_rclpy(seed: int, stamp_ns: int) -> None:
    wrench = np.random.default_rng(seed).normal(size=6)
    reference = convert.wrench_to_msg(wrench, stamp_ns)
    out = np.empty(6)
    assert wire.WRENCH.decode(serialize_message(reference), out) == stamp_ns
    np.testing.assert_array_equal(out, wrench)
    assert deserialize_message(wire.WRENCH.encode(wrench, stamp_ns), WrenchStamped) == reference


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_joint_state_round_trips_through_rclpy(seed: int) -> None:
    state = np.random.default_rng(seed).normal(size=(2, 2))
    stamp_ns = 12_345_678_901
    reference = convert.joint_state_to_msg(state[0], state[1], stamp_ns)
    out = np.empty((2, 2))
    assert wire.JOINT_STATE.decode(serialize_message(reference), out) == stamp_ns
    np.testing.assert_array_equal(out, state)
    encoded = wire.JOINT_STATE.encode(state[0], state[1], stamp_ns)
    assert deserialize_message(encoded, JointState) == reference


def test_equal_inputs_give_equal_bytes() -> None:
    motion = _motion(4)
    assert wire.MOTION.encode(motion, 5) == wire.MOTION.encode(motion.copy(), 5)


def test_non_finite_values_pass_the_codec_and_are_refused_by_the_reader() -> None:
    motion = _motion(5)
    motion[1, 1] = np.nan
    data = wire.MOTION.encode(motion, 7)
    out = np.empty((3, 2))
    assert wire.MOTION.decode(data, out) == 7
    assert np.isnan(out[1, 1])
    stamp_ns, problem = wire_io.motion_from_cdr(data, out)
    assert stamp_ns == 7
    assert "non-finite" in problem
    assert np.isnan(out).all()


def _trajectory(motion: np.ndarray, stamp_ns: int) -> JointTrajectory:
    return convert.joint_trajectory_to_msg(motion[0], motion[1], motion[2], stamp_ns)


def _variants() -> dict[str, JointTrajectory]:
    motion = _motion(6)
    variants = {}
    msg = _trajectory(motion, 9)
    msg.joint_names = list(reversed(topics.JOINT_NAMES))
    variants["reversed joints"] = msg
    msg = _trajectory(motion, 9)
    msg.header.frame_id = "world"
    variants["other frame"] = msg
    msg = _trajectory(motion, 9)
    msg.points = [msg.points[0], JointTrajectoryPoint()]
    variants["two points"] = msg
    msg = _trajectory(motion, 9)
    msg.points[0].effort = [1.0, 2.0]
    variants["effort"] = msg
    msg = _trajectory(motion, 9)
    msg.points[0].time_from_start.nanosec = 5
    variants["time from start"] = msg
    msg = _trajectory(motion, 9)
    msg.points[0].velocities = [1.0]
    variants["one velocity"] = msg
    return variants


@pytest.mark.parametrize("name", sorted(_variants()))
def test_other_layouts_fall_back_to_the_general_path(name: str) -> None:
    msg = _variants()[name]
    data = serialize_message(msg)
    out = np.empty((3, 2))
    assert wire.MOTION.decode(data, out) is None
    stamp_ns, problem = wire_io.motion_from_cdr(data, out)
    assert stamp_ns == 9
    try:
        expected = convert.joint_trajectory_from_msg(msg)
    except DataError as exc:
        assert problem == str(exc)
        assert np.isnan(out).all()
    else:
        assert problem == ""
        np.testing.assert_array_equal(out, expected)


def test_big_endian_and_truncated_bytes_are_not_the_fast_layout() -> None:
    data = wire.MOTION.encode(_motion(7), 11)
    out = np.empty((3, 2))
    assert wire.MOTION.decode(b"\x00\x00" + data[2:], out) is None
    assert wire.MOTION.decode(data[:-1], out) is None
    assert wire.MOTION.decode(data + bytes(16), out) is None


def test_invalid_nanosec_is_a_problem_not_a_crash() -> None:
    msg = _trajectory(_motion(8), 0)
    msg.header.stamp.nanosec = 1_500_000_000
    out = np.empty((3, 2))
    stamp_ns, problem = wire_io.motion_from_cdr(serialize_message(msg), out)
    assert stamp_ns is None
    assert "nanosec" in problem
    wrench = convert.wrench_to_msg(np.ones(6), 0)
    wrench.header.stamp.nanosec = 2_000_000_000
    stamp_ns, problem = wire_io.wrench_from_cdr(serialize_message(wrench), np.empty(6))
    assert stamp_ns is None
    assert "nanosec" in problem


def test_wrench_in_another_frame_is_refused_by_the_general_path() -> None:
    msg = convert.wrench_to_msg(np.ones(6), 3, frame_id="world")
    out = np.empty(6)
    stamp_ns, problem = wire_io.wrench_from_cdr(serialize_message(msg), out)
    assert stamp_ns == 3
    assert "balance" in problem
    assert np.isnan(out).all()


def test_encode_refuses_out_of_range_stamps_and_wrong_shapes() -> None:
    with pytest.raises(DataError, match="stamp_ns"):
        wire.MOTION.encode(np.zeros((3, 2)), -1)
    with pytest.raises(DataError, match="stamp_ns"):
        wire.WRENCH.encode(np.zeros(6), 2**31 * 10**9)
    with pytest.raises(DataError, match=r"\(3, 2\)"):
        wire.MOTION.encode(np.zeros((2, 2)), 0)
    with pytest.raises(DataError, match="6-vector"):
        wire.WRENCH.encode(np.zeros(5), 0)
