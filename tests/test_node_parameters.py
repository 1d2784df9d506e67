"""Node parameters as a ROS 2 user meets them: ``ros2 param set`` between runs and during one,
``ros2 lifecycle`` through every path, start-up errors, and the time base of the log messages.

Real node processes in a private domain; the CLI's services are called with rclpy
(:mod:`tests.ros_services`). Every wait is bounded.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from msgs_py import convert, qos, topics
from ros_nodes import names
from sim_core.run_config import DEFAULT_RUN_CONFIG
from tests.ros_harness import NodeSet, write_profile
from tests.ros_services import (
    describe_parameter,
    get_parameter,
    lifecycle_set,
    lifecycle_state,
    set_parameter,
)

pytestmark = pytest.mark.ros


def _count(nodes: NodeSet, msg_type: Any, topic: str, clock: str = "realtime") -> dict[str, int]:
    box = {"n": 0}

    def seen(_msg: Any) -> None:
        box["n"] += 1

    nodes.observer().create_subscription(
        msg_type, topic, seen, qos.to_rclpy(qos.control_qos(clock))
    )
    return box


def test_tunables_are_set_between_runs_and_refused_while_one_is_armed(tmp_path: Path) -> None:
    run_config = tmp_path / "run.yaml"
    text = DEFAULT_RUN_CONFIG.read_text(encoding="utf-8")
    run_config.write_text(f"{text}\nguard: {{target_timeout_s: 0.9}}\n", encoding="utf-8")
    nodes = NodeSet(tmp_path)
    try:
        nodes.start(
            [names.SUPERVISOR, names.SETPOINT, names.PLATFORM],
            {
                "/**": {"clock_mode": "realtime", "config_file": str(run_config)},
                names.SUPERVISOR: {
                    "required_nodes": [names.PLATFORM],
                    "supervisor": {"heartbeat_timeout_s": 4.0},  # nested, as in docs
                },
            },
        )
        nodes.wait_for_nodes([names.SUPERVISOR, names.SETPOINT, names.PLATFORM])
        # the same section from a run config file and from a params file
        assert get_parameter(nodes, names.SETPOINT, "guard.target_timeout_s") == 0.9
        assert get_parameter(nodes, names.SUPERVISOR, "supervisor.heartbeat_timeout_s") == 4.0
        # idle: a tunable is set, and reads back
        assert set_parameter(nodes, names.SUPERVISOR, "supervisor.heartbeat_timeout_s", 5.0) == (
            True,
            "",
        )
        assert get_parameter(nodes, names.SUPERVISOR, "supervisor.heartbeat_timeout_s") == 5.0
        # ranges on every set: 0 passes rclpy's inclusive range [0, inf]; the schema's > 0 not
        ok, why = set_parameter(nodes, names.SUPERVISOR, "supervisor.heartbeat_timeout_s", 0.0)
        assert not ok and "expected a number > 0 (s)" in why, why
        ok, why = set_parameter(nodes, names.SUPERVISOR, "supervisor.fault_reaction", "sideways")
        assert not ok and "one of 'brake', 'return_to_neutral'" in why, why
        ok, why = set_parameter(nodes, names.PLATFORM, "tracking.tracking_n_consecutive", 0)
        assert not ok and "out of range" in why, why
        # the node's own check: the default envelope needs 0.1 s to stop (test_faults)
        ok, why = set_parameter(nodes, names.SETPOINT, "guard.stopping_time_s", 0.05)
        assert not ok and "needs up to 0.1000 s" in why, why
        # read-only, and says why
        ok, why = set_parameter(nodes, names.SUPERVISOR, "clock_mode", "lockstep")
        assert not ok and "read-only" in why, why
        described = describe_parameter(nodes, names.SUPERVISOR, "clock_mode")
        assert described.read_only and "fixed at start-up" in described.additional_constraints
        assert set_parameter(nodes, names.PLATFORM, "tracking.tracking_error_heave_m", 0.03)[0]
        # rclpy's own use_sim_time: a realtime node never takes sim time
        ok, why = set_parameter(nodes, names.PLATFORM, "use_sim_time", True)
        assert not ok and "realtime clock" in why, why
        assert set_parameter(nodes, names.PLATFORM, "use_sim_time", False)[0]

        answers: list[tuple[bool, str]] = []

        def armed() -> bool:
            answers.append(nodes.call_trigger(topics.SUPERVISOR_ARM))
            return answers[-1][0]

        nodes.wait_for(armed, 30.0, "arming (the platform configured)")
        ok, why = set_parameter(nodes, names.SUPERVISOR, "supervisor.heartbeat_timeout_s", 6.0)
        assert not ok and "a run is armed" in why, why
        assert get_parameter(nodes, names.SUPERVISOR, "supervisor.heartbeat_timeout_s") == 5.0
        # a node off the supervisor sees its latched state
        nodes.wait_for(
            lambda: not set_parameter(nodes, names.SETPOINT, "guard.target_timeout_s", 1.0)[0],
            20.0,
            "the setpoint publisher to refuse while the run is armed",
        )
        ok, why = set_parameter(nodes, names.SETPOINT, "guard.target_timeout_s", 1.0)
        assert "a run is armed" in why, why
        # a managed node refuses while active, takes it again once inactive
        assert lifecycle_set(nodes, names.PLATFORM, "activate")
        ok, why = set_parameter(nodes, names.PLATFORM, "tracking.tracking_error_heave_m", 0.04)
        assert not ok and "active" in why, why
        ok, why = set_parameter(nodes, names.PLATFORM, "use_sim_time", False)
        assert not ok and "active" in why, why
        assert lifecycle_set(nodes, names.PLATFORM, "deactivate")
        assert set_parameter(nodes, names.PLATFORM, "tracking.tracking_error_heave_m", 0.04)[0]
        assert get_parameter(nodes, names.PLATFORM, "tracking.tracking_error_heave_m") == 0.04
    finally:
        nodes.close()
    for name, process in nodes.processes.items():
        assert process.returncode == 0, f"{name} exited {process.returncode}: {nodes.log(name)}"


def test_every_lifecycle_path_through_the_lifecycle_services(tmp_path: Path) -> None:
    """configure (at start-up), activate, deactivate, cleanup, configure again, activate again
    (the data flows through the re-created endpoints), shutdown from inactive and unconfigured."""
    managed = [names.PLATFORM, names.LOAD_SOURCE]
    nodes = NodeSet(tmp_path)
    try:
        nodes.start(managed, {"/**": {"clock_mode": "realtime"}})
        nodes.wait_for_nodes(managed)
        wrenches = _count(nodes, convert.WrenchStamped, topics.BALANCE_WRENCH)
        for node in managed:
            nodes.wait_for(lambda n=node: lifecycle_state(nodes, n) == "inactive", 60.0, node)
        for round_ in ("first", "after configure again"):
            for node in managed:
                assert lifecycle_set(nodes, node, "activate"), (round_, node)
                assert lifecycle_state(nodes, node) == "active"
            before = wrenches["n"]
            nodes.wait_for(lambda b=before: wrenches["n"] > b + 50, 30.0, f"wrenches ({round_})")
            for node in reversed(managed):
                assert lifecycle_set(nodes, node, "deactivate"), (round_, node)
                assert lifecycle_state(nodes, node) == "inactive"
            if round_ == "first":
                for node in managed:
                    assert lifecycle_set(nodes, node, "cleanup"), node
                    assert lifecycle_state(nodes, node) == "unconfigured"
                    assert lifecycle_set(nodes, node, "configure"), nodes.log(node)[-2000:]
                    assert lifecycle_state(nodes, node) == "inactive"
        # a parameter of the reconfigured node is still settable while inactive
        assert set_parameter(nodes, names.LOAD_SOURCE, "faults.nan_wrench_count", 3)[0]
        assert lifecycle_set(nodes, names.LOAD_SOURCE, "shutdown")
        assert lifecycle_set(nodes, names.PLATFORM, "cleanup")
        assert lifecycle_set(nodes, names.PLATFORM, "shutdown")
        for node in managed:
            assert lifecycle_state(nodes, node) == "finalized"
    finally:
        nodes.close()
    for name, process in nodes.processes.items():
        log = nodes.log(name)
        assert process.returncode == 0, f"{name} exited {process.returncode}: {log}"
        assert "Traceback" not in log and "failed" not in log, log[-2000:]


def test_start_up_errors_name_the_node_and_share_the_code_of_their_kind(tmp_path: Path) -> None:
    """A missing bag_path and a missing profile_file are the same kind of error (a required
    parameter not given): both exit 2, the configuration errors' code (README); a managed node's
    configure error says what was wrong, not only that configure failed."""
    nodes = NodeSet(tmp_path)
    failing = [names.RECORDER, names.PROFILE_PLAYER, names.PLATFORM, names.SUPERVISOR]
    try:
        nodes.start(
            failing,
            {
                "/**": {"guard.no_such_tunable": 1.0},  # what a whole run shares: not checked
                names.PLATFORM: {"overrun.overrun_max_late_fraction": 0.0},
                # a misspelt parameter addressed to the node (ROS would ignore it)
                names.SUPERVISOR: {"supervisor": {"heartbeat_timeot_s": 4.0}},
            },
        )
        codes = {node: nodes.wait_exit(node, timeout_s=60.0) for node in failing}
    finally:
        nodes.close()
    assert codes == {node: 2 for node in failing}, codes
    logs = {node: nodes.log(node) for node in failing}
    assert f"{names.RECORDER}: error: parameter bag_path: expected" in logs[names.RECORDER]
    assert (
        f"{names.PROFILE_PLAYER}: error: parameter profile_file: expected"
        in logs[names.PROFILE_PLAYER]
    )
    assert (
        f"{names.PLATFORM}: error: parameter overrun.overrun_max_late_fraction = 0.0"
        in logs[names.PLATFORM]
    ), logs[names.PLATFORM]
    assert (
        f"{names.SUPERVISOR}: error: no such parameter: supervisor.heartbeat_timeot_s (did you "
        "mean supervisor.heartbeat_timeout_s?)" in logs[names.SUPERVISOR]
    ), logs[names.SUPERVISOR]
    for log in logs.values():
        assert "node: error" not in log and "Traceback" not in log, log


def test_platform_fault_messages_tell_run_time(tmp_path: Path) -> None:
    """Realtime, no setpoint publisher: the stale-setpoint watchdog trips
    ``hold.setpoint_timeout_s`` = 0.2 s after activation, so the message's time, in run
    time (since the first tick), is about 0.2 s (less when the first tick came late); steady or
    epoch time would read hundreds of seconds or more."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    nodes = NodeSet(tmp_path)
    errors: list[str] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        errors.extend(
            status.message
            for status in msg.status
            if status.name == names.PLATFORM and status.level == DiagnosticStatus.ERROR
        )

    try:
        nodes.start(
            [names.PLATFORM],
            {"/**": {"clock_mode": "realtime", "hold.setpoint_timeout_s": 0.2}},
        )
        nodes.observer().create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, qos.to_rclpy(qos.DIAGNOSTICS)
        )
        nodes.wait_for(lambda: lifecycle_state(nodes, names.PLATFORM) == "inactive", 60.0, "up")
        assert lifecycle_set(nodes, names.PLATFORM, "activate")
        nodes.wait_for(lambda: bool(errors), 30.0, "the stale-setpoint fault")
    finally:
        nodes.close()
    stale = next((e for e in errors if "stale" in e), errors[0])
    found = re.search(r"at t = ([0-9.]+) s", stale)
    assert found, stale
    # the first tick may come late after activation on a loaded machine: the trip's run time is
    # then a little under the timeout, never above it by more than the wake-up latency
    assert 0.0 <= float(found.group(1)) < 5.0, stale


