"""Network namespaces as hosts on one link, for the security and distributed tests.

:class:`Hosts` builds ``n`` namespaces, each with one interface ``<prefix>N`` and the address
``10.<net>.<subnet>.N/24``, joined by a bridge in a namespace of its own (two hosts: a plain veth
pair), nothing routed to or from the machine's own network. :func:`host_command` runs a command
in a host with a private ``/dev/shm`` (a tmpfs in the command's own mount namespace), as a
separate machine has: without it two namespaces of one machine could talk over Fast DDS's shared
memory, past the network and its firewall. :meth:`Hosts.close` always deletes the namespaces.

Needs root, ``ip`` (iproute2) and, for firewall rules, ``nft`` (nftables).
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path


def run(
    *args: str, check: bool = True, stdin: str | None = None
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        args, capture_output=True, text=True, timeout=20, check=check, input=stdin
    )


DEBIAN_PACKAGES = {
    "ip": "iproute2",
    "nft": "nftables",
    "wg": "wireguard-tools",
    "wg-quick": "wireguard-tools",
    "wireguard-go": "wireguard-go",
}
"""The Debian package of each command the namespace tests need."""


def _install(package: str) -> None:
    subprocess.run(
        f"apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq {package}",
        shell=True,
        check=False,
        timeout=900,
        capture_output=True,
    )


def unavailable(*tools: str) -> str | None:
    """Why namespaces cannot be used here (``None``: they can)."""
    if sys.platform != "linux":
        return "network namespaces need Linux"
    for tool in ("ip", *tools):
        if shutil.which(tool) is None and os.environ.get("CI") and os.geteuid() == 0:
            _install(DEBIAN_PACKAGES.get(tool, tool))  # CI is root on Debian: never a skip there
        if shutil.which(tool) is None:
            return f"the {tool} command is not installed (Debian: apt-get install "
            f"{DEBIAN_PACKAGES.get(tool, tool)})"
    if os.geteuid() != 0:
        return "creating network namespaces needs root"
    probe = f"ht_probe_{os.getpid()}"
    made = run("ip", "netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"ip netns add failed: {made.stderr.strip()}"
    run("ip", "netns", "del", probe, check=False)
    return None


class Hosts:
    """``n`` hosts on one link (module doc); ``namespaces[i]``, ``addresses[i]``, ``links[i]``."""

    def __init__(self, n: int, net: int, prefix: str) -> None:
        tag = os.getpid() % 10000
        subnet = 1 + os.getpid() % 250
        self.namespaces = [f"{prefix}{i}_{tag}" for i in range(n)]
        self.addresses = [f"10.{net}.{subnet}.{i + 1}" for i in range(n)]
        self.links = [f"{prefix}{i}" for i in range(n)]
        self._switch = f"{prefix}sw_{tag}" if n > 2 else None
        self._prefix, self._tag, self._net, self._subnet = prefix, tag, net, subnet
        self.created: list[str] = []

    def build(self) -> None:
        for namespace in self.namespaces + ([self._switch] if self._switch else []):
            run("ip", "netns", "add", namespace)
            self.created.append(namespace)
        if self._switch is None:
            run("ip", "link", "add", self.links[0], "type", "veth", "peer", "name", self.links[1])
            for link, namespace in zip(self.links, self.namespaces, strict=True):
                run("ip", "link", "set", link, "netns", namespace)
        else:
            run("ip", "-n", self._switch, "link", "add", "br0", "type", "bridge")
            run("ip", "-n", self._switch, "link", "set", "br0", "up")
            for i, (link, namespace) in enumerate(zip(self.links, self.namespaces, strict=True)):
                port = f"sw{i}"
                run("ip", "link", "add", link, "type", "veth", "peer", "name", port)
                run("ip", "link", "set", link, "netns", namespace)
                run("ip", "link", "set", port, "netns", self._switch)
                run("ip", "-n", self._switch, "link", "set", port, "master", "br0")
                run("ip", "-n", self._switch, "link", "set", port, "up")
        for link, namespace, address in zip(
            self.links, self.namespaces, self.addresses, strict=True
        ):
            run("ip", "-n", namespace, "addr", "add", f"{address}/24", "dev", link)
            run("ip", "-n", namespace, "link", "set", link, "up")
            run("ip", "-n", namespace, "link", "set", "lo", "up")

    def add_behind(self, index: int) -> tuple[str, str]:
        """A host behind a second interface of host ``index`` (its own subnet) that routes to
        the link's subnet through it: the lab-network side of a rig PC. Returns its namespace
        and address. (Linux on host ``index`` accepts a datagram for its link address from that
        second interface too: the weak host model the rules have to close.)"""
        namespace = f"{self._prefix}b{index}_{self._tag}"
        side, behind = f"{self._prefix}s{index}", f"{self._prefix}sb"
        subnet = f"10.{self._net}.{(self._subnet + 100) % 250 + 1}"
        run("ip", "netns", "add", namespace)
        self.created.append(namespace)
        run("ip", "link", "add", side, "type", "veth", "peer", "name", behind)
        run("ip", "link", "set", side, "netns", self.namespaces[index])
        run("ip", "link", "set", behind, "netns", namespace)
        run("ip", "-n", self.namespaces[index], "addr", "add", f"{subnet}.1/24", "dev", side)
        run("ip", "-n", self.namespaces[index], "link", "set", side, "up")
        run("ip", "-n", namespace, "addr", "add", f"{subnet}.2/24", "dev", behind)
        run("ip", "-n", namespace, "link", "set", behind, "up")
        run("ip", "-n", namespace, "link", "set", "lo", "up")
        link_subnet = self.addresses[index].rsplit(".", 1)[0] + ".0/24"
        run("ip", "-n", namespace, "route", "add", link_subnet, "via", f"{subnet}.1")
        return namespace, f"{subnet}.2"

    def wireguard(self, out: Path, subnet: str, interface: str = "hybrid0") -> tuple[str, str]:
        """A WireGuard link between hosts 0 and 1 as ``hybrid-tunnel net wireguard`` configures
        it, brought up with wg-quick and the userspace wireguard-go (each host its own
        /var/run/wireguard); returns the two tunnel addresses."""
        cli = [sys.executable, "-m", "ros_nodes.cli.main", "net", "wireguard", "--out", str(out)]
        hosts = ["--host", f"a={self.addresses[0]}", "--host", f"b={self.addresses[1]}"]
        run(*cli, *hosts, "--subnet", subnet, "--interface", interface)
        for index, name in ((0, "a"), (1, "b")):
            up = (
                "mkdir -p /var/run/wireguard && mount -t tmpfs tmpfs /var/run/wireguard && "
                "WG_QUICK_USERSPACE_IMPLEMENTATION=wireguard-go wg-quick up "
                f"{out / name / interface}.conf"
            )
            run("ip", "netns", "exec", self.namespaces[index], "sh", "-c", up)
        first, second, *_ = ipaddress.IPv4Network(subnet).hosts()  # what net wireguard gives
        return str(first), str(second)

    def received_bytes(self, index: int) -> int:
        """Bytes received by host ``index``'s end of its link."""
        shown = run(
            "ip", "-n", self.namespaces[index], "-s", "-j", "link", "show", self.links[index]
        )
        return int(json.loads(shown.stdout)[0]["stats64"]["rx"]["bytes"])

    def firewall(self, index: int, rules: str) -> None:
        """Apply an ``nft -f`` rule set inside host ``index``."""
        run("ip", "netns", "exec", self.namespaces[index], "nft", "-f", "-", stdin=rules)

    def close(self) -> None:
        for namespace in self.created:  # what still runs in it (a userspace WireGuard) first
            pids = run("ip", "netns", "pids", namespace, check=False).stdout.split()
            for pid in pids:
                with contextlib.suppress(ProcessLookupError, ValueError):
                    os.kill(int(pid), signal.SIGKILL)
        for namespace in self.created:  # deleting a namespace deletes its ends of the links
            run("ip", "netns", "del", namespace, check=False)
        self.created = []


def host_command(namespace: str, command: list[str]) -> list[str]:
    """``command`` run in ``namespace`` with a private /dev/shm (module doc)."""
    return [
        "ip",
        "netns",
        "exec",
        namespace,
        "sh",
        "-c",
        'mount -t tmpfs -o size=512m tmpfs /dev/shm && exec "$@"',
        "sh",
        *command,
    ]


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """The UDP (IPv4) sockets process ``pid`` holds, as (bound address, port): the launcher's
    own /proc reader (:func:`ros_nodes.launcher.sockets.bound_sockets`, checked against sockets
    the tests bind in tests/test_confinement_check.py)."""
    from ros_nodes.launcher.sockets import bound_sockets

    return [(s.address, s.port) for s in bound_sockets(pid) if s.protocol == "udp"]
