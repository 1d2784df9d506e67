"""The confinement is checked before a run arms: a DDS socket bound beyond loopback refuses it.

The socket reader is checked against processes that bind what the test chooses (the wildcard,
loopback, IPv6, a participant's port pair, a port bound twice, a lone port of the ephemeral
range as the rmw's send sockets take them); the launcher against a run whose
transport profile is broken on purpose (its UDP transport without the address list, so Fast DDS
binds the domain's ports on 0.0.0.0: the hole a reordered or changed profile would open).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ros_nodes.launcher import firewall, sockets
from tests.ros_harness import TEST_DOMAINS

REPO = Path(__file__).resolve().parent.parent


def _holder(sockets_to_bind: list[tuple[int, int, str, int]]) -> subprocess.Popen[str]:
    """A process holding sockets bound to (family, kind, address, port) (TCP ones listening,
    every one with SO_REUSEADDR, so a port may be bound on loopback and wider); it prints the
    ports it got."""
    plain = [
        (int(family), int(kind), address, port) for family, kind, address, port in sockets_to_bind
    ]
    script = textwrap.dedent(
        f"""
        import socket, sys
        held = []
        for family, kind, address, port in {plain!r}:
            s = socket.socket(family, kind)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((address, port))
            if kind == socket.SOCK_STREAM:
                s.listen()
            held.append(s)
        print(" ".join(str(s.getsockname()[1]) for s in held), flush=True)
        sys.stdin.read()
        """
    )
    return subprocess.Popen(
        [sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )


def _exposed(binds: list[tuple[int, int, str, int]], allowed: tuple[str, ...] = ()):
    holder = _holder(binds)
    try:
        assert holder.stdout is not None
        assert holder.stdout.readline().strip(), "the holder bound nothing"
        block = firewall.domain_ports(DOMAIN)
        found = sockets.exposed({"node": holder.pid}, block, [FIXED], allowed)
        return sorted(str(entry.socket) for entry in found), holder.pid
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=30)


DOMAIN = TEST_DOMAINS[0] + 7
UDP = (socket.AF_INET, socket.SOCK_DGRAM)
UDP6 = (socket.AF_INET6, socket.SOCK_DGRAM)
TCP6 = (socket.AF_INET6, socket.SOCK_STREAM)
FIRST, LAST = firewall.domain_ports(DOMAIN)
P = FIRST + 10 + 2 * 3  # participant 3's discovery port; P + 1 its user port
Q = P + 20  # participant 13's
FIXED = (7390, 7399)
"""A range of fixed ports like the unique-flow ones (7000-7399), at the end of it: the running
participants of this machine take unique-flow ports from 7000 up, and a port they hold would not
bind here."""


@pytest.mark.parametrize(
    ("binds", "expected"),
    [
        # a transport without the address list: a participant's pair on the wildcard
        (
            [(*UDP, "0.0.0.0", P), (*UDP, "0.0.0.0", P + 1)],
            [f"UDP 0.0.0.0:{P}", f"UDP 0.0.0.0:{P + 1}"],
        ),
        ([(*UDP6, "::", P), (*UDP6, "::", P + 1)], [f"UDP [::]:{P}", f"UDP [::]:{P + 1}"]),
        # loopback first in the tables, then a wildcard pair: each socket judged, none skipped
        (
            [
                *((*UDP, "127.0.0.1", port) for port in (P, P + 1)),
                *((*UDP6, "::", port) for port in (Q, Q + 1)),
            ],
            [f"UDP [::]:{Q}", f"UDP [::]:{Q + 1}"],
        ),
        ([(*UDP6, "::1", P), (*UDP6, "::1", P + 1)], []),  # IPv6 loopback, read as such
        # the ends of the ranges
        ([(*UDP, "0.0.0.0", FIXED[0])], [f"UDP 0.0.0.0:{FIXED[0]}"]),
        ([(*UDP, "0.0.0.0", FIXED[1])], [f"UDP 0.0.0.0:{FIXED[1]}"]),
        (
            [(*UDP, "0.0.0.0", LAST - 1), (*UDP, "0.0.0.0", LAST)],
            [f"UDP 0.0.0.0:{LAST - 1}", f"UDP 0.0.0.0:{LAST}"],
        ),
        # the profile's: the pair on loopback only
        ([(*UDP, "127.0.0.1", P), (*UDP, "127.0.0.1", P + 1)], []),
        # the same receiving port bound wider too (SO_REUSEADDR)
        ([(*UDP, "127.0.0.1", P), (*UDP, "0.0.0.0", P)], [f"UDP 0.0.0.0:{P}"]),
        # the two multicast ports (a multicast listener), and a unique-flow port, beyond loopback
        (
            [(*UDP, "0.0.0.0", FIRST), (*UDP, "0.0.0.0", FIRST + 1)],
            [f"UDP 0.0.0.0:{FIRST}", f"UDP 0.0.0.0:{FIRST + 1}"],
        ),
        ([(*UDP, "0.0.0.0", FIXED[0] + 3)], [f"UDP 0.0.0.0:{FIXED[0] + 3}"]),
        (  # a fixed port first, then a pair of the block: both judged
            [(*UDP, "0.0.0.0", FIXED[0] + 5), (*UDP, "0.0.0.0", P), (*UDP, "0.0.0.0", P + 1)],
            [f"UDP 0.0.0.0:{FIXED[0] + 5}", f"UDP 0.0.0.0:{P}", f"UDP 0.0.0.0:{P + 1}"],
        ),
        ([(*TCP6, "::", FIXED[0] + 4)], [f"TCP [::]:{FIXED[0] + 4}"]),
        # a send-only socket that took a port of the block from the ephemeral range: alone
        ([(*UDP, "0.0.0.0", P)], []),
        ([(*UDP, "0.0.0.0", FIRST)], []),
        ([(*UDP, "0.0.0.0", P), (*UDP, "127.0.0.2", P + 1)], []),  # not one address
        ([(*UDP, "0.0.0.0", 0)], []),
    ],
)
def test_a_receiving_dds_socket_beyond_loopback_is_exposed(binds, expected):
    found, _ = _exposed(binds)
    assert found == sorted(expected)


def test_the_peer_address_is_allowed_in_a_distributed_run():
    binds = [(*UDP, "0.0.0.0", P), (*UDP, "0.0.0.0", P + 1)]
    assert _exposed(binds, ("0.0.0.0",))[0] == []
    assert len(_exposed(binds, ("10.0.0.1",))[0]) == 2
    holder = _holder([(*UDP, "0.0.0.0", FIXED[0] + 6), *binds])  # entries name node and pid
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip()
        found = sockets.exposed({"model": holder.pid}, (FIRST, LAST), [FIXED], ())
        assert [str(entry) for entry in found] == [
            f"model (pid {holder.pid}) UDP 0.0.0.0:{FIXED[0] + 6}",
            f"model (pid {holder.pid}) UDP 0.0.0.0:{P}",
            f"model (pid {holder.pid}) UDP 0.0.0.0:{P + 1}",
        ]
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=30)
    _, pid = _exposed([(*UDP, "127.0.0.1", 0)])
    assert sockets.bound_sockets(pid) == []  # gone: nothing, no error


HOLE = """
import sys
from ros_nodes.launcher import transport
confined = transport.transport_profile
def without_the_address_list(addresses):
    text = confined(addresses)
    start, end = text.index("<interfaceWhiteList>"), text.index("</interfaceWhiteList>")
    return text[:start] + text[end + len("</interfaceWhiteList>"):]
