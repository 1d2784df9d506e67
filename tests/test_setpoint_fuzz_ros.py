"""Randomized garbage (fixed seeds) at the live setpoint publisher's ``/model/target`` input.

A real setpoint publisher process gets, one at a time, targets drawn from a mix of plausible
motion, steps, huge values, NaN and Inf components, exponentially growing (diverging-model)
ramps, repeated stale targets and malformed messages. Whenever the envelope guard has tripped,
the test lets it brake for two targets and commands ``track`` again, so the guard is hit again
and again from moving and braking states and the generator's own clamping is exercised. Every
published setpoint is checked: inside the stroke, velocity and acceleration limits,
finite-difference jerk within the limit between consecutive setpoints, and a jerk-limited stop
from it that stays in the stroke. The node must answer every target and report the envelope
guard on /diagnostics.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from msgs_py import convert, qos, topics
from ros_nodes import names
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.setpoints import ENVELOPE_RTOL
from sim_core.loop.stop import stop_range, stop_segments
from tests.test_faults import FaultNodes

pytestmark = pytest.mark.ros

SEEDS = (11, 12, 13)
N_TARGETS = 600
BRAKE_TARGETS = 2
"""Targets answered while braking before the test commands ``track`` again."""
PERIOD_S = 0.001
LIMITS = (AxisLimits.heave_default(), AxisLimits.pitch_default())


def garbage(rng: np.random.Generator, k: int, state: dict[str, Any]) -> tuple[Any, ...] | None:
    """One target ``(positions, velocities, accelerations)``, or None for a malformed message."""
    kind = state.setdefault("kind", "smooth")
    if k >= state.get("k_next", 0):  # a new kind of garbage for 10 to 200 targets
        state["kind"] = kind = str(
            rng.choice(
                ["smooth", "step", "edge", "huge", "nonfinite", "diverging", "stale", "malformed"]
            )
        )
        state["k0"] = k
        state["k_next"] = k + int(rng.integers(10, 200))
        state.pop("stale", None)
        state["edge"] = rng.uniform(0.9, 1.6, 2) * rng.choice([-1, 1], 2)
    stroke = np.array([LIMITS[0].stroke_max, LIMITS[1].stroke_max])
    t = k * PERIOD_S
    if kind == "smooth":
        w = 2 * math.pi * 3.0
        p = 0.5 * stroke * math.sin(w * t)
        return p, 0.5 * stroke * w * math.cos(w * t), -0.5 * stroke * w * w * math.sin(w * t)
    if kind == "step":
        return rng.uniform(-2, 2, 2) * stroke, rng.uniform(-5, 5, 2), rng.uniform(-300, 300, 2)
    if kind == "edge":  # towards or beyond a stroke end, still moving
        edge = state["edge"] * stroke
        return edge, np.sign(edge) * rng.uniform(0, 1.2, 2), np.zeros(2)
    if kind == "huge":
        scale = 10.0 ** rng.integers(3, 300)
        return rng.choice([-1, 1], 2) * scale, rng.normal(size=2) * scale, np.zeros(2)
    if kind == "nonfinite":
        values = rng.normal(size=(3, 2)) * 0.01
        values[rng.integers(3), rng.integers(2)] = rng.choice([math.nan, math.inf, -math.inf])
        return values[0], values[1], values[2]
    if kind == "diverging":
        grow = 0.001 * math.exp(0.4 * (k - state["k0"]))
        return np.array([grow, -grow]), np.array([grow * 400, grow * 400]), np.full(2, grow * 1e5)
    if kind == "stale":
        state.setdefault("stale", (rng.uniform(-1, 1, 2) * stroke, np.zeros(2), np.zeros(2)))
        return state["stale"]
    return None


def _malformed(rng: np.random.Generator) -> Any:
    from trajectory_msgs.msg import JointTrajectory

    msg = convert.joint_trajectory_to_msg([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], 0)
    if rng.integers(2):
        msg.joint_names = ["pitch", "heave", "roll"]
    else:
        msg = JointTrajectory()
        msg.joint_names = ["heave", "pitch"]
    return msg


def check_setpoints(rows: np.ndarray) -> None:
    """rows: (n, 6) = p(2), v(2), a(2) in publication order."""
    for i, lim in enumerate(LIMITS):
        p, v, a = rows[:, i], rows[:, 2 + i], rows[:, 4 + i]
        assert np.all(np.isfinite(rows)), "non-finite setpoint"
        bad = np.flatnonzero((p < lim.stroke_min) | (p > lim.stroke_max))
        assert not bad.size, f"axis {i}: setpoint {bad[0]} at {p[bad[0]]} outside the stroke"
        assert np.max(np.abs(v)) <= lim.max_velocity, f"axis {i}: velocity {np.max(np.abs(v))}"
        assert np.max(np.abs(a)) <= lim.max_acceleration, f"axis {i}: accel {np.max(np.abs(a))}"
        jerk = np.abs(np.diff(a)) / PERIOD_S
        worst = int(np.argmax(jerk))
        assert jerk[worst] <= lim.max_jerk * (1 + ENVELOPE_RTOL), (
            f"axis {i}: jerk {jerk[worst]} between setpoints {worst} and {worst + 1}"
        )
        margin = 1e-9 * (lim.stroke_max - lim.stroke_min)
        for k in range(len(rows)):
            lo, hi = stop_range(
                p[k], v[k], a[k], stop_segments(v[k], a[k], lim.max_acceleration, lim.max_jerk)
            )
            assert lim.stroke_min - margin <= lo and hi <= lim.stroke_max + margin, (
                f"axis {i}: the stop from setpoint {k} reaches [{lo}, {hi}]"
            )


@pytest.mark.timeout(180)
def test_garbage_targets_never_leave_the_envelope(tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    nodes = FaultNodes(tmp_path)
    received: list[np.ndarray] = []
    status: dict[str, Any] = {"guard_reports": 0}
    try:
        nodes.start([names.SETPOINT], {names.SETPOINT: {"guard.target_timeout_s": 120.0}})
        nodes.wait_for_nodes([names.SETPOINT])
        node = nodes.observer()

        def on_setpoint(msg: JointTrajectory) -> None:
            received.append(convert.joint_trajectory_from_msg(msg).reshape(-1).copy())

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for entry in msg.status:
                if entry.name == names.SETPOINT:
                    record = convert.diagnostic_from_msg(entry)
                    status.update(record.values)
                    if "envelope guard" in record.message:
                        status["guard_reports"] += 1

        control = qos.to_rclpy(qos.control_qos("realtime"))  # the node runs on the realtime clock
        node.create_subscription(JointTrajectory, topics.PLATFORM_SETPOINT, on_setpoint, control)
        node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, qos.to_rclpy(qos.DIAGNOSTICS)
        )
        targets = node.create_publisher(JointTrajectory, topics.MODEL_TARGET, control)
        commands = node.create_publisher(
            String, topics.SETPOINT_COMMAND, qos.to_rclpy(qos.qos_for(topics.SETPOINT_COMMAND))
        )
        nodes.wait_for(
            lambda: targets.get_subscription_count() > 0 and "mode" in status, 30.0, "the node"
        )

        def track() -> None:
            msg = String()
            msg.data = "track"
            commands.publish(msg)
            nodes.wait_for(
                lambda: status.get("command") == "track" and status.get("fault") == "",
                10.0,
                "tracking after the track command",
            )

        sent = 0
        for seed in SEEDS:
            rng = np.random.default_rng(seed)
            state: dict[str, Any] = {}
            braked = 0
            for k in range(N_TARGETS):
                braked = braked + 1 if status.get("fault") else 0
                if k == 0 or braked > BRAKE_TARGETS:
                    track()
                    braked = 0
                target = garbage(rng, k, state)
                if target is None:
                    msg = _malformed(rng)
                else:
                    msg = JointTrajectory()
                    positions, velocities, accelerations = (np.asarray(x) for x in target)
                    msg.joint_names = list(topics.JOINT_NAMES)
                    point = JointTrajectoryPoint()
                    point.positions = [float(x) for x in positions]
                    point.velocities = [float(x) for x in velocities]
                    point.accelerations = [float(x) for x in accelerations]
                    msg.points = [point]
                convert.stamp_ns_to_time(sent * 1_000_000, msg.header.stamp)
                targets.publish(msg)
                sent += 1
                nodes.wait_for(lambda n=sent: len(received) >= n, 10.0, f"setpoint {sent}")
    finally:
        nodes.close()
    assert len(received) == sent, f"{len(received)} setpoints for {sent} targets"
    check_setpoints(np.array(received))
    assert status["guard_reports"] >= len(SEEDS), status
    assert int(status["bad_targets"]) > 0, status
