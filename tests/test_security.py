"""Nobody else on the network reaches a run: the confined transport, tested between namespaces.

- the sockets of a node with the launcher's Fast DDS profile: no DDS port bound beyond loopback
  (with the rmw's own transports there are: the test fails without the profile);
- a single-machine lockstep run in host H, an intruder in host R (its own /dev/shm, as a second
  machine) naming H as a static peer in the run's domain: with the profile nothing arrives (no
  sample in the bag, no estop in the supervisor's log) and the run ends ``done``; with the rmw's
  transports the intruder's estop ends the run ``estopped``, which shows the hole;
- an e-stop ends a run ``estopped`` with exit code 5, naming the caller.

Needs root and ``ip netns`` for the namespace tests (skipped with the reason otherwise).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from ros_nodes import launcher, names
from ros_nodes.launcher.transport import Network, Transport, apply_transport
from tests import netns
from tests.intruder import INTRUDER_STAMP_S
from tests.ros_harness import REPO, TEST_DOMAINS, latest_run, start_cli, wait_line

pytestmark = pytest.mark.ros

RUN_S = 4.0
"""Sim time of the attacked lockstep run: long enough for the intruder to find it running."""


def _dds_ports(domain_id: int) -> set[int]:
    """The ports a Fast DDS participant of ``domain_id`` receives on (RTPS 9.6.1.1 with Fast DDS
    defaults: the domain's 250-port block from 7400 + 250 d; unique-flow readers from 7000)."""
    first = 7400 + 250 * domain_id
    return set(range(7000, 7400)) | set(range(first, first + 250))


def _launcher_env() -> dict[str, str]:
    env = launcher.node_environment(0)
    env.pop("ROS_DOMAIN_ID")
    return env


def _require_netns() -> None:
    reason = netns.unavailable()
    if reason is not None:
        pytest.skip(reason)


@pytest.mark.parametrize("transport", ["confined", "rmw"])
def test_node_binds_dds_ports_on_loopback_only(tmp_path: Path, transport: str) -> None:
    _require_netns()
    hosts = netns.Hosts(2, 254, "htk")
    lease = launcher.reserve_domain_id(None, *TEST_DOMAINS)
    env = launcher.node_environment(lease.domain_id)
    apply_transport(env, Transport(transport), Network(), tmp_path)
    params = tmp_path / "params.yaml"
    options = launcher.RunOptions(clock="lockstep")
    params.write_text(yaml.safe_dump(launcher.run_params(options, tmp_path / "bag", 1.0)))
    command = launcher.node_command(names.LOCKSTEP, params)
    process: Any = None
    try:
        hosts.build()
        with (tmp_path / "node.log").open("wb") as log:
            process = subprocess.Popen(
                netns.host_command(hosts.namespaces[0], command),
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
            )
        ports = _dds_ports(lease.domain_id)
        discovery = 7400 + 250 * lease.domain_id + 10
        deadline = time.monotonic() + 60.0
        sockets: list[tuple[str, int]] = []
        while not any(port == discovery for _, port in sockets):  # the participant is up
            assert process.poll() is None, (tmp_path / "node.log").read_text()
            assert time.monotonic() < deadline, f"no discovery socket on {discovery}: {sockets}"
            time.sleep(0.1)  # polling a /proc table, not waiting out a race
            sockets = netns.udp_sockets(process.pid)
        outside = [(a, p) for a, p in sockets if p in ports and a != "127.0.0.1"]
        others = [(a, p) for a, p in sockets if p not in ports]
        message = f"{transport}: DDS ports bound beyond loopback {outside}; all {sockets}"
        if transport == "confined":
            assert outside == [], message
            assert all(a == "127.0.0.1" or p not in ports for a, p in others), message
        else:  # the rmw's own LOCALHOST transports: what the confinement removes
            assert outside, message
    finally:
        if process is not None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                launcher.kill_with_stack_dump(process)
        hosts.close()
        lease.release()


def _stop(process: Any, timeout_s: float = 15.0) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        launcher.kill_with_stack_dump(process)


def _intruder_samples(bag: Path) -> int:
    from msgs_py import topics
    from ros_nodes import run_report

    series = run_report.read_run(bag)
    stamps = series.get(topics.BALANCE_WRENCH, {"stamp": []})["stamp"]
    return sum(1 for stamp in stamps if int(stamp) // 1_000_000_000 == INTRUDER_STAMP_S)


def _attack(
    tmp_path: Path, transport: str, *intruder_args: str
) -> tuple[int, str, dict[str, Any], Path]:
    """A lockstep run in host 0, the intruder in host 1; returns the launcher's exit code and
    output, what the intruder reached, and the bag."""
    hosts = netns.Hosts(2, 252, "hts")
    bag = tmp_path / "bag"
    result_path = tmp_path / "intruder.json"
    run_args = ["run", "feedback", "--clock", "lockstep", "--duration", str(RUN_S)]
    run_args += ["--out", str(bag), "--transport", transport]
    command = [sys.executable, "-m", "ros_nodes.cli.main", *run_args]
    run: Any = None
    intruder: Any = None
    output: list[str] = []
    try:
        hosts.build()
        run = subprocess.Popen(
            netns.host_command(hosts.namespaces[0], command),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            env=_launcher_env(),
            cwd=REPO,
            start_new_session=True,
        )
        output = wait_line(run, "ROS_DOMAIN_ID=", 60.0)
        domain_id = int(output[-1].split("ROS_DOMAIN_ID=")[1].split(",")[0])
        env = launcher.node_environment(domain_id)
        env["ROS_STATIC_PEERS"] = hosts.addresses[0]
        intruder_command = [sys.executable, str(REPO / "tests" / "intruder.py"), str(result_path)]
        intruder_command += intruder_args
        with (tmp_path / "intruder.log").open("wb") as log:
            intruder = subprocess.Popen(
                netns.host_command(hosts.namespaces[1], intruder_command),
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                cwd=REPO,
                start_new_session=True,
            )
        rest, _ = run.communicate(timeout=300)
        output.append(rest)
        tables = netns.run(
            "ip", "netns", "exec", hosts.namespaces[0], "nft", "list", "tables", check=False
        )
        output.append(f"nft tables after the run: [{tables.stdout.strip()}]\n")
    finally:
        if intruder is not None:
            _stop(intruder)
        if run is not None and run.poll() is None:
            run.kill()
            run.wait(timeout=10)
        hosts.close()
    intruder_log = (tmp_path / "intruder.log").read_text(errors="replace")
    assert result_path.exists(), f"the intruder wrote no result:\n{intruder_log}"
    reached = json.loads(result_path.read_text())
    return run.returncode, "".join(output), reached, latest_run(bag)


def test_single_machine_run_is_unreachable_from_another_host(tmp_path: Path) -> None:
    reason = netns.unavailable("nft")
    if reason is not None:
        pytest.skip(reason)
    code, output, reached, bag = _attack(tmp_path, "confined")
    # the launcher (root, nft) walls the domain's ports off for the run, and removes the wall
    assert "firewall: DDS ports of domain" in output, output
    assert "nft tables after the run: []" in output, output
    summary = json.loads((bag / "summary.json").read_text())
    supervisor_log = (bag / "logs" / "supervisor.log").read_text(errors="replace")
    assert code == 0, output
    assert summary["final_state"] == names.DONE, summary
    assert _intruder_samples(bag) == 0, "intruder samples in the bag"
    assert "estop" not in supervisor_log, supervisor_log[-2000:]
    assert reached["states"] == [], reached
    assert not reached["estop_ready"], reached
    assert reached.get("matched_subscribers", 0) == 0, reached


def test_without_the_confinement_another_host_estops_the_run(tmp_path: Path) -> None:
    """The hole of issue #15: the rmw's own transports let the intruder in."""
    _require_netns()
    code, output, reached, bag = _attack(tmp_path, "rmw", "--no-publish")
    summary = json.loads((bag / "summary.json").read_text())
    assert reached["estop_answer"] and reached["estop_answer"]["success"], (reached, output)
    assert code == launcher.ESTOPPED_EXIT_CODE, output
    assert summary["final_state"] == names.ESTOPPED, summary
    assert summary["reason"].startswith("estop by /intruder"), summary
    assert reached["matched_subscribers"] > 0, reached  # its samples would have arrived too


def _estop_as(node_name: str, domain_id: int, timeout_s: float = 30.0) -> tuple[bool, str]:
    """Call /supervisor/estop from an rclpy node called ``node_name`` in ``domain_id``."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import Trigger

    from msgs_py import topics

    context = Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(node_name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = node.create_client(Trigger, topics.SUPERVISOR_ESTOP)
        future = None
        deadline = time.monotonic() + timeout_s
        while future is None or not future.done():
            assert time.monotonic() < deadline, "no answer from /supervisor/estop"
            # ready, and the supervisor's node name known here: the graph's node names travel
            # apart from the DDS endpoints, and the supervisor names its caller from its own
            names_known = "supervisor" in node.get_node_names()
            if future is None and client.service_is_ready() and names_known:
                future = client.call_async(Trigger.Request())
            executor.spin_once(timeout_sec=0.05)
        return bool(future.result().success), str(future.result().message)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        context.try_shutdown()


def test_an_estop_ends_the_run_estopped_with_its_exit_code(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    run = start_cli(
        ["run", "feedback", "--clock", "lockstep", "--duration", "60", "--out", str(bag)]
    )
    try:
        lines = wait_line(run, "running (", 120.0)
        domain_line = next(line for line in lines if "ROS_DOMAIN_ID=" in line)
        domain_id = int(domain_line.split("ROS_DOMAIN_ID=")[1].split(",")[0])
        ok, message = _estop_as("test_estopper", domain_id)
        rest, _ = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait(timeout=10)
    output = "".join(lines) + rest
    assert ok, message
    assert run.returncode == launcher.ESTOPPED_EXIT_CODE == 6, output
    summary = json.loads((latest_run(bag) / "summary.json").read_text())
    assert summary["final_state"] == names.ESTOPPED, summary
    assert summary["reason"].startswith("estop by /test_estopper"), summary
    assert "run ended by an e-stop: estop by /test_estopper" in output, output
