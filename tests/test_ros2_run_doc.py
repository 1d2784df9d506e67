"""docs/ros2_run.md followed as written: the "On one machine" commands start a realtime loop by
hand that runs under real-time scheduling, starts, runs and stops ``done``.

The ``ros2 run hybrid_tunnel EXE ARGS`` lines run as ``python -m MODULE ARGS`` (the doc's own
table maps one to the other; the ROS 2 CLI is not installable here), in a directory holding the
user's ``my_run.yaml``: here the default run without excitation on an ideal platform, so the run
does not depend on this shared machine's load (the loop's physics is tested in lockstep). The
``ros2 service call`` lines are the supervisor's Trigger services, repeated as the doc says.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from msgs_py import qos, topics
from msgs_py.bag.reader import read_bag
from ros_nodes import launcher, names
from tests.ros_harness import NodeSet, quiet_config_data

pytestmark = pytest.mark.ros

DOC = Path(__file__).resolve().parent.parent / "docs" / "ros2_run.md"
SETPOINT = topics.PLATFORM_SETPOINT
LOOP_NODES = (names.LOAD_SOURCE, names.MODEL, names.SETPOINT, names.PLATFORM)


def _section(text: str, title: str) -> str:
    start = text.index(f"## {title}")
    following = text.find("\n## ", start + 1)
    return text[start : following if following > 0 else None]


def _doc_commands() -> tuple[list[tuple[str, list[str]]], list[str]]:
    """(module, arguments) of each ``ros2 run`` line, and the services called, in order."""
    text = DOC.read_text(encoding="utf-8")
    modules = dict(re.findall(r"\| `(\w+)` \| `[\w-]+` \| `python -m ([\w.]+)` \|", text))
    block = _section(text, "On one machine").split("```sh", 1)[1].split("```", 1)[0]
    runs, services = [], []
    for line in block.splitlines():
        words = shlex.split(line, comments=True)
        if words[:3] == ["ros2", "run", "hybrid_tunnel"]:
            args = [w for w in words[4:] if w != "&"]
            runs.append((modules[words[3]], args))
        elif words[:3] == ["ros2", "service", "call"]:
            assert words[3:] in (
                [topics.SUPERVISOR_START, "std_srvs/srv/Trigger"],
                [topics.SUPERVISOR_STOP, "std_srvs/srv/Trigger"],
            ), words
            services.append(words[3])
    return runs, services


def _my_run(work: Path) -> None:
    data = quiet_config_data()
    (work / "my_run.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")


def test_hand_started_realtime_run_of_the_doc(tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import String

    runs, services = _doc_commands()
    assert services == [topics.SUPERVISOR_START, topics.SUPERVISOR_STOP], services
    _my_run(tmp_path)
    nodes = NodeSet(tmp_path)
    started = []
    try:
        for module, args in runs:
            name = next(n for n, m in names.MODULES.items() if m == module)
            log_path = tmp_path / f"{name}.log"
            with log_path.open("wb") as log:
                popen = subprocess.Popen(
                    [sys.executable, "-m", module, *args],
                    cwd=tmp_path,
                    stdin=subprocess.DEVNULL,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    env=nodes.env,
                    start_new_session=True,
                )
            nodes.processes[name] = launcher.NodeProcess(name, popen, log_path)
            started.append(name)
        state = nodes.subscribe_latest(String, topics.SUPERVISOR_STATE, qos.to_rclpy(qos.LATCHED))
        recorded = {"n": 0}  # the recorder's message count (its diagnostics, reliable)

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                if status.name == names.RECORDER:
                    values = {kv.key: kv.value for kv in status.values}
                    recorded["n"] = int(values.get("messages", "0") or 0)

        nodes.observer().create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, qos.to_rclpy(qos.DIAGNOSTICS)
        )
        nodes.wait_for_nodes(started, timeout_s=120.0)
        answers: list[tuple[bool, str]] = []

        def start() -> bool:
            answers.append(nodes.call_trigger(services[0]))
            return answers[-1][0]

        nodes.wait_for(start, 90.0, f"the start to be taken (answers: {answers[-3:]})")
        nodes.wait_for(lambda: state.get("msg") and state["msg"].data == names.RUNNING, 30.0, "run")
        # five control topics at 1 kHz: 5000 messages are about 1 s of loop
        nodes.wait_for(lambda: recorded["n"] >= 5000, 60.0, "1 s of loop recorded")
        assert state["msg"].data == names.RUNNING, [nodes.log(n)[-600:] for n in started]
        ok, message = nodes.call_trigger(services[1])
        assert ok, message
        nodes.wait_for(lambda: state["msg"].data == names.DONE, 30.0, "done after the stop")
    finally:
        nodes.close()
    for name in started:
        log = nodes.log(name)
        assert nodes.processes[name].returncode == 0, f"{name}: {log[-1500:]}"
        if name in LOOP_NODES:  # the loop under SCHED_FIFO, as the launcher puts it
            assert "real-time scheduling: SCHED_FIFO" in log, f"{name}: {log[-1500:]}"
    setpoints = [r for r in read_bag(tmp_path / "runs" / "manual") if r.topic == SETPOINT]
    assert len(setpoints) >= 1000, len(setpoints)
