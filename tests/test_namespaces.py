"""Rigs under ROS namespaces: every name relative, two runs in one ROS domain apart.

The acceptance of a namespace is the one a lab needs to share a domain between two rigs: two
lockstep runs at once in one domain under ``/rig_a`` and ``/rig_b`` both end ``done`` with the
control payloads of a run alone at the root (lockstep is deterministic, so any message of the
other rig in a bag, or any lost, changes the digest), and each bag's log holds its own rig's
loggers only. The lease rules (shared domain, exclusive namespace, held by the nodes) are checked
on their own, with a child process standing in for a node the launcher could not stop.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from msgs_py import topics
from msgs_py.bag.reader import control_payloads, read_bag
from ros_nodes import launcher, names
from ros_nodes.launcher.errors import RunError
from sim_core.errors import ConfigError
from tests.ros_harness import TEST_DOMAINS

REPO = Path(__file__).resolve().parent.parent
CLI = (sys.executable, "-m", "ros_nodes.cli.main")
DURATION_S = 0.5


def _digest(bag: Path) -> tuple[str, dict[str, int]]:
    found = control_payloads(bag)
    digest = hashlib.sha256()
    for topic, payloads in sorted(found.items()):
        digest.update(topic.encode())
        for data in payloads:
            digest.update(len(data).to_bytes(4, "little") + data)
    return digest.hexdigest(), {topic: len(payloads) for topic, payloads in found.items()}


def _start(out: Path, *args: str) -> subprocess.Popen[str]:
    command = [*CLI, "run", "feedback", "--clock", "lockstep", "--duration", str(DURATION_S)]
    return subprocess.Popen(
        [*command, "--out", str(out), *args],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
    )


def _finish(process: subprocess.Popen[str], out: Path) -> Path:
    try:
        output, _ = process.communicate(timeout=240)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, output
    bag = (out / "latest").resolve()
    assert json.loads((bag / "summary.json").read_text())["final_state"] == "done", output
    return bag


def _loggers(bag: Path) -> set[str]:
    return {str(record.message.name) for record in read_bag(bag) if record.topic == topics.ROSOUT}


@pytest.mark.timeout(600)
def test_two_rigs_in_one_domain_under_namespaces_do_not_see_each_other(tmp_path):
    lease = launcher.reserve_domain_id(None, *TEST_DOMAINS)
    domain = str(lease.domain_id)
    lease.release()  # a free domain for the runs to take: first one alone, then two rigs at once
    alone = _finish(_start(tmp_path / "alone", "--domain-id", domain), tmp_path / "alone")
    rig_a = _start(tmp_path / "a", "--domain-id", domain, "--namespace", "/rig_a")
    rig_b = _start(tmp_path / "b", "--domain-id", domain, "--namespace", "rig_b")
    bags = {"rig_a": _finish(rig_a, tmp_path / "a"), "rig_b": _finish(rig_b, tmp_path / "b")}
    reference, counts = _digest(alone)
    assert counts[topics.PLATFORM_SETPOINT] >= DURATION_S * 1000, counts
    for rig, bag in bags.items():
        assert _digest(bag) == (reference, counts), f"{rig}: control payloads of a run alone"
        loggers = _loggers(bag)
        assert loggers, f"{rig}: no log lines recorded"
        assert all(name.startswith(f"{rig}.") for name in loggers), (rig, loggers)
    assert all("." not in name for name in _loggers(alone)), _loggers(alone)


def test_a_namespace_is_a_ros_namespace():
    assert names.check_namespace("rig_a") == "/rig_a"
    assert names.check_namespace("/lab/rig_2") == "/lab/rig_2"
    assert names.check_namespace("/") == names.check_namespace("") == ""
    for bad in ("/rig a", "/2rig", "/rig_a/", "//rig", "/rig-a"):
        with pytest.raises(ConfigError, match="expected a ROS namespace"):
            names.check_namespace(bad)
    assert names.qualified("supervisor", "/rig_a") == "/rig_a/supervisor"
    assert names.qualified("supervisor", "") == "supervisor"


def test_every_project_name_is_created_relative_but_the_log():
    for name in (*topics.TOPICS, *topics.SERVICES):
        relative = topics.relative(name)
        if name == topics.ROSOUT:
            assert relative == name  # rcl's logger publishes the absolute /rosout
        else:
            assert relative == name[1:], name
    with pytest.raises(ValueError, match="expected a project topic"):
        topics.relative("balance/wrench")


def test_the_source_creates_no_absolute_project_name():
    """Every endpoint, client and service of ros_nodes goes through topics.relative: a literal
    absolute name or a bare constant would stay at the root under any namespace."""
    import ast

    methods = {"create_publisher", "create_subscription", "create_client", "create_service"}
    found = []
    for path in (REPO / "ros_nodes").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
                continue
            if node.func.attr not in methods or len(node.args) < 2:
                continue
            name = node.args[1]
            relative = (
                isinstance(name, ast.Call)
                and isinstance(name.func, ast.Attribute)
                and name.func.attr == "relative"
            )
            literal = isinstance(name, ast.Constant | ast.JoinedStr)
            text = ast.unparse(name)
            if not relative and ((literal and text.lstrip("f'\"").startswith("/")) or not literal):
                found.append(f"{path.relative_to(REPO)}:{node.lineno}: {text}")
    assert not found, "names created absolute:\n" + "\n".join(found)


def test_namespaces_share_a_domain_and_no_two_runs_share_a_namespace():
    low, high = TEST_DOMAINS
    probe = launcher.reserve_domain_id(None, low, high)
    domain = probe.domain_id
    probe.release()
    rig_a = launcher.reserve_domain_id(domain, namespace="/rig_a")
    rig_b = launcher.reserve_domain_id(domain, namespace="/rig_b")  # shares the domain
    try:
        with pytest.raises(RunError, match="namespace /rig_a is taken"):
            launcher.reserve_domain_id(domain, namespace="/rig_a")
        with pytest.raises(RunError, match=f"ROS domain {domain} is taken"):
            launcher.reserve_domain_id(domain)  # the root of a domain with rigs in it
    finally:
        rig_a.release()
        rig_b.release()
    launcher.reserve_domain_id(domain).release()  # free again
