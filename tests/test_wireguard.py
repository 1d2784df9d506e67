"""``net wireguard``: one configuration per host, each naming every other host as its one peer
by key, tunnel address and endpoint. The link itself is tested between namespaces
(tests/test_distributed_peers.py); here the files and the input checks."""

from __future__ import annotations

import stat
import subprocess
import sys
from pathlib import Path

import pytest

from ros_nodes.launcher import wireguard
from sim_core.errors import ConfigError

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def fake_keys(monkeypatch):
    """Keys without wg: private 'key-N', public 'pub(key-N)'."""
    counter = iter(range(100))

    def fake(*args: str, stdin: str | None = None) -> str:
        if args == ("pubkey",):
            return f"pub({stdin})"
        assert args == ("genkey",), args
        return f"key-{next(counter)}"

    monkeypatch.setattr(wireguard, "_wg", fake)


def _sections(text: str) -> list[dict[str, str]]:
    sections: list[dict[str, str]] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if line.startswith("["):
            sections.append({"": line})
        elif "=" in line:
            key, value = (part.strip() for part in line.split("=", 1))
            sections[-1][key] = value
    return sections


def test_each_host_names_the_others_by_key_address_and_endpoint(tmp_path, fake_keys):
    hosts = wireguard.parse_hosts(["rig=192.168.10.12", "model=192.168.10.11", "obs=192.168.10.9"])
    link = wireguard.plan(hosts, "10.201.0.0/24", 51820, "hybrid0")
    wireguard.write(link, tmp_path / "first" / "try")  # a directory not there yet
    paths = wireguard.write(link, tmp_path)
    assert wireguard.write(link, tmp_path) == paths  # written again over the same files
    assert paths == [tmp_path / name / "hybrid0.conf" for name in ("rig", "model", "obs")]
    keys = {host.name: (host.private_key, host.public_key) for host in link.hosts}
    for index, (name, _) in enumerate(hosts):
        path = tmp_path / name / "hybrid0.conf"
        assert stat.S_IMODE(path.stat().st_mode) == 0o600  # it holds the private key
        interface, *peers = _sections(path.read_text())
        assert interface == {
            "": "[Interface]",
            "PrivateKey": keys[name][0],
            "Address": f"10.201.0.{index + 1}/24",
            "ListenPort": "51820",
        }
        others = [(n, a) for n, a in hosts if n != name]
        assert len(peers) == len(others)
        for peer, (other, endpoint) in zip(peers, others, strict=True):
            other_index = [n for n, _ in hosts].index(other)
            assert peer == {
                "": "[Peer]",
                "PublicKey": f"pub({keys[other][0]})",
                "AllowedIPs": f"10.201.0.{other_index + 1}/32",  # only its tunnel address
                "Endpoint": f"{endpoint}:51820",
            }
    text = wireguard.instructions(link, tmp_path, 42)
    assert "--peers 10.201.0.2,10.201.0.3 --interface hybrid0" in text, text


@pytest.mark.parametrize(
    ("items", "match"),
    [
        (["rig=192.168.10.12"], "two or more hosts"),
        (["rig=192.168.10.12", "rig=192.168.10.11"], "each with its own name"),
        (["rig=192.168.10.12", "model=192.168.10"], "IPv4 address"),
        (["rig 1=192.168.10.12", "model=192.168.10.11"], "NAME of letters"),
    ],
)
def test_bad_hosts_say_what_is_expected(items, match):
    with pytest.raises(ConfigError, match=match):
        wireguard.parse_hosts(items)


def test_bad_subnet_port_and_interface_say_so(fake_keys):
    hosts = wireguard.parse_hosts(["a=10.0.0.1", "b=10.0.0.2"])
    with pytest.raises(ConfigError, match="--subnet"):
        wireguard.plan(hosts, "10.201.0.0/33", 51820, "hybrid0")
    with pytest.raises(ConfigError, match="2 addresses for 3 hosts"):
        wireguard.plan([*hosts, ("c", "10.0.0.3")], "10.201.0.0/30", 51820, "hybrid0")
    for port in (0, 65536):
        with pytest.raises(ConfigError, match="--port"):
            wireguard.plan(hosts, "10.201.0.0/24", port, "hybrid0")
    for port in (1, 65535):
        assert wireguard.plan(hosts, "10.201.0.0/24", port, "hybrid0").port == port
    assert len(wireguard.plan(hosts, "10.201.0.0/30", 51820, "hybrid0").hosts) == 2  # exactly
    with pytest.raises(ConfigError, match="--interface"):
        wireguard.plan(hosts, "10.201.0.0/24", 51820, "a_name_far_too_long")


@pytest.mark.skipif(
    subprocess.run(["which", "wg"], capture_output=True, check=False).returncode != 0,
    reason="wg (wireguard-tools) is not installed",
)
def test_the_cli_writes_keys_wg_accepts(tmp_path):
    out = tmp_path / "wg"
    done = subprocess.run(
        [
            *(sys.executable, "-m", "ros_nodes.cli.main", "net", "wireguard", "--out", str(out)),
            *("--host", "rig=192.168.10.12", "--host", "model=192.168.10.11"),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    )
    assert "sudo wg-quick up" in done.stdout
    rig = _sections((out / "rig" / "hybrid0.conf").read_text())
    model = _sections((out / "model" / "hybrid0.conf").read_text())
    derived = subprocess.run(
        ["wg", "pubkey"], input=model[0]["PrivateKey"], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert rig[1]["PublicKey"] == derived  # the rig knows the model by the model's own key
    stripped = subprocess.run(
        ["wg-quick", "strip", str(out / "rig" / "hybrid0.conf")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert stripped.returncode == 0, stripped.stderr  # wg-quick reads the file
