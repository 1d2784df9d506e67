"""What the authenticated link adds: UDP round trips over a plain link and over WireGuard.

Two network namespaces joined by a veth pair (tests/netns.py); the tunnel is the one
``hybrid-tunnel net wireguard`` configures, brought up with wg-quick and the userspace
``wireguard-go`` (the kernel module, where there is one, is faster). A UDP echo in host B
answers datagrams of the size of a control message (200 bytes) sent from host A, one at a time,
to B's link address and to B's tunnel address; printed: the round trip's median, p99 and
maximum per path, and the median one-way difference (half the round trip's). Needs root, ``ip``,
``wg``, ``wg-quick`` and ``wireguard-go``.

    .venv/bin/python benchmarks/wireguard_latency.py --count 2000

No assertions: it prints figures.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests import netns  # noqa: E402

CLI = (sys.executable, "-m", "ros_nodes.cli.main")
ECHO = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("0.0.0.0", 47999))
print("ready", flush=True)
while True:
    data, peer = s.recvfrom(2048)
    s.sendto(data, peer)
"""
PING = """
import socket, sys, time
address, count = sys.argv[1], int(sys.argv[2])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.settimeout(1.0)
payload = bytes(200)
for _ in range(50):  # warm-up (the tunnel's handshake, caches)
    s.sendto(payload, (address, 47999)); s.recvfrom(2048)
for _ in range(count):
    start = time.perf_counter_ns()
    s.sendto(payload, (address, 47999))
    s.recvfrom(2048)
    print((time.perf_counter_ns() - start) / 1000.0)
"""


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=2000, help="round trips per path")
    args = parser.parse_args()
    reason = netns.unavailable("wg", "wg-quick", "wireguard-go")
    if reason is not None:
        print(f"cannot run here: {reason}")
        return 1
    hosts = netns.Hosts(2, 249, "htl")
    echo = None
    try:
        hosts.build()
        with tempfile.TemporaryDirectory(prefix="wg_latency_") as work:
            _, tunnel_b = hosts.wireguard(Path(work), "10.202.0.0/24")
            echo = subprocess.Popen(
                ["ip", "netns", "exec", hosts.namespaces[1], sys.executable, "-c", ECHO],
                stdout=subprocess.PIPE,
                text=True,
            )
            assert echo.stdout is not None
            echo.stdout.readline()
            results = {}
            for label, address in (("plain link", hosts.addresses[1]), ("WireGuard", tunnel_b)):
                done = subprocess.run(
                    [
                        *("ip", "netns", "exec", hosts.namespaces[0], sys.executable, "-c"),
                        *(PING, address, str(args.count)),
                    ],
                    capture_output=True,
                    text=True,
                    check=True,
                    timeout=600,
                )
                results[label] = [float(line) for line in done.stdout.split()]
    finally:
        if echo is not None:
            echo.kill()
        hosts.close()
    print(f"UDP round trips of 200 bytes, {args.count} per path (us):")
    for label, values in results.items():
        print(
            f"  {label:10s} median {statistics.median(values):7.1f}  p99 "
            f"{_percentile(values, 0.99):7.1f}  max {max(values):8.1f}"
        )
    added = statistics.median(results["WireGuard"]) - statistics.median(results["plain link"])
    print(f"  one way, WireGuard adds (median): {added / 2:.1f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
