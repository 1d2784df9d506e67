"""A node stops cleanly on SIGINT or SIGTERM, however many arrive and whenever they arrive.

A terminal's Ctrl-C and the launcher's stop both reach a node, PR_SET_PDEATHSIG adds a SIGTERM:
a node gets several stop signals, some during its tear-down. Before :class:`ros_nodes.base.
StopSignals`, the second one raised ``KeyboardInterrupt`` in the tear-down (rclpy chains to
Python's handler) or killed the process (rclpy restores the default handler), and rclpy's
signal thread raced the tear-down (a freed guard condition triggered: SIGSEGV). The recorder is
the node that loses most: its ``close()`` finalises the bag.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import yaml

from msgs_py.bag.reader import is_finished
from ros_nodes import launcher
from tests.ros_harness import TEST_DOMAINS

SIGNAL_INTERVAL_S = 0.001


def _start_recorder(tmp_path: Path) -> tuple[launcher.NodeProcess, Path, launcher.DomainLease]:
    bag = tmp_path / "bag"
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"recorder": {"ros__parameters": {"bag_path": str(bag)}}}))
    lease = launcher.reserve_domain_id(None, *TEST_DOMAINS)
    env = launcher.node_environment(lease.domain_id)
    node = launcher.start_node("recorder", params, env, tmp_path, keep_fds=lease.fds)
    deadline = time.monotonic() + 60.0
    while "recording" not in (node.log_path.read_text() if node.log_path.exists() else ""):
        assert node.popen.poll() is None, node.log_path.read_text()
        assert time.monotonic() < deadline, "the recorder did not start in 60 s"
        time.sleep(0.05)
    return node, bag, lease


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    "signals",
    [(signal.SIGINT,), (signal.SIGTERM,), (signal.SIGINT, signal.SIGTERM)],
    ids=["sigint", "sigterm", "both"],
)
def test_a_stream_of_stop_signals_is_one_clean_stop(tmp_path, signals):
    """Stop signals every millisecond until the node has exited: exit 0, the bag finalised."""
    node, bag, lease = _start_recorder(tmp_path)
    try:
        sent = 0
        deadline = time.monotonic() + 30.0
        while node.popen.poll() is None and time.monotonic() < deadline:
            node.send(signals[sent % len(signals)])
            sent += 1
            time.sleep(SIGNAL_INTERVAL_S)
        code = node.popen.wait(timeout=30)
    finally:
        if node.popen.poll() is None:
            node.popen.kill()
        lease.release()
    log = node.log_path.read_text()
    assert sent > 1, "the node exited on the first signal: nothing tested"
    assert code == 0, f"exit {code} after {sent} signals\n{log}"
    assert "Traceback" not in log, log
    assert is_finished(bag), log
