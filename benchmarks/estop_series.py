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

    .venv/bin/python benchmarks/estop_series.py --runs 10 --busy 2 --clock realtime,lockstep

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
from pathlib import Path

from msgs_py import topics
from ros_nodes import run_report

REPO = Path(__file__).resolve().parent.parent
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


def one_run(k: int, clock: str, work: Path) -> dict[str, object]:
    out = work / f"run{k}_{clock}"
    run = subprocess.Popen(
        [*CLI, "run", "feedback", "--clock", clock, "--duration", "60", "--out", str(out)],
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
    printed = subprocess.run(
        [*CLI, "net", "profile", "--out", str(profile)],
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
        [sys.executable, "-c", CALLER, name, clock],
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
    args = parser.parse_args()
    busy = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(args.busy)]
    try:
        with tempfile.TemporaryDirectory(prefix="estop_series_") as work:
            for clock in args.clock.split(","):
                results = []
                for k in range(args.runs):
                    start = time.monotonic()
                    result = one_run(k, clock, Path(work))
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
