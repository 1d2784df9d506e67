"""``hybrid-tunnel net profile|rules|wireguard``: transport profile, firewall rules, tunnel.

``net profile`` prints (or writes) the Fast DDS XML profile the launcher gives its nodes, for
nodes started by hand (``ros2 run``, another host of a distributed run); ``net rules`` prints the
nftables rule set that admits only the named peers to a distributed run's DDS ports;
``net wireguard`` writes the WireGuard configuration of an authenticated peer link
(:mod:`ros_nodes.launcher.wireguard`).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path


def add_network_arguments(parser: argparse.ArgumentParser) -> None:
    """``--peers`` and ``--interface``, shared by ``run`` and ``net``."""
    parser.add_argument(
        "--peers",
        type=_peer_list,
        default=[],
        metavar="ADDR[,ADDR]",
        help="distributed run: IPv4 addresses of the other hosts (comma or ; separated); "
        "needs --interface",
    )
    parser.add_argument(
        "--interface",
        default=None,
        metavar="NAME",
        help="distributed run: the network interface the peers are reached over (e.g. eth1); "
        "the nodes bind only it and loopback",
    )


def _peer_list(text: str) -> list[str]:
    return [peer for peer in re.split(r"[,;\s]+", text) if peer]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "net",
        help="DDS transport profile and firewall rules (README 'Security')",
        description="The network confinement of a run: the Fast DDS profile its nodes use, "
        "and the nftables rules a distributed run needs (Fast DDS without its security plugins "
        "accepts any sender that reaches its sockets).",
    )
    commands = parser.add_subparsers(dest="net_command", metavar="WHAT", required=True)
    profile = commands.add_parser(
        "profile",
        help="print the Fast DDS XML profile (loopback and shared memory; with --interface also "
        "that interface) and the environment that names it",
    )
    add_network_arguments(profile)
    profile.add_argument(
        "--out", type=Path, default=None, metavar="FILE", help="write the profile to FILE"
    )
    profile.set_defaults(handler=handle_profile)
    rules = commands.add_parser(
        "rules",
        help="print an nftables rule set: the run's DDS ports on --interface only from --peers",
    )
    add_network_arguments(rules)
    rules.add_argument(
        "--domain-id", type=int, required=True, metavar="N", help="the run's ROS_DOMAIN_ID"
    )
    rules.set_defaults(handler=handle_rules)
    tunnel = commands.add_parser(
        "wireguard",
        help="write the WireGuard configuration of an authenticated link between the hosts of a "
        "distributed run (keys generated with wg), one directory per host",
        description="Write, for each --host NAME=ADDRESS, DIR/NAME/INTERFACE.conf (wg-quick "
        "format, mode 0600: it holds the host's private key) with a tunnel address per host in "
        "--subnet, and print what to run on each host: bring the tunnel up (wg-quick; with "
        "WG_QUICK_USERSPACE_IMPLEMENTATION=wireguard-go where the kernel has no WireGuard), run "
        "with --peers set to the other hosts' tunnel addresses and --interface INTERFACE, and "
        "apply 'net rules' for that interface. Every datagram on the tunnel is authenticated by "
        "the sender's key, so a host on the link that forges a peer's address reaches nothing.",
    )
    tunnel.add_argument(
        "--host",
        action="append",
        required=True,
        metavar="NAME=ADDRESS",
        help="a host of the run and the address the others reach it at (two or more)",
    )
    tunnel.add_argument("--out", type=Path, required=True, metavar="DIR")
    tunnel.add_argument(
        "--subnet", default="10.201.0.0/24", help="the tunnel's addresses (default 10.201.0.0/24)"
    )
    tunnel.add_argument("--port", type=int, default=51820, help="WireGuard's UDP port")
    tunnel.add_argument(
        "--interface", default="hybrid0", help="the tunnel interface's name (default hybrid0)"
    )
    tunnel.add_argument("--domain-id", type=int, default=42, metavar="N", help="for the printout")
    tunnel.set_defaults(handler=handle_wireguard)


def handle_profile(args: argparse.Namespace) -> int:
    from ros_nodes.launcher.transport import PROFILE_ENV, Network, transport_profile

    network = Network(tuple(args.peers), args.interface)
    text = transport_profile(network.addresses())
    if args.out is None:
        print(text, end="")
        return 0
    args.out.write_text(text)
    print(f"export {PROFILE_ENV}={args.out.resolve()}")
    print("export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST")
    if network.distributed:
        print(f"export ROS_STATIC_PEERS='{';'.join(network.peers)}'")
    return 0


def handle_wireguard(args: argparse.Namespace) -> int:
    from ros_nodes.launcher import wireguard

    hosts = wireguard.parse_hosts(args.host)
    link = wireguard.plan(hosts, args.subnet, args.port, args.interface)
    for path in wireguard.write(link, args.out):
        print(f"wrote {path}")
    print(wireguard.instructions(link, args.out, args.domain_id), end="")
    return 0


def handle_rules(args: argparse.Namespace) -> int:
    from ros_nodes.launcher.firewall import nft_rules
    from ros_nodes.launcher.transport import Network
    from sim_core.errors import ConfigError

    network = Network(tuple(args.peers), args.interface)
    if not network.distributed:
        raise ConfigError("net rules needs --peers and --interface")
    if not 0 <= args.domain_id <= 232:
        raise ConfigError(f"--domain-id = {args.domain_id}: expected 0 to 232")
    print(nft_rules(network, args.domain_id), end="")
    return 0
