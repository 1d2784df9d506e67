"""Ctrl-C of a run stops it as a stop does (issue 20: it ended ``stopping``, "estop by
/run_launcher", with 3 cycles of the brake recorded): the platform returns to neutral, the
supervisor ends ``done``, the bag holds the whole stop, the reason says "interrupted (Ctrl-C)",
and the launcher exits 130 (README's exit codes)."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import numpy as np
import pytest

from msgs_py import topics
from msgs_py.bag.reader import is_finished
from ros_nodes import names
from tests.ros_harness import kill_tree, latest_run, start_cli, wait_line

pytestmark = pytest.mark.ros


def test_ctrl_c_of_a_lockstep_run_stops_it_to_neutral_and_records_the_whole_stop(
    tmp_path: Path,
) -> None:
    from ros_nodes.run_report import read_run

    out = tmp_path / "runs"
    # 30 s of simulated time: far longer than the test waits, so the Ctrl-C comes mid-run
    process = start_cli(
        ["run", "feedback", "--clock", "lockstep", "--duration", "30", "--out", str(out)]
    )
    try:
        wait_line(process, "running (", 120.0)
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=120)
    finally:
        kill_tree(process)
    assert process.returncode == 130, output
    run = latest_run(out)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["final_state"] == names.DONE, summary
    assert summary["reason"].startswith("interrupted (Ctrl-C): stop requested"), summary["reason"]
    assert "estop" not in summary["reason"] and summary["interrupted"] is True, summary
    assert set(summary["exit_codes"].values()) == {0}, summary["exit_codes"]
    assert is_finished(run), "the bag was not finalised"
    series = read_run(run)
    states = list(series[topics.SUPERVISOR_STATE]["value"])
    assert states[-2:] == [names.STOPPING, names.DONE], states  # the whole stop is in the bag
    setpoint = np.asarray(series[topics.PLATFORM_SETPOINT]["value"])
    assert np.max(np.abs(setpoint[-1])) <= 1e-9, (
        f"the platform did not return to neutral: {setpoint[-1]}"
    )
    for log in (run / "logs").glob("*.log"):
        text = log.read_text(errors="replace")
        assert "Traceback" not in text and "pybind11" not in text, (log.name, text[-1500:])


def test_an_arm_before_the_nodes_are_ready_is_refused_without_a_warning(tmp_path: Path) -> None:
    """issue 20: a clean run's supervisor.log had 'arm refused' warnings: the launcher's start-up
    retries, refused because a node was still configuring. Such a refusal is information (the
    launcher now waits for the nodes' reports first); a refusal for the run's state still warns."""
    from tests.ros_harness import NodeSet

    nodes = NodeSet(tmp_path)
    try:
        nodes.start([names.SUPERVISOR], {})  # alone: the run's other nodes are not there
        nodes.wait_for_nodes([names.SUPERVISOR])
        ok, message = nodes.call_trigger("/supervisor/arm")
        assert not ok and "nodes not in the graph" in message, message
        nodes.wait_for(lambda: "arm refused" in nodes.log(names.SUPERVISOR), 10.0, "the log")
    finally:
        nodes.close()
    lines = [line for line in nodes.log(names.SUPERVISOR).splitlines() if "arm refused" in line]
    assert lines and all("[INFO]" in line and "not ready yet" in line for line in lines), lines
