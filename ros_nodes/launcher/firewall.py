"""Host firewall rules: only loopback and the named peers reach the run's DDS ports.

Fast DDS without its security plugins cannot refuse a datagram by its sender: any host that
reaches an address a run binds can publish, subscribe and call services. And Linux delivers a
datagram for one of the host's addresses whatever interface it came in on, so a host behind
another interface that routes to the peer link's address reaches the run too. The nftables rule
set printed by :func:`nft_rules` (``hybrid-tunnel net rules``) closes both on the host: UDP to the
run's DDS ports is accepted on loopback and, on the run's interface, from the peers, and dropped
on every other interface and from everyone else, whatever the destination address.
:func:`local_rules` is the single-machine set (loopback only), which the launcher installs itself
for the run's lifetime when it may (root and ``nft``: :func:`install`).

The ports (RTPS 2.2, section 9.6.1.1, Fast DDS's defaults) are the domain's block
``7400 + 250 d`` to ``7400 + 250 d + 249`` (discovery and user unicast ``7410 + 2 p`` and
``7411 + 2 p`` per participant ``p``, multicast ``7400 + 250 d``) and the unique-flow ports
``7000`` to ``7399`` some readers bind. Shared memory is not touched.
"""

from __future__ import annotations

import os
import shutil
import subprocess

from ros_nodes.launcher.transport import Network

PORT_BASE = 7400
DOMAIN_GAIN = 250
UNIQUE_FLOW_PORTS = (7000, PORT_BASE - 1)
MAX_PORT = 65535


def domain_ports(domain_id: int) -> tuple[int, int]:
    """First and last UDP port of domain ``domain_id``'s block (capped at 65535)."""
    first = PORT_BASE + DOMAIN_GAIN * domain_id
    return first, min(first + DOMAIN_GAIN - 1, MAX_PORT)


def table_name(domain_id: int) -> str:
    return f"hybrid_tunnel_d{domain_id}"


def nft_rules(network: Network, domain_id: int) -> str:
    """An ``nft -f`` rule set for ``network`` (peers and interface) and ``domain_id``.

    Applying it again replaces the table (it is declared, deleted and declared anew), so the
    text is idempotent; ``nft delete table inet hybrid_tunnel_d<N>`` removes it.
    """
    if not network.distributed or network.interface is None:
        raise ValueError("firewall rules need the peers and the interface of a distributed run")
    ports = _ports(domain_id)
    peers = ", ".join(network.peers)
    interface = network.interface
    return _rule_set(
        f"ROS domain {domain_id} on lo, and on {interface} only from {peers}",
        table_name(domain_id),
        ports,
        [f'iifname "{interface}" udp dport {{ {ports} }} ip saddr {{ {peers} }} accept'],
    )


def _rule_set(comment: str, table: str, ports: str, admitted: list[str]) -> str:
    """An idempotent ``inet`` table (declared, deleted, declared anew) whose input chain accepts
    the DDS ``ports`` on loopback and by the ``admitted`` rules, and drops them otherwise."""
    rules = "\n".join(
        f"    {rule}" for rule in (f'iifname "lo" udp dport {{ {ports} }} accept', *admitted)
    )
    return f"""# hybrid-tunnel: {comment}
table inet {table}
delete table inet {table}
table inet {table} {{
  chain input {{
    type filter hook input priority filter - 10; policy accept;
{rules}
    udp dport {{ {ports} }} counter drop
  }}
}}
"""


def _ports(domain_id: int) -> str:
    first, last = domain_ports(domain_id)
    return f"{UNIQUE_FLOW_PORTS[0]}-{UNIQUE_FLOW_PORTS[1]}, {first}-{last}"


def local_table_name(domain_id: int) -> str:
    return f"hybrid_tunnel_local_d{domain_id}"


def local_rules(domain_id: int) -> str:
    """The single-machine rule set: the domain's DDS ports on loopback only (idempotent, as
    :func:`nft_rules`)."""
    return _rule_set(
        f"ROS domain {domain_id} on loopback only (for the run's lifetime)",
        local_table_name(domain_id),
        _ports(domain_id),
        [],
    )


def can_install() -> bool:
    """Whether this process may install rules: root and the ``nft`` command."""
    return os.geteuid() == 0 and shutil.which("nft") is not None


def install(rules: str) -> str:
    """Apply an ``nft -f`` rule set; "" when done, else what nft said."""
    done = subprocess.run(
        ["nft", "-f", "-"], input=rules, capture_output=True, text=True, timeout=20, check=False
    )
    return "" if done.returncode == 0 else (done.stderr.strip() or f"exit {done.returncode}")


def remove(table: str) -> None:
    """Delete an ``inet`` table (nothing if it is gone)."""
    subprocess.run(
        ["nft", "delete", "table", "inet", table], capture_output=True, timeout=20, check=False
    )
