"""An authenticated peer link for a distributed run: WireGuard between the run's hosts.

Fast DDS without its security plugins accepts any datagram that reaches its sockets, and the
host firewall (:mod:`ros_nodes.launcher.firewall`) can only judge a datagram by its source
address, which a host on the same link forges with one SNAT rule. WireGuard authenticates every
datagram by the sender's key (Curve25519, ChaCha20-Poly1305) and admits on the tunnel only the
source addresses bound to that key (``AllowedIPs``). So the run binds its DDS sockets to the
tunnel interface (``--interface hybrid0``, ``--peers`` the other hosts' tunnel addresses) and the
rules of ``net rules --interface hybrid0`` drop the DDS ports everywhere else: a forged datagram
either arrives outside the tunnel (dropped by the rules) or fails WireGuard's authentication.

:func:`plan` gives each host a tunnel address and a key pair (``wg genkey``/``wg pubkey``,
wireguard-tools); :func:`write` writes one wg-quick file per host (mode 0600: it holds the
private key). ``wg-quick up`` brings it up with the kernel's WireGuard, or with the userspace
``wireguard-go`` where the kernel has none (``WG_QUICK_USERSPACE_IMPLEMENTATION=wireguard-go``).
"""

from __future__ import annotations

import ipaddress
import os
import re
import shutil
import subprocess
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from sim_core.errors import ConfigError

INTERFACE_NAME = re.compile(r"[A-Za-z0-9_=+.-]{1,15}")
HOST_NAME = re.compile(r"[A-Za-z0-9_-]{1,32}")


@dataclass(frozen=True)
class Host:
    """A host of the link: its name, the address the others reach it at, its tunnel address
    and keys."""

    name: str
    endpoint: str
    address: str
    private_key: str
    public_key: str


@dataclass(frozen=True)
class Link:
    hosts: tuple[Host, ...]
    prefix: int
    port: int
    interface: str

    def peers_of(self, host: Host) -> tuple[Host, ...]:
        return tuple(other for other in self.hosts if other is not host)


def parse_hosts(items: Iterable[str]) -> list[tuple[str, str]]:
    """``NAME=ADDRESS`` items as (name, address); ``ConfigError`` saying what is expected."""
    hosts = []
    for item in items:
        name, _, address = item.partition("=")
        if not HOST_NAME.fullmatch(name):
            raise ConfigError(
                f"--host {item!r}: expected NAME=ADDRESS, NAME of letters, digits, '_' or '-'"
            )
        try:
            ipaddress.IPv4Address(address)
        except ValueError:
            raise ConfigError(
                f"--host {item!r}: expected NAME=ADDRESS with an IPv4 address (e.g. "
                "rig=192.168.10.12)"
            ) from None
        hosts.append((name, address))
    if len(hosts) < 2 or len({name for name, _ in hosts}) != len(hosts):
        raise ConfigError("--host: expected two or more hosts, each with its own name")
    return hosts


def _wg(*args: str, stdin: str | None = None) -> str:
    if shutil.which("wg") is None:
        raise ConfigError(
            "net wireguard needs the wg command for the keys (Debian: apt-get install "
            "wireguard-tools)"
        )
    done = subprocess.run(
        ["wg", *args], input=stdin, capture_output=True, text=True, timeout=20, check=True
    )
    return done.stdout.strip()


def plan(hosts: list[tuple[str, str]], subnet: str, port: int, interface: str) -> Link:
    """Tunnel addresses (the subnet's first hosts, in order) and a key pair per host."""
    if not INTERFACE_NAME.fullmatch(interface):
        raise ConfigError(
            f"--interface {interface!r}: expected an interface name of 1-15 characters"
        )
    if not 1 <= port <= 65535:
        raise ConfigError(f"--port {port}: expected a UDP port 1-65535")
    try:
        network = ipaddress.IPv4Network(subnet)
    except ValueError as error:
        raise ConfigError(f"--subnet {subnet!r}: {error}") from None
    addresses = list(network.hosts())
    if len(addresses) < len(hosts):
        raise ConfigError(f"--subnet {subnet}: {len(addresses)} addresses for {len(hosts)} hosts")
    planned = []
    for (name, endpoint), address in zip(hosts, addresses, strict=False):
        private = _wg("genkey")
        planned.append(Host(name, endpoint, str(address), private, _wg("pubkey", stdin=private)))
    return Link(tuple(planned), network.prefixlen, port, interface)


def config_text(link: Link, host: Host) -> str:
    """The wg-quick file of ``host``: its key and address, each peer's key, endpoint and the one
    address allowed from it."""
    lines = [
        f"# hybrid-tunnel: the authenticated link of a distributed run, host {host.name}",
        "[Interface]",
        f"PrivateKey = {host.private_key}",
        f"Address = {host.address}/{link.prefix}",
        f"ListenPort = {link.port}",
    ]
    for peer in link.peers_of(host):
        lines += [
            "",
            f"# {peer.name}",
            "[Peer]",
            f"PublicKey = {peer.public_key}",
            f"AllowedIPs = {peer.address}/32",
            f"Endpoint = {peer.endpoint}:{link.port}",
        ]
    return "\n".join(lines) + "\n"


def config_path(out: Path, link: Link, host: Host) -> Path:
    return out / host.name / f"{link.interface}.conf"


def write(link: Link, out: Path) -> list[Path]:
    """One wg-quick file per host under ``out`` (mode 0600); returns their paths."""
    paths = []
    for host in link.hosts:
        path = config_path(out, link, host)
        path.parent.mkdir(parents=True, exist_ok=True)
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(descriptor, "w") as stream:
            stream.write(config_text(link, host))
        paths.append(path)
    return paths


def instructions(link: Link, out: Path, domain_id: int) -> str:
    """What to run on each host, in order."""
    text = [
        "",
        "On each host (copy its directory there; the file holds its private key):",
    ]
    for host in link.hosts:
        peers = ",".join(peer.address for peer in link.peers_of(host))
        text += [
            f"  {host.name}:",
            f"    sudo wg-quick up {config_path(out, link, host)}",
            f"    hybrid-tunnel net rules --peers {peers} --interface {link.interface} "
            f"--domain-id {domain_id} | sudo nft -f -",
            f"    then the run or its nodes with --peers {peers} --interface {link.interface}",
        ]
    text.append("Where the kernel has no WireGuard: WG_QUICK_USERSPACE_IMPLEMENTATION=wireguard-go")
    return "\n".join(text) + "\n"
