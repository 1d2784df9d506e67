"""The confinement checked, not assumed: the receiving sockets of a run's nodes, read from /proc.

The Fast DDS profile (:mod:`ros_nodes.launcher.transport`) binds the domain's DDS ports on
loopback (and the peer interface's address in a distributed run) only because its transports
bind them before the rmw's own, which then fail with ``EADDRINUSE``. A change of transport
order, ``SO_REUSEADDR`` or a multicast listener would reopen the hole silently. So before it
arms, the launcher looks: every socket a node process holds (its ``/proc/PID/fd`` links) is
matched against its network namespace's tables (``/proc/PID/net/udp``, ``udp6``, ``tcp``,
``tcp6``), and a receiving DDS socket bound to any other address than loopback and the allowed
ones (the wildcard ``0.0.0.0`` or ``::`` included) is :func:`exposed`:

- any socket on a unique-flow port (7000-7399, below every ephemeral port);
- in the domain's block (``7400 + 250 d`` on), a socket on a port the node also holds on
  loopback (the same receiving port bound wider, as ``SO_REUSEADDR`` would), or one of a pair
  of ports bound together on one address, offsets ``2 k`` and ``2 k + 1``: a participant's
  discovery and user unicast ports (``10 + 2 p``, ``11 + 2 p``) or the two multicast ports
  (0, 1), what a transport without the address list, or a multicast listener, binds.

The blocks of domains above 101 lie in Linux's ephemeral port range (32768-60999), where the
rmw's send-only sockets take a port at random: one such port alone, which Fast DDS never reads,
is not a receiving socket.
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
    processes: Mapping[str, int],
    block: tuple[int, int],
    fixed: Iterable[tuple[int, int]],
    allowed: Iterable[str],
) -> list[Exposed]:
    """The receiving DDS sockets of ``processes`` (node name -> pid) bound to an address outside
    loopback and ``allowed`` (module docstring): on a port of the ``fixed`` ranges, or in the
    domain's ``block`` (first, last; inclusive)."""
    addresses = LOOPBACK | set(allowed)
    ranges = list(fixed)
    first, last = block
    found = []
    for node, pid in processes.items():
        sockets = bound_sockets(pid)
        looped = {s.port for s in sockets if s.address in LOOPBACK and s.protocol.startswith("udp")}
        bound = {(s.protocol, s.address, s.port) for s in sockets}
        for socket in sockets:
            if socket.address in addresses:
                continue
            if any(low <= socket.port <= high for low, high in ranges):
                found.append(Exposed(node, pid, socket))
                continue
            if not first <= socket.port <= last:
                continue
            partner = socket.port + 1 if (socket.port - first) % 2 == 0 else socket.port - 1
            if socket.port in looped or (socket.protocol, socket.address, partner) in bound:
                found.append(Exposed(node, pid, socket))
    return found
