"""A distributed run talks only to its named peers: three hosts (namespaces) on one bridge, and a
fourth behind host A's second interface.

- host A runs the aeroelastic model and the setpoint publisher by hand, with the profile of
  ``hybrid-tunnel net profile --peers B --interface ...`` (as docs/distributed.md says);
- host B runs ``hybrid-tunnel run feedback --clock lockstep --peers A --interface ...
  --remote-nodes aeroelastic_model,setpoint_publisher`` (everything else, the bag);
- host C, on the same link and not a named peer, runs the intruder (tests/intruder.py) naming
  both A and B as static peers;
- host D, on A's other interface (the lab network of a rig PC) with a route to the link's subnet
  through A, runs another intruder naming A's link address: Linux on A delivers it whatever
  interface it comes in on, so rules on the link's interface alone would let it in.

Every host has its own /dev/shm (tests/netns.py), so A and B talk over the link. With the rules of
``hybrid-tunnel net rules`` applied in A and B the run ends ``done`` with every setpoint (computed
on A) in B's bag, and neither C nor D reaches anything; without them both reach the run, which is
why Fast DDS without its security plugins needs the firewall here. Needs root, ``ip netns`` and
``nft``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from ros_nodes import launcher, names
from tests import netns
from tests.ros_harness import REPO, TEST_DOMAINS, latest_run
from tests.test_security import _intruder_samples, _launcher_env, _stop

pytestmark = pytest.mark.ros

DURATION_S = 0.3
TUNNEL = "hybrid0"
TUNNEL_SUBNET = "10.201.0.0/24"
REMOTE = (names.MODEL, names.SETPOINT)
CLI = [sys.executable, "-m", "ros_nodes.cli.main"]


def _cli_in(namespace: str, *args: str) -> str:
    done = netns.run("ip", "netns", "exec", namespace, *CLI, *args)
    return done.stdout


@dataclass(frozen=True)
class Link:
    """How hosts A (0) and B (1) reach each other: per host, the peer's address and its own
    interface (the bridge's, or the WireGuard tunnel's)."""

    peer: tuple[str, str]
    interface: tuple[str, str]


def _plain(hosts: netns.Hosts) -> Link:
    return Link((hosts.addresses[1], hosts.addresses[0]), (hosts.links[0], hosts.links[1]))


def _tunnel(hosts: netns.Hosts, tmp_path: Path) -> Link:
    """A WireGuard link between A and B, configured by ``net wireguard``, brought up with
    wg-quick (userspace wireguard-go; each host its own /var/run/wireguard)."""
    a, b = hosts.wireguard(tmp_path / "wireguard", TUNNEL_SUBNET, TUNNEL)
    return Link((b, a), (TUNNEL, TUNNEL))


def _host_a_environment(
    hosts: netns.Hosts, link: Link, domain_id: int, tmp_path: Path
) -> dict[str, str]:
    """The environment ``net profile --out`` prints, evaluated in host A."""
    profile = tmp_path / "host_a_profile.xml"
    printed = _cli_in(
        hosts.namespaces[0],
        *("net", "profile", "--peers", link.peer[0]),
        *("--interface", link.interface[0], "--out", str(profile)),
    )
    env = launcher.node_environment(domain_id)
    for line in printed.splitlines():
        name, value = line.removeprefix("export ").split("=", 1)
        env[name] = value.strip("'")
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(profile.resolve()), printed
    return env


def _rules(link: Link, index: int, domain_id: int) -> str:
    done = netns.run(
        *CLI,
        *("net", "rules", "--peers", link.peer[index]),
        *("--interface", link.interface[index], "--domain-id", str(domain_id)),
    )
    return done.stdout


def _forge(hosts: netns.Hosts, index: int, as_index: int) -> None:
    """Host ``index`` sends everything to host A as host ``as_index`` (one SNAT rule), and
    reaches A's tunnel subnet through A's link address."""
    forged = f"""table ip forge {{
  chain postrouting {{
    type nat hook postrouting priority srcnat; policy accept;
    ip daddr {hosts.addresses[0]} snat to {hosts.addresses[as_index]}
    ip daddr {TUNNEL_SUBNET} snat to {hosts.addresses[as_index]}
  }}
}}
"""
    hosts.firewall(index, forged)
    netns.run(
        "ip", "-n", hosts.namespaces[index], "route", "add", TUNNEL_SUBNET,
        "via", hosts.addresses[0],
    )  # fmt: skip


@pytest.mark.parametrize("firewall", [True, False], ids=["firewall", "no_firewall"])
def test_third_host_cannot_reach_a_distributed_run(tmp_path: Path, firewall: bool) -> None:
    reason = netns.unavailable("nft")
    if reason is not None:
        pytest.skip(reason)
    hosts = netns.Hosts(3, 253, "htd")
    outcome = _distributed_run(tmp_path, hosts, firewall=firewall, tunnel=False)
    output, _, reached, behind_reached, _ = outcome
    if not firewall:  # the link alone lets C in, and A's other interface lets D in
        assert reached["estop_ready"] or reached["states"], (reached, output)
        assert behind_reached["matched_subscribers"] > 0, behind_reached  # A's model reads it
        return
    _check_run(tmp_path, outcome)


@pytest.mark.parametrize("tunnel", [True, False], ids=["wireguard", "plain_link"])
def test_a_host_that_forges_the_peers_address_reaches_nothing_over_the_tunnel(
    tmp_path: Path, tunnel: bool
) -> None:
    """C sends as B (SNAT): on the plain link with the rules it passes them, which is why the
    link needs authentication; over WireGuard (``net wireguard``, rules on the tunnel) it
    reaches nothing and the run ends done."""
    reason = netns.unavailable("nft", "wg", "wg-quick", "wireguard-go")
    if reason is not None:
        pytest.skip(reason)
    hosts = netns.Hosts(3, 251, "htw")
    outcome = _distributed_run(tmp_path, hosts, firewall=True, tunnel=tunnel, forge=True)
    output, _, reached, _, _ = outcome
    if not tunnel:  # the rules judge by the source address: the forged one passes, into A
        assert reached.get("matched_subscribers", 0) > 0, (reached, output)
        return
    _check_run(tmp_path, outcome)


def _check_run(tmp_path: Path, outcome: tuple[str, int, Any, Any, Path]) -> None:
    output, code, reached, behind_reached, bag = outcome
    assert behind_reached.get("matched_subscribers", 0) == 0, behind_reached
    assert behind_reached["states"] == [] and not behind_reached["estop_ready"], behind_reached
    assert code == 0, output[-3000:] + (tmp_path / "host_a.log").read_text()
    _check_untouched(latest_run(bag), reached)
    host_a = json.loads((tmp_path / "host_a_exit.json").read_text())
    assert host_a == 0, (tmp_path / "host_a.log").read_text()


def _distributed_run(
    tmp_path: Path, hosts: netns.Hosts, *, firewall: bool, tunnel: bool, forge: bool = False
) -> tuple[str, int, dict[str, Any], dict[str, Any], Path]:
    """A on the bridge with D behind it, B the peer, C the intruder (forging B's address if
    ``forge``); the run over the plain link or the tunnel. Returns the launcher's output and
    exit code, what C and D reached, and the bag directory."""
    lease = launcher.reserve_domain_id(None, *TEST_DOMAINS)
    domain_id = lease.domain_id
    lease.release()  # the launcher on B locks it again; held only to pick a free one
    bag = tmp_path / "bag"
    processes: list[Any] = []
    run: Any = None
    try:
        hosts.build()
        behind = hosts.add_behind(0)
        link = _tunnel(hosts, tmp_path) if tunnel else _plain(hosts)
        if firewall:  # before any node: nothing of C ever gets in
            hosts.firewall(0, _rules(link, 0, domain_id))
            hosts.firewall(1, _rules(link, 1, domain_id))
        if forge:
            _forge(hosts, 2, 1)
        processes = _start_hosts_a_and_c(hosts, link, domain_id, tmp_path, bag)
        processes.append(_intruder(behind[0], hosts.addresses[0], domain_id, tmp_path, "d"))
        run_args = ["run", "feedback", "--clock", "lockstep", "--duration", str(DURATION_S)]
        run_args += ["--out", str(bag), "--domain-id", str(domain_id)]
        run_args += ["--peers", link.peer[1], "--interface", link.interface[1]]
        run_args += ["--remote-nodes", ",".join(REMOTE)]
        run = subprocess.Popen(
            netns.host_command(hosts.namespaces[1], [*CLI, *run_args]),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=_launcher_env(),
            cwd=REPO,
            start_new_session=True,
        )
        output, _ = run.communicate(timeout=300)
    finally:
        for process in reversed(processes):
            _stop(process)
        if run is not None and run.poll() is None:
            run.kill()
            run.wait(timeout=10)
        hosts.close()
    (tmp_path / "host_a_exit.json").write_text(json.dumps(processes[0].returncode))
    reached = json.loads((tmp_path / "intruder.json").read_text())
    behind_reached = json.loads((tmp_path / "intruder_d.json").read_text())
    return output, run.returncode, reached, behind_reached, bag


def _start_hosts_a_and_c(
    hosts: netns.Hosts, link: Link, domain_id: int, tmp_path: Path, bag: Path
) -> list[Any]:
    """Host A's two nodes (by hand, with ``net profile``) and host C's intruder."""
    params = tmp_path / "params.yaml"
    options = launcher.RunOptions(clock="lockstep", duration_s=DURATION_S)
    params.write_text(yaml.safe_dump(launcher.run_params(options, bag, DURATION_S)))
    host_a = [sys.executable, "-m", "tests.test_distributed_peers", "--host", str(params)]
    host_a += [str(tmp_path), *REMOTE]
    env_a = _host_a_environment(hosts, link, domain_id, tmp_path)
    processes = [_popen(hosts.namespaces[0], host_a, env_a, tmp_path / "host_a.log")]
    peers = f"{hosts.addresses[0]};{hosts.addresses[1]};{link.peer[1]}"
    processes.append(_intruder(hosts.namespaces[2], peers, domain_id, tmp_path, ""))
    return processes


def _intruder(namespace: str, peers: str, domain_id: int, tmp_path: Path, tag: str) -> Any:
    """The intruder in ``namespace`` naming ``peers``; it writes ``intruder[_tag].json``."""
    env = launcher.node_environment(domain_id)
    env["ROS_STATIC_PEERS"] = peers
    name = f"intruder_{tag}" if tag else "intruder"
    command = [sys.executable, str(REPO / "tests" / "intruder.py"), str(tmp_path / f"{name}.json")]
    return _popen(namespace, command, env, tmp_path / f"{name}.log")


def _check_untouched(bag: Path, reached: dict[str, Any]) -> None:
    """The run ended done with every setpoint of host A, and nothing of the intruder in it."""
    from msgs_py import topics
    from ros_nodes import run_report

    summary = json.loads((bag / "summary.json").read_text())
    assert summary["final_state"] == names.DONE, summary
    series = run_report.read_run(bag)
    n_steps = round(DURATION_S / 1e-3)
    setpoints = series.get(topics.PLATFORM_SETPOINT, {"stamp": []})["stamp"]
    assert len(setpoints) == n_steps, f"{len(setpoints)} setpoints from host A, expected {n_steps}"
    assert _intruder_samples(bag) == 0, "intruder samples in the bag"
    supervisor_log = (bag / "logs" / "supervisor.log").read_text(errors="replace")
    assert "estop" not in supervisor_log, supervisor_log[-2000:]
    assert reached["states"] == [] and not reached["estop_ready"], reached


def _popen(namespace: str, command: list[str], env: dict[str, str], log_path: Path) -> Any:
    with log_path.open("wb") as log:
        return subprocess.Popen(
            netns.host_command(namespace, command),
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
            cwd=REPO,
            start_new_session=True,
        )


# --- host A's node runner (runs inside host A) ------------------------------------------------


def run_host(params_file: Path, log_dir: Path, nodes: list[str]) -> int:
    """Start ``nodes`` (this process's environment), wait for SIGINT, stop them in order."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.set())
    processes = [
        launcher.start_node(name, params_file, dict(os.environ), log_dir) for name in nodes
    ]
    stop.wait()
    codes = launcher.stop_nodes(list(reversed(processes)))
    return 0 if all(code == 0 for code in codes.values()) else 1


if __name__ == "__main__":
    if len(sys.argv) >= 5 and sys.argv[1] == "--host":
        sys.exit(run_host(Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4:]))
