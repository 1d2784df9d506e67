"""The confinement checked, not assumed: the receiving sockets of a run's nodes, read from /proc.

The Fast DDS profile (:mod:`ros_nodes.launcher.transport`) binds the domain's DDS ports on
loopback (and the peer interface's address in a distributed run) only because its transports
bind them before the rmw's own, which then fail with ``EADDRINUSE``. A change of transport
order, ``SO_REUSEADDR`` or a multicast listener would reopen the hole silently. So before it
arms, the launcher looks: every socket a node process holds (its ``/proc/PID/fd`` links) is
matched against its network namespace's tables (``/proc/PID/net/udp``, ``udp6``, ``tcp``,
``tcp6``), and a UDP socket, or a listening TCP one, on one of the domain's ports and bound to
any other address (the wildcard ``0.0.0.0`` or ``::`` included) is :func:`exposed`; the ports
are the domain's block and Fast DDS's unique-flow ports (the ranges the firewall rules of
:mod:`ros_nodes.launcher.firewall` filter). Send-only sockets on ephemeral ports lie outside
them, and Fast DDS never reads those.
"""

from __future__ import annotations

import ipaddress
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

TABLES = ("udp", "udp6", "tcp", "tcp6")
TCP_LISTEN = "0A"
LOOPBACK = frozenset({"127.0.0.1", "::1"})


@dataclass(frozen=True, order=True)
class Socket:
    """A bound socket of a process: protocol (a :data:`TABLES` name), address and port."""

    protocol: str
    address: str
    port: int

    def __str__(self) -> str:
        host = f"[{self.address}]" if ":" in self.address else self.address
        return f"{self.protocol.rstrip('6').upper()} {host}:{self.port}"


def _address(hex_address: str) -> str:
    raw = bytes.fromhex(hex_address)
    if len(raw) == 4:  # one little-endian 32-bit word (x86, arm)
        return str(ipaddress.IPv4Address(raw[::-1]))
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
    return str(ipaddress.IPv6Address(words))


def bound_sockets(pid: int) -> list[Socket]:
    """The UDP sockets and listening TCP sockets process ``pid`` holds ([] if it is gone)."""
    inodes = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    except OSError:
        return []
    found = []
    for table in TABLES:
        try:
            with open(f"/proc/{pid}/net/{table}") as rows:
                next(rows)
                for row in rows:
                    fields = row.split()
                    if fields[9] not in inodes:
                        continue
                    if table.startswith("tcp") and fields[3] != TCP_LISTEN:
                        continue
                    address, port = fields[1].split(":")
                    found.append(Socket(table, _address(address), int(port, 16)))
        except OSError:
            continue
    return sorted(found)


@dataclass(frozen=True)
class Exposed:
    """A node's socket on a DDS port of the domain, bound beyond the allowed addresses."""

    node: str
    pid: int
    socket: Socket

    def __str__(self) -> str:
        return f"{self.node} (pid {self.pid}) {self.socket}"


def exposed(
    processes: Mapping[str, int], ports: Iterable[tuple[int, int]], allowed: Iterable[str]
) -> list[Exposed]:
    """The sockets of ``processes`` (node name -> pid) on a port in one of the ``ports``
    ranges (first, last; inclusive) bound to an address outside loopback and ``allowed``."""
    addresses = LOOPBACK | set(allowed)
    ranges = list(ports)
    return [
        Exposed(node, pid, socket)
        for node, pid in processes.items()
        for socket in bound_sockets(pid)
        if any(first <= socket.port <= last for first, last in ranges)
        and socket.address not in addresses
    ]
