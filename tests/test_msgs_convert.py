"""Round trips numpy <-> messages, convention checks, and msgs_py's independence from rclpy."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectoryPoint

from msgs_py import convert, qos, topics
from sim_core.errors import DataError

REPO = Path(__file__).resolve().parents[1]
RNG_SEED = 20240601


def _ros_env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = "94"
    env["PYTHONPATH"] = str(REPO)
    return env


def _run_python(code: str) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh interpreter with the ROS environment (bounded)."""
    return subprocess.run(
        [sys.executable, "-c", code],
        env=_ros_env(),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_importing_msgs_py_does_not_import_rclpy() -> None:
    code = (
        "import sys\n"
        "import msgs_py, msgs_py.topics, msgs_py.qos, msgs_py.convert, msgs_py.schemas\n"
        "import msgs_py.bag.writer, msgs_py.bag.reader, msgs_py.wire\n"
        "msgs_py.convert.wrench_to_msg([1, 2, 3, 4, 5, 6], 7)\n"
        "loaded = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))\n"
        "print(','.join(loaded))\n"
    )
    result = _run_python(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "", f"importing msgs_py loaded rclpy modules: {result.stdout}"


@pytest.mark.parametrize(
    "stamp_ns", [0, 1, 999_999_999, 1_000_000_000, 1_734_000_000_123_456_789, (2**31) * 10**9 - 1]
)
def test_stamp_round_trip_is_exact(stamp_ns: int) -> None:
    time = convert.stamp_ns_to_time(stamp_ns)
    assert 0 <= time.nanosec < 10**9
    assert convert.time_to_stamp_ns(time) == stamp_ns


@pytest.mark.parametrize("stamp_ns", [-1, (2**31) * 10**9])
def test_stamp_out_of_ros_time_range_is_rejected(stamp_ns: int) -> None:
    with pytest.raises(DataError, match="stamp_ns"):
        convert.stamp_ns_to_time(stamp_ns)


def test_wrench_round_trip_is_exact_and_reuses_message() -> None:
    rng = np.random.default_rng(RNG_SEED)
    message = None
    for _ in range(20):
        wrench = rng.normal(scale=50.0, size=6)
        stamp_ns = int(rng.integers(0, 2**60))
        out = convert.wrench_to_msg(wrench, stamp_ns, out=message)
        if message is not None:
            assert out is message
        message = out
        assert message.header.frame_id == topics.BALANCE_FRAME
        assert convert.header_stamp_ns(message) == stamp_ns
        np.testing.assert_array_equal(convert.wrench_from_msg(message), wrench)
    buffer = np.empty(6)
    assert convert.wrench_from_msg(message, out=buffer) is buffer


def test_wrench_component_order() -> None:
    message = convert.wrench_to_msg([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 0)
    assert (message.wrench.force.x, message.wrench.force.y, message.wrench.force.z) == (1, 2, 3)
    assert (message.wrench.torque.x, message.wrench.torque.y, message.wrench.torque.z) == (4, 5, 6)


def test_wrench_in_wrong_frame_or_shape_is_rejected() -> None:
    message = convert.wrench_to_msg(np.zeros(6), 0, frame_id="sensor")
    with pytest.raises(DataError, match="'balance'"):
        convert.wrench_from_msg(message)
    np.testing.assert_array_equal(convert.wrench_from_msg(message, frame_id=None), np.zeros(6))
    with pytest.raises(DataError, match="6-vector"):
        convert.wrench_to_msg(np.zeros(5), 0)


def test_joint_trajectory_round_trip_is_exact_and_in_place() -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    message = None
    positions_array = None
    for _ in range(20):
        motion = rng.normal(size=(3, 2))
        stamp_ns = int(rng.integers(0, 2**60))
        out = convert.joint_trajectory_to_msg(*motion, stamp_ns, out=message)
        if message is not None:
            assert out is message
            assert out.points[0].positions is positions_array, "positions not filled in place"
        message = out
        positions_array = message.points[0].positions
        assert list(message.joint_names) == ["heave", "pitch"]
        assert len(message.points) == 1
        assert convert.header_stamp_ns(message) == stamp_ns
        np.testing.assert_array_equal(convert.joint_trajectory_from_msg(message), motion)
    buffer = np.empty((3, 2))
    assert convert.joint_trajectory_from_msg(message, out=buffer) is buffer


@pytest.mark.parametrize(
    "names", [["pitch", "heave"], ["heave"], ["heave", "pitch", "roll"], ["Heave", "pitch"]]
)
def test_joint_trajectory_with_wrong_joint_names_is_rejected(names: list[str]) -> None:
    message = convert.joint_trajectory_to_msg([0, 0], [0, 0], [0, 0], 0)
    message.joint_names = names
    with pytest.raises(DataError, match=r"expected joint names \['heave', 'pitch'\] in that order"):
        convert.joint_trajectory_from_msg(message)


def test_joint_trajectory_structure_is_checked() -> None:
    message = convert.joint_trajectory_to_msg([1, 2], [3, 4], [5, 6], 0)
    message.points.append(JointTrajectoryPoint())
    with pytest.raises(DataError, match="exactly 1 point, got 2"):
        convert.joint_trajectory_from_msg(message)
    message = convert.joint_trajectory_to_msg([1, 2], [3, 4], [5, 6], 0)
    message.points[0].accelerations = []
    with pytest.raises(DataError, match="accelerations"):
        convert.joint_trajectory_from_msg(message)
    message = convert.joint_trajectory_to_msg([1, float("nan")], [3, 4], [5, 6], 0)
    with pytest.raises(DataError, match="non-finite"):
        convert.joint_trajectory_from_msg(message)
    with pytest.raises(DataError, match="2 values"):
        convert.joint_trajectory_to_msg([1, 2, 3], [3, 4], [5, 6], 0)


def test_joint_state_round_trip_and_name_matching() -> None:
    rng = np.random.default_rng(RNG_SEED + 2)
    state = rng.normal(size=(2, 2))
    message = convert.joint_state_to_msg(state[0], state[1], 123)
    assert list(message.name) == ["heave", "pitch"]
    assert len(message.effort) == 0
    np.testing.assert_array_equal(convert.joint_state_from_msg(message), state)
    # standard JointState semantics: matched by name, any order, extra joints ignored
    message.name = ["pitch", "extra", "heave"]
    message.position = [state[0, 1], 9.0, state[0, 0]]
    message.velocity = [state[1, 1], 9.0, state[1, 0]]
    np.testing.assert_array_equal(convert.joint_state_from_msg(message), state)
    message.name = ["pitch", "extra", "roll"]
    with pytest.raises(DataError, match="'heave' exactly once"):
        convert.joint_state_from_msg(message)
    message.name = ["heave", "pitch"]
    message.position = [0.0, 0.0]
    message.velocity = [0.0]
    with pytest.raises(DataError, match="one value per name"):
        convert.joint_state_from_msg(message)


def test_clock_round_trip() -> None:
    assert convert.clock_from_msg(convert.clock_to_msg(1_500_000_001)) == 1_500_000_001


def test_diagnostics_round_trip() -> None:
    status = convert.diagnostic_status(
        convert.DiagnosticLevel.WARN,
        "platform",
        "stroke limit near",
        {"heave_m": 0.125, "count": 3},
        hardware_id="sim",
    )
    array = convert.diagnostic_array([status], 42)
    assert convert.header_stamp_ns(array) == 42
    record = convert.diagnostic_from_msg(array.status[0])
    assert record == convert.DiagnosticRecord(
        convert.DiagnosticLevel.WARN,
        "platform",
        "stroke limit near",
        "sim",
        {"heave_m": "0.125", "count": "3"},
    )
    status.level = bytes([7])
    with pytest.raises(DataError, match=r"0\.\.3"):
        convert.diagnostic_from_msg(status)


def test_every_topic_has_a_type_qos_and_recorded_schema() -> None:
    for name, spec in topics.TOPICS.items():
        assert spec.type_name in topics.RECORDED_TYPES, name
        assert name in qos.TOPIC_QOS, name
    assert topics.JOINT_NAMES == ("heave", "pitch")
    assert qos.deepened(qos.qos_for(topics.BALANCE_WRENCH)).depth == qos.RECORDER_DEPTH
    # realtime control topics are best effort (a reliable writer blocks on a slow reader);
    # lockstep needs every sample: reliable
    for topic in qos.CONTROL_TOPICS:
        assert qos.qos_for(topic, "realtime").reliability == "best_effort", topic
        assert qos.qos_for(topic, "lockstep").reliability == "reliable", topic
        assert qos.deepened(qos.qos_for(topic, "realtime")).reliability == "best_effort", topic
    assert qos.qos_for(topics.SUPERVISOR_STATE, "realtime") == qos.LATCHED
    with pytest.raises(ValueError, match="clock_mode"):
        qos.control_qos("wall")
    assert qos.deepened(qos.qos_for(topics.SUPERVISOR_STATE)).durability == "transient_local"
    with pytest.raises(ValueError, match="depth"):
        qos.QosSpec("reliable", "volatile", 0)


def test_qos_to_rclpy_in_subprocess() -> None:
    code = (
        "from rclpy.qos import DurabilityPolicy, ReliabilityPolicy\n"
        "from msgs_py import qos\n"
        "p = qos.to_rclpy(qos.ROSOUT)\n"
        "assert p.depth == 1000 and p.reliability == ReliabilityPolicy.RELIABLE\n"
        "assert p.durability == DurabilityPolicy.TRANSIENT_LOCAL\n"
        "assert p.lifespan.nanoseconds == 10**10\n"
        "c = qos.to_rclpy(qos.CLOCK)\n"
        "assert c.depth == 1 and c.reliability == ReliabilityPolicy.BEST_EFFORT\n"
        "print('ok')\n"
    )
    result = _run_python(code)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr


def test_supervisor_verdict_round_trip() -> None:
    msg = convert.verdict_to_msg(250_000_000, "brake", "stopping")
    assert convert.verdict_from_msg(msg) == (250_000_000, "brake", "stopping")
    msg.status = []
    with pytest.raises(DataError, match="verdict: expected one status, got 0"):
        convert.verdict_from_msg(msg)
