"""The console's WebSocket protocol and its web server: every bad message refused, nothing leaks.

No ROS here: the server runs with a recording command handler, clients are aiohttp's.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from msgs_py import console_protocol as protocol
from msgs_py import topics
from sim_core.errors import ConfigError

TOKEN = "s3cret-token-0123456789"


@pytest.mark.parametrize(
    ("raw", "why"),
    [
        ("{not json", "not JSON"),
        ("[1, 2]", "JSON object"),
        ('{"type": "hello"}', "expected 'command'"),
        ('{"type": "command", "command": "launch"}', "expected one of"),
        ('{"type": "command", "command": 3}', "expected one of"),
        ('{"type": "command", "command": "arm", "pad": "' + "x" * 5000 + '"}', "at most"),
        (b"\xff\xfe", "not JSON"),
    ],
)
def test_malformed_messages_are_refused_with_the_reason(raw, why):
    with pytest.raises(protocol.ProtocolError, match=why):
        protocol.parse_command(raw, None)


def test_each_command_goes_to_its_supervisor_service():
    expected = {
        "arm": topics.SUPERVISOR_ARM,
        "start": topics.SUPERVISOR_START,
        "stop": topics.SUPERVISOR_STOP,
        "estop": topics.SUPERVISOR_ESTOP,
    }
    for name, service in expected.items():
        command = protocol.parse_command(json.dumps({"type": "command", "command": name}), None)
        assert (command.name, command.service) == (name, service)


@pytest.mark.parametrize("given", [None, "", "wrong", TOKEN[:-1], 42])
def test_a_token_server_refuses_commands_without_the_token(given):
    message = {"type": "command", "command": "estop"}
    if given is not None:
        message["token"] = given
    with pytest.raises(protocol.ProtocolError, match="read-only"):
        protocol.parse_command(json.dumps(message), TOKEN)
    ok = protocol.parse_command(json.dumps({**message, "token": TOKEN}), TOKEN)
    assert ok.name == "estop"


def test_samples_frame_turns_non_finite_values_into_null():
    row = [float("nan")] + [1.0] * (len(protocol.SERIES) - 1)
    frame = json.loads(protocol.samples_frame([0.5], [row]))
    assert frame["series"][protocol.SERIES[0]] == [None]
    assert frame["series"][protocol.SERIES[1]] == [1.0]
    assert frame["t_s"] == [0.5]


def test_binding_beyond_loopback_needs_the_option_and_a_token():
    from ros_nodes.console.server import check_bind

    check_bind("127.0.0.1", None, False)
    check_bind("::1", None, False)
    with pytest.raises(ConfigError, match="explicit option"):
        check_bind("0.0.0.0", TOKEN, False)
    with pytest.raises(ConfigError, match="token"):
        check_bind("0.0.0.0", None, True)
    with pytest.raises(ConfigError, match="token"):
        check_bind("192.0.2.1", "short", True)
    check_bind("0.0.0.0", TOKEN, True)


def test_run_files_are_only_summaries_and_plots_inside_the_runs_directory(tmp_path: Path):
    from ros_nodes.console.server import list_runs, run_file

    run = tmp_path / "runs" / "feedback-1"
    run.mkdir(parents=True)
    (run / "summary.json").write_text('{"final_state": "done"}')
    (run / "hybrid.png").write_bytes(b"png")
    (run / "params.yaml").write_text("secret: 1")
    (tmp_path / "outside.png").write_bytes(b"png")
    runs_dir = tmp_path / "runs"
    assert run_file(runs_dir, "feedback-1", "summary.json") == (run / "summary.json").resolve()
    assert run_file(runs_dir, "feedback-1", "hybrid.png") is not None
    for name in ("params.yaml", "../outside.png", "..", "metadata.yaml"):
        assert run_file(runs_dir, "feedback-1", name) is None, name
    assert run_file(runs_dir, "..", "outside.png") is None
    (listed,) = list_runs(runs_dir)
    assert listed == {
        "name": "feedback-1",
        "state": "done",
        "summary": True,
        "plots": ["hybrid.png"],
    }


# --- the server over real sockets ---------------------------------------------------------


class _Server:
    def __init__(self, token: str | None, runs_dir: Path) -> None:
        from ros_nodes.console.server import ConsoleServer

        self.commands: list[protocol.Command] = []

        def on_command(command: protocol.Command, reply) -> None:
            self.commands.append(command)
            reply(protocol.reply_frame(command.name, command.request_id, True, "fake ok"))

        self.server = ConsoleServer(
            host="127.0.0.1",
            port=0,
            token=token,
            runs_dir=runs_dir,
            hello=lambda read_only: json.dumps({"type": "hello", "read_only": read_only}),
            on_command=on_command,
        )
        self.port = self.server.start()

    def url(self, path: str) -> str:
        return f"http://127.0.0.1:{self.port}{path}"


async def _exchange(url: str, messages: list, origin: str | None = None) -> list:
    import aiohttp

    received = []
    headers = {"Origin": origin} if origin else {}
    async with (
        aiohttp.ClientSession() as session,
        session.ws_connect(url, headers=headers) as ws,
    ):
        received.append(json.loads((await ws.receive(timeout=10)).data))
        for message in messages:
            if isinstance(message, bytes):
                await ws.send_bytes(message)
            else:
                await ws.send_str(message)
            answer = await ws.receive(timeout=10)
            received.append(answer)
    return received


@pytest.fixture
def server(tmp_path: Path):
    served = _Server(TOKEN, tmp_path)
    yield served
    served.server.stop()


def test_server_refuses_bad_frames_and_keeps_serving(server: _Server):
    import aiohttp

    bad = [
        "{malformed",
        '{"type": "command", "command": "self_destruct", "token": "' + TOKEN + '"}',
        '{"type": "command", "command": "start"}',  # no token
        b"\x00\x01binary",
    ]
    received = asyncio.run(_exchange(server.url("/ws"), bad))
    assert received[0] == {"type": "hello", "read_only": True}  # no token in the URL
    for answer in received[1:]:
        assert answer.type == aiohttp.WSMsgType.TEXT
        assert json.loads(answer.data)["type"] == "error"
    assert server.commands == []
    assert server.server.refused_messages == len(bad)
    good = '{"type": "command", "command": "stop", "id": 7, "token": "' + TOKEN + '"}'
    received = asyncio.run(_exchange(server.url("/ws?token=" + TOKEN), [good]))
    assert received[0] == {"type": "hello", "read_only": False}
    reply = json.loads(received[1].data)
    assert (reply["type"], reply["id"], reply["ok"]) == ("reply", 7, True)
    assert [c.name for c in server.commands] == ["stop"]


def test_a_huge_frame_closes_that_socket_only(server: _Server):
    import aiohttp

    from ros_nodes.console.server import MAX_FRAME_BYTES

    (_, answer) = asyncio.run(_exchange(server.url("/ws"), ["x" * (MAX_FRAME_BYTES + 1)]))
    assert answer.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED)
    assert answer.type != aiohttp.WSMsgType.TEXT
    (hello,) = asyncio.run(_exchange(server.url("/ws"), []))  # the server is still there
    assert hello["type"] == "hello"


def test_a_page_from_another_site_cannot_open_the_socket(server: _Server):
    import aiohttp

    with pytest.raises(aiohttp.WSServerHandshakeError) as error:
        asyncio.run(_exchange(server.url("/ws"), [], origin="http://evil.example"))
    assert error.value.status == 403
    own = asyncio.run(_exchange(server.url("/ws"), [], origin=f"http://127.0.0.1:{server.port}"))
    assert own[0]["type"] == "hello"


def test_a_stalled_client_drops_frames_instead_of_growing(server: _Server):
    """A client that never reads: the server drops its oldest frames (bounded queue)."""
    import aiohttp

    from ros_nodes.console.server import CLIENT_QUEUE_FRAMES

    async def stall() -> None:
        async with (
            aiohttp.ClientSession() as session,
            session.ws_connect(server.url("/ws")) as ws,
        ):
            await ws.receive(timeout=10)  # hello; then read nothing more
            for _ in range(CLIENT_QUEUE_FRAMES * 20):
                server.server.broadcast("x" * 60000)
            deadline = asyncio.get_running_loop().time() + 10
            while server.server.dropped_frames == 0:
                assert asyncio.get_running_loop().time() < deadline, "no frame was dropped"
                await asyncio.sleep(0.05)

    asyncio.run(stall())
    assert server.server.dropped_frames > 0


def test_the_status_board_keeps_each_nodes_newest_report_and_the_supervisors_reason() -> None:
    from msgs_py.console_status import StatusBoard
    from msgs_py.convert import DiagnosticLevel, DiagnosticRecord

    board = StatusBoard("supervisor")
    board.seen(DiagnosticRecord(DiagnosticLevel.OK, "model", "ok", "", {"steps": "5"}), 10.0)
    board.seen(DiagnosticRecord(DiagnosticLevel.ERROR, "model", "bad", "", {"steps": "6"}), 11.0)
    board.seen(
        DiagnosticRecord(DiagnosticLevel.OK, "supervisor", "fault", "", {"reason": "why"}), 11.5
    )
    board.seen(DiagnosticRecord(DiagnosticLevel.OK, "supervisor", "fault", "", {}), 11.5)
    frame = json.loads(board.frame("fault", 12.25))
    assert frame == {
        "type": "status",
        "state": "fault",
        "reason": "why",  # kept while the supervisor's later reports carry none
        "nodes": {
            "model": {"level": 2, "message": "bad", "age_s": 1.25},
            "supervisor": {"level": 0, "message": "fault", "age_s": 0.75},
        },
        "values": {"model.steps": "6", "supervisor.reason": "why"},
    }


@pytest.mark.parametrize(("length", "accepted"), [(15, False), (16, True)])
def test_a_remote_bind_needs_a_token_of_at_least_16_characters(length, accepted):
    """docs/console.md: a bind beyond loopback needs a token of at least 16 characters."""
    from ros_nodes.console.server import check_bind

    token = "k" * length
    if accepted:
        check_bind("0.0.0.0", token, True)
    else:
        with pytest.raises(ConfigError, match="at least 16 characters"):
            check_bind("0.0.0.0", token, True)


def test_each_refused_cross_site_socket_is_counted(server: _Server):
    """refused_messages (on the console's diagnostics) counts every refusal: two pages from
    another site, two refusals."""
    import aiohttp

    for _ in range(2):
        with pytest.raises(aiohttp.WSServerHandshakeError):
            asyncio.run(_exchange(server.url("/ws"), [], origin="http://evil.example"))
    assert server.server.refused_messages == 2


def test_every_frame_to_a_stalled_client_is_delivered_or_counted_dropped(server: _Server):
    """A client that reads nothing while N frames are broadcast, then reads until a last marker
    frame: each frame either reached it or is counted in dropped_frames (the console's
    diagnostics), so dropped_frames = N + 1 - (frames received, marker included)."""
    import aiohttp

    from ros_nodes.console.server import CLIENT_QUEUE_FRAMES

    n = CLIENT_QUEUE_FRAMES * 20

    async def stall_then_read() -> int:
        async with (
            aiohttp.ClientSession() as session,
            session.ws_connect(server.url("/ws")) as ws,
        ):
            await ws.receive(timeout=10)  # hello; then read nothing until all are sent
            for i in range(n):
                server.server.broadcast(f"{i:06d}" + "x" * 60000)
            server.server.broadcast("end")  # fanned out after them (one loop, FIFO)
            received = 0
            while True:
                message = await ws.receive(timeout=10)
                assert message.type == aiohttp.WSMsgType.TEXT, message
                received += 1
                if message.data == "end":
                    return received

    received = asyncio.run(stall_then_read())
    assert server.server.dropped_frames == n + 1 - received > 0
