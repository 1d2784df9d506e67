"""The transport profile, the network options and the nftables rules, without ROS.

Reference values: the RTPS 2.2 port mapping (section 9.6.1.1) with Fast DDS's defaults
PB = 7400, DG = 250, d0 = 0, d1 = 10, d3 = 11, PG = 2: discovery unicast 7400 + 250 d + 10 + 2 p,
user unicast 7400 + 250 d + 11 + 2 p, multicast 7400 + 250 d.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ros_nodes.launcher.firewall import domain_ports, nft_rules
from ros_nodes.launcher.transport import (
    PROFILE_ENV,
    Network,
    Transport,
    apply_transport,
    transport_profile,
)
from sim_core.errors import ConfigError

NS = {"dds": "http://www.eprosima.com"}


def test_profile_has_shm_and_whitelisted_udp_and_no_builtins() -> None:
    root = ET.fromstring(transport_profile(("127.0.0.1", "10.0.0.5")))
    descriptors = root.findall(".//dds:transport_descriptor", NS)
    kinds = {
        d.findtext("dds:transport_id", None, NS): d.findtext("dds:type", None, NS)
        for d in descriptors
    }
    assert sorted(kinds.values()) == ["SHM", "UDPv4"], kinds
    udp = next(d for d in descriptors if d.findtext("dds:type", None, NS) == "UDPv4")
    whitelist = [a.text for a in udp.findall("dds:interfaceWhiteList/dds:address", NS)]
    assert whitelist == ["127.0.0.1", "10.0.0.5"]
    participant = root.find(".//dds:participant", NS)
    assert participant is not None and participant.get("is_default_profile") == "true"
    used = [t.text for t in participant.findall("dds:rtps/dds:userTransports/dds:transport_id", NS)]
    assert sorted(used) == sorted(kinds), (used, kinds)
    assert participant.findtext("dds:rtps/dds:useBuiltinTransports", None, NS) == "false"


def test_single_machine_network_binds_loopback_only() -> None:
    assert Network().addresses() == ("127.0.0.1",)
    assert not Network().distributed


@pytest.mark.parametrize(
    ("peers", "interface", "needle"),
    [
        (("10.0.0.300",), "lo", "expected an IPv4 address"),
        (("host.example",), "lo", "expected an IPv4 address"),
        (("10.0.0.2",), None, "go together"),
        ((), "lo", "go together"),
    ],
)
def test_bad_network_options_are_refused(
    peers: tuple[str, ...], interface: str | None, needle: str
) -> None:
    with pytest.raises(ConfigError, match=needle):
        Network(peers, interface)


def test_an_interface_without_an_address_is_refused() -> None:
    with pytest.raises(ConfigError, match="--interface no_such_if0: no IPv4 address"):
        Network(("10.0.0.2",), "no_such_if0").addresses()


def test_loopback_interface_address() -> None:
    assert Network(("10.0.0.2",), "lo").addresses() == ("127.0.0.1",)


def test_apply_transport_names_the_profile_or_drops_it(tmp_path: Path) -> None:
    env = {PROFILE_ENV: "/elsewhere.xml", "ROS_STATIC_PEERS": "10.9.9.9"}
    path = apply_transport(env, Transport.CONFINED, Network(), tmp_path)
    assert path is not None and env[PROFILE_ENV] == str(path) and path.is_file()
    assert "ROS_STATIC_PEERS" not in env, env
    env = {PROFILE_ENV: "/elsewhere.xml"}
    assert (
        apply_transport(env, Transport.RMW, Network(("10.0.0.2", "10.0.0.3"), "lo"), tmp_path)
        is None
    )
    assert env == {"ROS_STATIC_PEERS": "10.0.0.2;10.0.0.3"}


@pytest.mark.parametrize("domain_id", [0, 42, 232])
def test_domain_ports_hold_every_participants_unicast_ports(domain_id: int) -> None:
    first, last = domain_ports(domain_id)
    assert first == 7400 + 250 * domain_id  # the multicast discovery port
    for participant in (0, 1, 24):
        for offset in (10, 11):  # discovery and user unicast
            port = 7400 + 250 * domain_id + offset + 2 * participant
            assert port > 65535 or first <= port <= last, (domain_id, participant, port)
    assert last <= 65535


def test_nft_rules_admit_the_peers_and_drop_the_rest() -> None:
    text = nft_rules(Network(("10.0.0.2", "10.0.0.3"), "eth1"), 42)
    accept = 'iifname "eth1" udp dport { 7000-7399, 17900-18149 } ip saddr { 10.0.0.2, 10.0.0.3 }'
    assert accept + " accept" in text, text
    assert '\n    iifname "lo" udp dport { 7000-7399, 17900-18149 } accept' in text, text
    # dropped on every interface, whatever the destination address: not only on eth1
    assert "\n    udp dport { 7000-7399, 17900-18149 } counter drop" in text, text
    assert text.rindex("accept\n") < text.index("drop\n")
    with pytest.raises(ValueError):
        nft_rules(Network(), 42)


@pytest.mark.skipif(shutil.which("nft") is None, reason="nft (nftables) is not installed")
def test_nft_accepts_the_rules_printed_by_the_cli() -> None:
    args = ["net", "rules", "--peers", "10.0.0.2,10.0.0.3", "--interface", "eth1"]
    printed = subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", *args, "--domain-id", "7"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    checked = subprocess.run(
        ["nft", "--check", "-f", "-"],
        input=printed,
        capture_output=True,
        text=True,
        timeout=20,
        check=False,
    )
    if checked.returncode != 0 and "Operation not permitted" in checked.stderr:
        pytest.skip("nft --check needs CAP_NET_ADMIN")
    assert checked.returncode == 0, checked.stderr + printed
