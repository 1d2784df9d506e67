"""E-stops in a row from another process, beside busy loops: does every one end ``estopped``?

Each run is ``hybrid-tunnel run feedback`` of the embedded default (``--clock`` each of the
given clocks, 60 s so that only the e-stop ends it) with ``--busy`` busy-loop processes beside
it. Once the run is ``running`` a caller process joins the run's domain the way a user's tool
does (``hybrid-tunnel net profile`` for the transport, LOCALHOST discovery), as a node named
``estop_caller_<k>`` that also holds matched publishers on ``/platform/setpoint`` and
``/platform/measured`` (a foreign writer in the graph, sending nothing), waits a second, and
calls ``/supervisor/estop``. Printed per clock: how many runs ended ``estopped`` with exit code
6, how many reasons named the caller, and the time from the call to the run's end (the
supervisor's published state), with any other ending and its reason.

With ``--remote`` the run is in one network namespace and the caller in another, joined by the
WireGuard link ``net wireguard`` configures (userspace wireguard-go), the rules of ``net rules``
applied on both sides, the run with ``--peers``/``--interface hybrid0`` and the caller with the
profile of ``net profile --peers ... --interface hybrid0``: a remote caller over the
authenticated link.

    .venv/bin/python benchmarks/estop_series.py --runs 10 --busy 2 --clock realtime,lockstep
    .venv/bin/python benchmarks/estop_series.py --runs 10 --busy 2 --remote   # over WireGuard

No assertions: it prints figures (the e-stop path is tested in ``tests/test_security.py`` and
``tests/test_console_browser.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from msgs_py import topics  # noqa: E402
from ros_nodes import run_report  # noqa: E402
from tests import netns  # noqa: E402

CLI = (sys.executable, "-m", "ros_nodes.cli.main")
BUSY_LOOP = "while True:\n    pass\n"

CALLER = """
import os, sys, time
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
from msgs_py import qos, topics

name, clock = sys.argv[1], sys.argv[2]
rclpy.init()
node = rclpy.create_node(name)
executor = SingleThreadedExecutor()
executor.add_node(node)
control = qos.to_rclpy(qos.control_qos(clock))
held = [node.create_publisher(JointTrajectory, t, control)
        for t in (topics.PLATFORM_SETPOINT, topics.PLATFORM_MEASURED)]
client = node.create_client(Trigger, topics.SUPERVISOR_ESTOP)
deadline = time.monotonic() + 60.0
while not client.service_is_ready() and time.monotonic() < deadline:
    executor.spin_once(timeout_sec=0.05)
settle = time.monotonic() + 1.0
while time.monotonic() < settle:
    executor.spin_once(timeout_sec=0.05)
called = time.time()
future = client.call_async(Trigger.Request())
while not future.done() and time.monotonic() < deadline:
    executor.spin_once(timeout_sec=0.05)