transport.transport_profile = without_the_address_list
from ros_nodes.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.timeout(300)
def test_a_profile_that_binds_beyond_loopback_refuses_to_arm(tmp_path):
    command = [sys.executable, "-c", HOLE, "run", "feedback", "--clock", "lockstep"]
    result = subprocess.run(
        [*command, "--duration", "1", "--out", str(tmp_path / "runs")],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=240,
        env={**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
        check=False,
    )
    output = result.stdout + result.stderr
    assert result.returncode == 1, output
    assert "refusing to arm: the confinement does not hold" in output, output
    assert "UDP 0.0.0.0:" in output, output
    assert "running (" not in output, output  # nothing armed, nothing ran


_TABLE_PROBE = """
import json, subprocess, sys
sys.path.insert(0, sys.argv[2])
from ros_nodes.launcher import firewall
from ros_nodes.launcher.domains import reserve_domain_id
from ros_nodes.launcher.phases import remove_domain_table

domain = int(sys.argv[1])
table = firewall.local_table_name(domain)
def tables():
    return subprocess.run(["nft", "list", "tables"], capture_output=True, text=True).stdout
rig_a = reserve_domain_id(domain, namespace="/rig_a")
rig_b = reserve_domain_id(domain, namespace="/rig_b")
installed = firewall.install(firewall.local_rules(domain))
rig_b.release()  # rig_b's run ends while rig_a's still runs
first = remove_domain_table(domain, table)
after_first = tables()
rig_a.release()
last = remove_domain_table(domain, table)
print(json.dumps({"installed": installed, "first": first, "after_first": after_first,
                  "last": last, "after_last": tables(), "table": table}))
"""


def test_the_domains_firewall_table_stays_until_the_last_run_of_the_domain_ends():
    """Runs under two namespaces share a domain and its loopback-only nft table: the first to
    end leaves it for the other, the last removes it (in a network namespace of its own)."""
    from ros_nodes import launcher
    from tests import netns

    reason = netns.unavailable("nft")
    if reason is not None:
        pytest.skip(reason)
    lease = launcher.reserve_domain_id(None, *TEST_DOMAINS)
    domain = lease.domain_id
    lease.release()
    name = f"ht_fw_{os.getpid()}"
    netns.run("ip", "netns", "add", name)
    try:
        done = netns.run(
            "ip",
            "netns",
            "exec",
            name,
            sys.executable,
            "-c",
            _TABLE_PROBE,
            str(domain),
            str(Path(__file__).resolve().parent.parent),
            check=False,
        )
    finally:
        netns.run("ip", "netns", "del", name, check=False)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["installed"] == "", result
    assert result["first"] is False and result["table"] in result["after_first"], result
    assert result["last"] is True and result["table"] not in result["after_last"], result
