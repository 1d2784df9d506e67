"""Whole runs on ROS: the supervisor's services and refusals, a short realtime run of each mode,
clean shutdown on SIGINT/SIGTERM, and lockstep determinism (and equality with the offline loop)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from msgs_py import qos, topics
from msgs_py.bag.reader import control_payloads, is_finished
from ros_nodes import names
from tests.ros_harness import (
    NodeSet,
    kill_tree,
    latest_run,
    quiet_config_data,
    run_cli,
    start_cli,
    wait_line,
    write_profile,
)

pytestmark = pytest.mark.ros

FEEDBACK_REALTIME = names.required_nodes("feedback", "realtime")


def _summary(bag: Path) -> dict:
    return json.loads((bag / "summary.json").read_text())


def test_services_and_refusals(tmp_path: Path) -> None:
    from std_msgs.msg import String

    nodes = NodeSet(tmp_path)
    try:
        params = {
            "/**": {"clock_mode": "realtime"},
            names.RECORDER: {"bag_path": str(tmp_path / "bag")},
        }
        without_model = [n for n in FEEDBACK_REALTIME if n != names.MODEL]
        nodes.start(without_model, params)
        nodes.wait_for_nodes(without_model)
        ok, message = nodes.call_trigger(topics.SUPERVISOR_START)
        assert not ok and names.MODEL in message, message
        ok, message = nodes.call_trigger(topics.SUPERVISOR_STOP)
        assert not ok and "nothing is running" in message, message
        nodes.start([names.MODEL], params)
        nodes.wait_for_nodes([names.MODEL])
        state = nodes.subscribe_latest(String, topics.SUPERVISOR_STATE, qos.to_rclpy(qos.LATCHED))
        answers: list[tuple[bool, str]] = []

        def armed() -> bool:
            answers.append(nodes.call_trigger(topics.SUPERVISOR_ARM))
            return answers[-1][0]

        nodes.wait_for(armed, 30.0, "arming (every node configured)")
        ok, message = nodes.call_trigger(topics.SUPERVISOR_START)
        assert ok, message
        nodes.wait_for(
            lambda: "msg" in state and state["msg"].data == names.RUNNING, 20.0, "running"
        )
        ok, message = nodes.call_trigger(topics.SUPERVISOR_START)
        assert not ok and "already running" in message, message
        ok, message = nodes.call_trigger(topics.SUPERVISOR_ESTOP)
        assert ok, message
        nodes.wait_for(lambda: state["msg"].data == names.ESTOPPED, 20.0, "estopped after estop")
        ok, message = nodes.call_trigger(topics.SUPERVISOR_START)
        assert not ok and "ended" in message, message
    finally:
        nodes.close()
    for name, process in nodes.processes.items():
        assert process.returncode == 0, f"{name} exited {process.returncode}: {nodes.log(name)}"
        # A clean exit frees everything: nanobind (ruckig) reports objects alive at shutdown.
        assert "leaked" not in nodes.log(name), nodes.log(name)[-800:]


def _quiet_config(tmp_path: Path) -> Path:
    """The default run without excitation, on an ideal platform: a realtime run then checks the
    plumbing and timing. (With the gust, realtime feedback on this shared machine has tens of ms
    of latency, beyond the loop's ~3 ms stability margin, and the envelope guard rightly faults
    it; the loop's physics is checked in lockstep against simulate_hybrid below.)"""
    path = tmp_path / "quiet.yaml"
    data = quiet_config_data()
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


@pytest.mark.parametrize("mode", ["feedback", "feedforward"])
def test_short_realtime_run(tmp_path: Path, mode: str) -> None:
    out = tmp_path / "runs"
    args = ["run", mode, "--duration", "1", "--out", str(out)]
    if mode == "feedback":
        args += ["--config", str(_quiet_config(tmp_path))]
    if mode == "feedforward":
        args += ["--profile", str(write_profile(tmp_path / "profile.csv", duration_s=0.8))]
    result = run_cli(args)
    assert result.returncode == 0, result.stdout + result.stderr
    bag = latest_run(out)
    summary = _summary(bag)
    assert summary["final_state"] == names.DONE
    assert set(summary["exit_codes"].values()) == {0}, summary["exit_codes"]
    assert summary["bag_finalised"] and is_finished(bag)
    assert summary["cycles"] > 100
    assert summary["latency_balance_stamp_to_setpoint_publish"]["p50_us"] > 0
    for plot in ("motion.png", "loads.png", "timing.png"):
        assert (bag / plot).stat().st_size > 1000
    assert "loop rate" in result.stdout and bag.name in result.stdout


def _offline_hybrid(tmp_path: Path, duration_s: float) -> dict[str, np.ndarray]:
    """simulate_hybrid in a child process with one BLAS thread (a threaded BLAS is very slow)."""
    out = tmp_path / "offline.npz"
    code = (
        "import sys, numpy as np\n"
        "from sim_core.run_config import load_run_config, with_changes\n"
        "from sim_core.studies.simulation import simulate_hybrid\n"
        f"c = with_changes(load_run_config(), loop={{'duration_s': {duration_s}}})\n"
        "r = simulate_hybrid(c)\n"
        "np.savez(sys.argv[1], **r.columns)\n"
    )
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    subprocess.run([sys.executable, "-c", code, str(out)], env=env, check=True, timeout=300)
    with np.load(out) as data:
        return {key: data[key] for key in data.files}


def test_lockstep_is_deterministic_and_matches_offline_loop(tmp_path: Path) -> None:
    from ros_nodes.run_report import read_run

    duration_s = 0.4  # the default gust ends at 0.3 s; simulate_hybrid wants the whole gust
    outs = [tmp_path / "first", tmp_path / "second"]
    for out in outs:
        result = run_cli(
            [
                "run",
                "feedback",
                "--clock",
                "lockstep",
                "--duration",
                str(duration_s),
                "--out",
                str(out),
            ]
        )
        assert result.returncode == 0, result.stdout + result.stderr
        assert _summary(latest_run(out))["cycles"] == round(duration_s / 1e-3)
    bags = [latest_run(out) for out in outs]
    first, second = (control_payloads(bag) for bag in bags)
    for topic in qos.CONTROL_TOPICS:
        assert len(first[topic]) == round(duration_s / 1e-3), topic
        assert first[topic] == second[topic], f"{topic}: payloads differ between lockstep runs"
    offline = _offline_hybrid(tmp_path, duration_s)
    series = read_run(bags[0])
    measured = np.array(series[topics.PLATFORM_MEASURED]["value"])
    wrench = np.array(series[topics.BALANCE_WRENCH]["value"])
    setpoint = np.array(series[topics.PLATFORM_SETPOINT]["value"])
    for name, ros, reference in (
        ("heave_m", measured[:, 0], offline["heave_m"]),
        ("pitch_rad", measured[:, 1], offline["pitch_rad"]),
        ("moment_x_nm", wrench[:, 1], offline["moment_x_nm"]),
        ("setpoint_heave_m", setpoint[:, 0], offline["setpoint_heave_m"]),
    ):
        scale = max(float(np.max(np.abs(reference))), 1e-12)
        error = float(np.max(np.abs(ros - reference))) / scale
        assert error <= 1e-6, (
            f"{name}: lockstep ROS run differs from simulate_hybrid by {error:.3g} relative"
        )


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_nodes_exit_cleanly_and_finalise_the_bag(tmp_path: Path, sig: int) -> None:
    nodes = NodeSet(tmp_path)
    bag = tmp_path / "bag"
    try:
        started = [names.RECORDER, names.PLATFORM, names.SUPERVISOR]
        nodes.start(started, {names.RECORDER: {"bag_path": str(bag)}})
        nodes.wait_for_nodes(started)
        nodes.wait_for((bag / "metadata.yaml").is_file, 10.0, "the bag")
        for name in started:
            nodes.signal(name, sig)
        codes = {name: nodes.wait_exit(name) for name in started}
    finally:
        nodes.close()
    assert codes == dict.fromkeys(started, 0), {n: nodes.log(n)[-800:] for n in started}
    assert is_finished(bag), nodes.log(names.RECORDER)


def test_a_node_killed_for_not_exiting_leaves_its_stacks_in_its_log(tmp_path: Path) -> None:
    """The launcher's SIGKILL of a node that did not exit in time is preceded by a stack dump
    (faulthandler on ros_nodes.names.STACK_DUMP_SIGNAL): a hang must leave where it hung."""
    from ros_nodes import launcher

    nodes = NodeSet(tmp_path)
    try:
        nodes.start([names.SUPERVISOR], {})
        nodes.wait_for_nodes([names.SUPERVISOR])
        code = launcher.kill_with_stack_dump(nodes.processes[names.SUPERVISOR].popen)
    finally:
        nodes.close()
    log = nodes.log(names.SUPERVISOR)
    assert code == -signal.SIGKILL, (code, log[-800:])
    assert "Current thread" in log or "Thread 0x" in log, log[-800:]
    # the main thread inside ros_nodes.base.main: spinning, or still settling its start-up
    assert "ros_nodes/base.py" in log, log[-800:]


def _start_quiet_run(tmp_path: Path, out: Path) -> subprocess.Popen[str]:
    """A 60 s realtime feedback run of the quiet config through the CLI, its run under ``out``."""
    quiet = str(_quiet_config(tmp_path))
    return start_cli(["run", "feedback", "--duration", "60", "--config", quiet, "--out", str(out)])


def test_launcher_ctrl_c_shuts_down_cleanly(tmp_path: Path) -> None:
    out = tmp_path / "runs"
    process = _start_quiet_run(tmp_path, out)
    try:
        wait_line(process, "running (", 120.0)
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=90)
    finally:
        kill_tree(process)
    assert process.returncode == 130, output
    bag = latest_run(out)
    summary = _summary(bag)
    assert set(summary["exit_codes"].values()) == {0}, summary["exit_codes"]
    assert summary["bag_finalised"] and is_finished(bag)


def test_launcher_reports_a_node_that_dies_and_the_supervisor_faults(tmp_path: Path) -> None:
    out = tmp_path / "runs"
    process = _start_quiet_run(tmp_path, out)
    try:
        wait_line(process, "running (", 120.0)
        found = subprocess.run(
            ["pgrep", "-P", str(process.pid), "-f", "ros_nodes.nodes.load_source"],
            capture_output=True,
            text=True,
            check=False,
        )
        pids = [int(p) for p in found.stdout.split()]
        assert len(pids) == 1, found
        os.kill(pids[0], signal.SIGKILL)
        output, _ = process.communicate(timeout=120)
    finally:
        kill_tree(process)
    assert process.returncode == 1, output
    assert "load_source" in output and "exit code -9" in output, output
    bag = latest_run(out)
    summary = _summary(bag)
    assert summary["final_state"] == names.FAULT, summary
    assert summary["bag_finalised"] and is_finished(bag)