result = future.result()
print(f"CALLED {called:.6f} ANSWER {bool(result and result.success)}", flush=True)
"""


@dataclass(frozen=True)
class Where:
    """Where the run and the caller are: this machine (``rig``/``caller`` empty), or the rig in
    network namespace ``rig`` and the caller in ``caller``, over the WireGuard link between them
    (``--peers``/``--interface`` of each side, the rules of ``net rules`` applied)."""

    rig: str = ""
    caller: str = ""
    rig_peer: str = ""
    caller_peer: str = ""
    interface: str = ""
    domain: str = ""

    def in_rig(self, command: list[str]) -> list[str]:
        return netns.host_command(self.rig, command) if self.rig else command

    def in_caller(self, command: list[str]) -> list[str]:
        return netns.host_command(self.caller, command) if self.caller else command

    def run_args(self) -> list[str]:
        if not self.rig:
            return []
        return ["--peers", self.rig_peer, "--interface", self.interface, "--domain-id", self.domain]

    def profile_args(self) -> list[str]:
        return ["--peers", self.caller_peer, "--interface", self.interface] if self.rig else []


def one_run(k: int, clock: str, work: Path, where: Where) -> dict[str, object]:
    out = work / f"run{k}_{clock}"
    run = subprocess.Popen(
        where.in_rig(
            [
                *(*CLI, "run", "feedback", "--clock", clock, "--duration", "60"),
                *("--out", str(out), *where.run_args()),
            ]
        ),
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert run.stdout is not None
    lines = []
    domain = None
    for line in run.stdout:
        lines.append(line)
        if "ROS_DOMAIN_ID=" in line:
            domain = line.split("ROS_DOMAIN_ID=")[1].split(",")[0]
        if line.startswith("running ("):
            break
    profile = work / f"profile{k}.xml"
    net_profile = [*CLI, "net", "profile", "--out", str(profile), *where.profile_args()]
    printed = subprocess.run(
        ["ip", "netns", "exec", where.caller, *net_profile] if where.caller else net_profile,
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    for export in printed.splitlines():
        key, value = export.removeprefix("export ").split("=", 1)
        env[key] = value.strip("'")
    name = f"estop_caller_{k}"
    caller = subprocess.run(
        where.in_caller([sys.executable, "-c", CALLER, name, clock]),
        cwd=REPO,
        env={**env, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    rest, _ = run.communicate(timeout=180)
    lines.append(rest)
    summary_path = (out / "latest" / "summary.json").resolve()
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    called = next(
        (float(w.split()[1]) for w in caller.stdout.splitlines() if w.startswith("CALLED")), None
    )
    ended_s = None
    if summary_path.exists():  # the supervisor's end state, by its own publish time
        states = run_report.read_run(summary_path.parent).get(topics.SUPERVISOR_STATE, {})
        values, published = states.get("value", []), states.get("publish", [])
        for value, publish_ns in zip(values, published, strict=True):
            if value in ("estopped", "fault", "done"):
                ended_s = publish_ns * 1e-9
    return {
        "code": run.returncode,
        "state": summary.get("final_state"),
        "reason": summary.get("reason", "".join(lines)[-300:]),
        "named": f"/{name}" in str(summary.get("reason", "")),
        "answer": "ANSWER True" in caller.stdout,
        "latency_s": (ended_s - called) if (ended_s and called) else None,
        "caller_output": (caller.stdout + caller.stderr)[-300:],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--busy", type=int, default=2, help="busy-loop processes beside the runs")
    parser.add_argument("--clock", default="realtime,lockstep", help="comma-separated clocks")
    parser.add_argument(
        "--remote",
        action="store_true",
        help="the caller on another host (a network namespace) over the WireGuard link of "
        "`net wireguard`, the rules of `net rules` applied on both (needs root, ip, nft, wg, "
        "wg-quick, wireguard-go)",
    )
    args = parser.parse_args()
    busy = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(args.busy)]
    hosts = None
    try:
        with tempfile.TemporaryDirectory(prefix="estop_series_") as work:
            where = Where()
            if args.remote:
                hosts, where = _remote(Path(work))
            for clock in args.clock.split(","):
                results = []
                for k in range(args.runs):
                    start = time.monotonic()
                    result = one_run(k, clock, Path(work), where)
                    results.append(result)
                    print(
                        f"{clock} run {k + 1}/{args.runs}: exit {result['code']}, "
                        f"{result['state']}, caller named {result['named']}, "
                        f"{time.monotonic() - start:.0f} s",
                        flush=True,
                    )
                estopped = sum(r["code"] == 6 and r["state"] == "estopped" for r in results)
                named = sum(bool(r["named"]) for r in results)
                latencies = [r["latency_s"] for r in results if r["latency_s"] is not None]
                print(
                    f"\n{clock}: {estopped} of {len(results)} estopped with exit 6, "
                    f"{named} naming the caller"
                )
                if latencies:
                    print(
                        f"  call -> end of run: median {1e3 * statistics.median(latencies):.0f} ms,"
                        f" max {1e3 * max(latencies):.0f} ms"
                    )
                for r in results:
                    if r["code"] != 6 or r["state"] != "estopped":
                        print(f"  other: exit {r['code']}, {r['state']}: {r['reason']}")
                        print(f"    caller: {r['caller_output']}")
    finally:
        for process in busy:
            process.kill()
        if hosts is not None:
            hosts.close()
    return 0


def _remote(work: Path) -> tuple[netns.Hosts, Where]:
    reason = netns.unavailable("nft", "wg", "wg-quick", "wireguard-go")
    if reason is not None:
        raise SystemExit(f"--remote cannot run here: {reason}")
    hosts = netns.Hosts(2, 248, "hte")
    hosts.build()
    rig, caller = hosts.wireguard(work / "wireguard", "10.203.0.0/24")
    domain = "77"
    for index, peer in ((0, caller), (1, rig)):
        rules = subprocess.run(
            [
                *CLI,
                "net",
                "rules",
                "--peers",
                peer,
                "--interface",
                "hybrid0",
                "--domain-id",
                domain,
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        hosts.firewall(index, rules)
    where = Where(hosts.namespaces[0], hosts.namespaces[1], caller, rig, "hybrid0", domain)
    return hosts, where


if __name__ == "__main__":
    raise SystemExit(main())