def test_a_profile_set_between_runs_is_loaded_and_checked(tmp_path: Path) -> None:
    """``profile_file`` settable while idle: a good file is taken, one beyond the envelope is
    refused with the loader's reason. The profile h = A sin^2(w t), w = 2 pi / T, starts with
    h'' = 2 A w^2 = 47.37 m/s^2 for A = 0.15 m, T = 0.5 s, beyond the default 20 m/s^2."""
    first = write_profile(tmp_path / "first.csv")
    second = write_profile(tmp_path / "second.csv", duration_s=0.5)
    beyond = write_profile(tmp_path / "beyond.csv", duration_s=0.5, amplitude_m=0.15)
    nodes = NodeSet(tmp_path)
    try:
        nodes.start([names.PROFILE_PLAYER], {names.PROFILE_PLAYER: {"profile_file": str(first)}})
        nodes.wait_for_nodes([names.PROFILE_PLAYER])
        ok, why = set_parameter(nodes, names.PROFILE_PLAYER, "profile_file", str(beyond))
        assert not ok and "beyond.csv" in why and "47.37" in why, why
        assert "heave max_acceleration" in why, why
        assert set_parameter(nodes, names.PROFILE_PLAYER, "profile_file", str(second)) == (True, "")
        assert get_parameter(nodes, names.PROFILE_PLAYER, "profile_file") == str(second)
    finally:
        nodes.close()
    log = nodes.log(names.PROFILE_PLAYER)
    assert nodes.processes[names.PROFILE_PLAYER].returncode == 0, log
