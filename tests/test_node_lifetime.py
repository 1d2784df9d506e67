"""A run's node processes do not outlive it: they hold its domain while they live, and end with
the launcher however it ends.

Two guards against the one failure that spoils every later run on the machine, a node left
behind: it would tick its loop in a ROS domain the next run takes (cross-talk), at real-time
priority (starving the next loop). The domain's lock is inherited by every node, so the next
launcher picks another domain; and a node started by a launcher gets SIGTERM when the launcher
dies (``PR_SET_PDEATHSIG``), so nothing is left.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from msgs_py.bag.reader import is_finished
from ros_nodes import launcher
from ros_nodes.launcher.errors import RunError
from tests.ros_harness import TEST_DOMAINS

REPO = Path(__file__).resolve().parent.parent


def test_a_node_left_running_keeps_its_domain_taken(tmp_path):
    """The nodes inherit the lease: a process the launcher could not stop keeps the domain from
    the next run, which would otherwise share the domain with it."""
    lease = launcher.reserve_domain_id(None, *TEST_DOMAINS)
    domain = lease.domain_id
    child = subprocess.Popen(
        [sys.executable, "-c", "import sys; sys.stdin.read()"],
        stdin=subprocess.PIPE,
        pass_fds=lease.fds,
    )
    try:
        lease.release()
        with pytest.raises(RunError, match=f"ROS domain {domain} is taken"):
            launcher.reserve_domain_id(domain)
    finally:
        assert child.stdin is not None
        child.stdin.close()
        child.wait(timeout=30)
    launcher.reserve_domain_id(domain).release()  # the child gone, the domain is free


def _gone(pid: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with open(f"/proc/{pid}/stat") as stat:
                if stat.read().rsplit(")", 1)[1].split()[0] == "Z":
                    return True  # exited, not yet reaped by its (new) parent
        except FileNotFoundError:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.timeout(120)
def test_a_launcher_killed_with_sigkill_leaves_no_node_and_the_bag_finalised(tmp_path):
    bag = tmp_path / "bag"
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"recorder": {"ros__parameters": {"bag_path": str(bag)}}}))
    lease = launcher.reserve_domain_id(None, *TEST_DOMAINS)
    lease.release()  # the stand-in launcher takes it
    script = textwrap.dedent(
        f"""
        import sys
        from pathlib import Path
        from ros_nodes import launcher
        lease = launcher.reserve_domain_id({lease.domain_id})
        env = launcher.node_environment(lease.domain_id)
        node = launcher.start_node(
            "recorder", Path({str(params)!r}), env, Path({str(tmp_path)!r}), keep_fds=lease.fds
        )
        print(node.popen.pid, flush=True)
        sys.stdin.read()
        """
    )
    parent = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=REPO,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert parent.stdout is not None
        node = int(parent.stdout.readline())
        log = tmp_path / "recorder.log"
        deadline = time.monotonic() + 60.0
        while "recording" not in (log.read_text() if log.exists() else ""):
            assert time.monotonic() < deadline, "the recorder did not start in 60 s"
            time.sleep(0.05)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
    finally:
        if parent.poll() is None:
            parent.kill()
    try:
        assert _gone(node, 30.0), "the node outlived its launcher by 30 s"
    finally:
        if not _gone(node, 0.0):
            os.kill(node, signal.SIGKILL)
    assert is_finished(bag), log.read_text()  # the SIGTERM is a clean stop
    launcher.reserve_domain_id(lease.domain_id).release()  # and its domain is free again
