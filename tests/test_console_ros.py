"""Foxglove live: a client speaking the Foxglove WebSocket protocol receives the console's
channels during a lockstep run (``run --foxglove``), with their JSON schemas, and the layout file
in docs names only channels the server advertises."""

from __future__ import annotations

import asyncio
import json
import re
import struct
from pathlib import Path

import pytest

from tests.ros_harness import start_cli

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parent.parent
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
MESSAGE_DATA = 0x01
"""Binary opcode of a message: opcode (u8), subscription id (u32), log time (u64 ns), payload."""


async def _receive(url: str, per_channel: int) -> tuple[dict[str, dict], dict[str, list]]:
    import aiohttp

    channels: dict[int, dict] = {}
    messages: dict[str, list] = {}
    async with (
        aiohttp.ClientSession() as session,
        session.ws_connect(url, protocols=SUBPROTOCOLS) as ws,
    ):
        while len(channels) < 3:
            frame = await ws.receive(timeout=30)
            if frame.type == aiohttp.WSMsgType.TEXT:
                data = json.loads(frame.data)
                if data.get("op") == "advertise":
                    for channel in data["channels"]:
                        channels[channel["id"]] = channel
        subscriptions = [{"id": i, "channelId": c} for i, c in enumerate(channels)]
        await ws.send_str(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
        topic_of = {s["id"]: channels[s["channelId"]]["topic"] for s in subscriptions}
        while min((len(messages.get(t, [])) for t in topic_of.values()), default=0) < per_channel:
            frame = await ws.receive(timeout=30)
            if frame.type == aiohttp.WSMsgType.BINARY and frame.data[0] == MESSAGE_DATA:
                _, subscription, log_ns = struct.unpack_from("<BIQ", frame.data)
                payload = json.loads(frame.data[13:])
                messages.setdefault(topic_of[subscription], []).append((log_ns, payload))
    return {c["topic"]: c for c in channels.values()}, messages


@pytest.mark.timeout(300)
def test_foxglove_client_receives_the_console_channels(tmp_path):
    process = start_cli(
        [
            "run",
            "feedback",
            "--clock",
            "lockstep",
            "--duration",
            "4",
            "--out",
            str(tmp_path / "run"),
            "--foxglove",
            "--foxglove-port",
            "0",
            "--console-port",
            "0",
        ]
    )
    try:
        assert process.stdout is not None
        output = []
        url = None
        for line in process.stdout:
            output.append(line)
            match = re.search(r"foxglove live: (ws://\S+)", line)
            if match:
                url = match.group(1)
                break
        assert url, "".join(output)
        channels, messages = asyncio.run(_receive(url, per_channel=3))
        rest, _ = process.communicate(timeout=240)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, "".join(output) + rest
    assert set(channels) == {"/console/motion", "/console/loads", "/console/state"}
    for topic, channel in channels.items():
        assert channel["encoding"] == "json" and channel["schemaEncoding"] == "jsonschema", topic
        schema = json.loads(channel["schema"])
        for _, payload in messages[topic]:
            assert set(payload) <= set(schema["properties"]), (topic, payload)
    times = [log_ns for log_ns, _ in messages["/console/motion"]]
    assert times == sorted(times) and times[-1] > times[0], times
    assert all(payload["state"] for _, payload in messages["/console/state"])
    layout = json.loads((REPO / "docs" / "foxglove_layout.json").read_text())
    for panel in layout["configById"].values():
        for path in [p["value"] for p in panel.get("paths", [])] + [panel.get("topicPath", "")]:
            if path:
                topic, _, field = path.partition(".")
                assert topic in channels, path
                if field:
                    assert field in json.loads(channels[topic]["schema"])["properties"], path


@pytest.mark.timeout(120)
def test_console_command_alone_serves_the_page_and_says_when_no_supervisor_answers(tmp_path):
    """``hybrid-tunnel console`` attached to an empty domain: the page is served, its hello
    names the config's stroke, and a button press is answered (no supervisor), not lost."""
    import aiohttp

    from ros_nodes import launcher

    lease = launcher.reserve_domain_id(None, 170, 229)
    process = start_cli(
        [
            "console",
            "--domain-id",
            str(lease.domain_id),
            "--port",
            "0",
            "--runs-dir",
            str(tmp_path),
            "--duration",
            "7",
        ]
    )
    try:
        assert process.stdout is not None
        url = None
        output = []
        for line in process.stdout:
            output.append(line)
            match = re.search(r"console on (http://\S+)", line)
            if match:
                url = match.group(1)
                break
        assert url, "".join(output)

        async def talk() -> tuple[str, dict, dict]:
            async with aiohttp.ClientSession() as session:
                async with session.get(url) as page:
                    html = await page.text()
                async with session.ws_connect(url.rstrip("/") + "/ws") as ws:
                    hello = json.loads((await ws.receive(timeout=10)).data)
                    await ws.send_str(json.dumps({"type": "command", "command": "arm", "id": 1}))
                    while True:
                        frame = json.loads((await ws.receive(timeout=20)).data)
                        if frame["type"] == "reply":
                            return html, hello, frame

        html, hello, reply = asyncio.run(talk())
    finally:
        process.send_signal(2)
        try:
            process.wait(timeout=20)
        finally:
            if process.poll() is None:
                process.kill()
            lease.release()
    assert "E-STOP" in html
    assert hello["type"] == "hello" and hello["read_only"] is False
    assert hello["limits"]["heave"] == [-0.1, 0.1], hello["limits"]  # default stroke, m
    assert hello["duration_s"] == 7.0  # the chart's axis follows --duration
    assert hello["reference"]["t_s"][-1] > 6.9  # and the reference is drawn to its end
    assert reply == {
        "type": "reply",
        "id": 1,
        "command": "arm",
        "ok": False,
        "message": "supervisor not reachable",
    }


TOKEN = "s3cret-token-0123456789-abc"


def _listening(port: int) -> list[str]:
    """Local addresses (dotted IPv4) with a socket listening on ``port`` (from /proc/net/tcp)."""
    found = []
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        address, hex_port = fields[1].split(":")
        if int(hex_port, 16) == port and fields[3] == "0A":  # LISTEN
            found.append(".".join(str(int(address[i : i + 2], 16)) for i in (6, 4, 2, 0)))
    return found


@pytest.mark.timeout(300)
def test_a_remote_console_keeps_its_token_out_of_the_run_and_foxglove_on_loopback(
    tmp_path, monkeypatch
):
    """A bind beyond loopback with the token in the environment: the page listens on 0.0.0.0,
    Foxglove (no token in its protocol) on 127.0.0.1 only, and no file of the run directory (its
    logs and the console's parameters included) holds the token."""
    from ros_nodes.console.server import TOKEN_ENV

    monkeypatch.setenv(TOKEN_ENV, TOKEN)
    out = tmp_path / "run"
    process = start_cli(
        [
            "run",
            "feedback",
            "--clock",
            "lockstep",
            "--duration",
            "0.5",
            "--out",
            str(out),
            "--foxglove",
            "--foxglove-port",
            "0",
            "--console-port",
            "0",
            "--console-host",
            "0.0.0.0",
            "--console-allow-remote",
        ]
    )
    try:
        assert process.stdout is not None
        output: list[str] = []
        for line in process.stdout:
            output.append(line)
            if "console: http" in line:
                break
        text = "".join(output)
        foxglove_port = int(re.search(r"foxglove live: ws://127\.0\.0\.1:(\d+)", text).group(1))
        console_port = int(re.search(r"console: http://0\.0\.0\.0:(\d+)", text).group(1))
        foxglove_addresses = _listening(foxglove_port)
        console_addresses = _listening(console_port)
        rest, _ = process.communicate(timeout=240)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, text + rest
    assert foxglove_addresses == ["127.0.0.1"], foxglove_addresses
    assert console_addresses == ["0.0.0.0"], console_addresses
    files = [path for path in out.rglob("*") if path.is_file()]
    assert any(path.name == "console_params.yaml" for path in files), files
    holding = [str(path) for path in files if TOKEN.encode() in path.read_bytes()]
    assert not holding, f"the token is in {holding}"


def test_the_console_node_has_no_token_parameter_and_serves_with_the_environments(
    tmp_path, monkeypatch
):
    from rclpy.parameter import Parameter

    from ros_nodes.console.server import HOSTS_ENV, TOKEN_ENV
    from ros_nodes.nodes.console import Console
    from tests.ros_harness import NodeSet

    monkeypatch.setenv(TOKEN_ENV, TOKEN)
    monkeypatch.setenv(HOSTS_ENV, "rig.lab.example")
    nodes = NodeSet(tmp_path)
    try:
        console = Console(
            context=nodes.observer().context, parameter_overrides=[Parameter("port", value=0)]
        )
        try:
            assert not console.has_parameter("token")
            assert not any("token" in name for name in console._parameters)
            assert console.server.token == TOKEN
            assert "rig.lab.example" in console.server.allowed_hosts
        finally:
            console.close()
            console.destroy_node()
    finally:
        nodes.close()
