"""The confinement is checked before a run arms: a DDS socket bound beyond loopback refuses it.

The socket reader is checked against processes that bind what the test chooses (a wildcard, a
loopback, an IPv6 wildcard, a port outside the domain's); the launcher against a run whose
transport profile is broken on purpose (its UDP transport without the address list, so Fast DDS
binds the domain's ports on 0.0.0.0: the hole a reordered or changed profile would open).
"""

from __future__ import annotations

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


def _holder(family: int, kind: int, address: str, port: int) -> subprocess.Popen[str]:
    """A process holding one socket bound to (address, port), listening if TCP."""
    script = textwrap.dedent(
        f"""
        import socket, sys
        s = socket.socket({family}, {kind})
        s.bind(({address!r}, {port}))
        if {kind} == socket.SOCK_STREAM:
            s.listen()
        print(s.getsockname()[1], flush=True)
        sys.stdin.read()
        """
    )
    return subprocess.Popen(
        [sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )


@pytest.mark.parametrize(
    ("family", "kind", "address", "in_range", "found"),
    [
        (socket.AF_INET, socket.SOCK_DGRAM, "0.0.0.0", True, "UDP 0.0.0.0"),
        (socket.AF_INET, socket.SOCK_DGRAM, "127.0.0.1", True, ""),
        (socket.AF_INET6, socket.SOCK_DGRAM, "::", True, "UDP [::]"),
        (socket.AF_INET6, socket.SOCK_STREAM, "::", True, "TCP [::]"),
        (socket.AF_INET, socket.SOCK_STREAM, "127.0.0.1", True, ""),
        (socket.AF_INET, socket.SOCK_DGRAM, "0.0.0.0", False, ""),  # a send socket's port
    ],
)
def test_a_socket_on_a_domain_port_beyond_loopback_is_exposed(
    family, kind, address, in_range, found
):
    domain = TEST_DOMAINS[0] + 7
    first, last = firewall.domain_ports(domain)
    port = first + 123 if in_range else 0  # 0: an ephemeral port, outside every DDS range
    holder = _holder(family, kind, address, port)
    try:
        assert holder.stdout is not None
        bound = int(holder.stdout.readline())
        result = sockets.exposed({"node": holder.pid}, [(first, last)], ())
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=30)
    if found:
        assert [str(entry) for entry in result] == [f"node (pid {holder.pid}) {found}:{bound}"]
    else:
        assert result == [], result


def test_the_peer_address_is_allowed_in_a_distributed_run():
    domain = TEST_DOMAINS[0] + 8
    first, last = firewall.domain_ports(domain)
    holder = _holder(socket.AF_INET, socket.SOCK_DGRAM, "0.0.0.0", first + 5)
    try:
        assert holder.stdout is not None
        holder.stdout.readline()
        assert sockets.exposed({"n": holder.pid}, [(first, last)], ("0.0.0.0",)) == []
        assert sockets.exposed({"n": holder.pid}, [(first, last)], ("10.0.0.1",))
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=30)
    assert sockets.bound_sockets(holder.pid) == []  # gone: nothing, no error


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
