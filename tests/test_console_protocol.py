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
        "stamp_s": None,
        "reported_state": "",
        "supervisor_age_s": 0.75,
        "data_age_s": None,
        "stale": [],
        "nodes": {
            "model": {"level": 2, "message": "bad", "age_s": 1.25, "stale": False},
            "supervisor": {"level": 0, "message": "fault", "age_s": 0.75, "stale": False},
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


def test_a_silent_supervisor_node_or_data_stream_is_stale_beyond_the_heartbeat() -> None:
    from msgs_py.console_status import StatusBoard
    from msgs_py.convert import DiagnosticLevel, DiagnosticRecord

    board = StatusBoard("supervisor", heartbeat_s=2.0)
    ok = DiagnosticLevel.OK
    board.seen(DiagnosticRecord(ok, "supervisor", "running", "", {"state": "running"}), 10.0)
    board.seen(DiagnosticRecord(ok, "model", "ok", "", {}), 10.0)
    board.sample(10.0)
    assert board.stale(11.9, data_expected=True) == []
    board.seen(DiagnosticRecord(ok, "model", "ok", "", {}), 11.9)  # the model goes on
    # 2.5 s after the supervisor's last report: it and the data are stale, the model is not
    assert board.stale(12.5, data_expected=True) == ["supervisor", "data"]
    assert board.stale(12.5, data_expected=False) == ["supervisor"]  # no run: no data expected
    frame = json.loads(board.frame("running", 12.5, data_expected=True))
    assert frame["nodes"]["supervisor"]["stale"] and not frame["nodes"]["model"]["stale"]
    assert frame["stale"] == ["supervisor", "data"]
    assert board.stale(14.5, data_expected=False) == ["supervisor", "model"]


def test_a_supervisor_never_heard_is_stale_once_other_nodes_are() -> None:
    from msgs_py.console_status import StatusBoard
    from msgs_py.convert import DiagnosticLevel, DiagnosticRecord

    board = StatusBoard("supervisor", heartbeat_s=2.0)
    assert board.stale(0.0, data_expected=False) == []  # nothing heard at all yet
    board.seen(DiagnosticRecord(DiagnosticLevel.OK, "model", "ok", "", {}), 1.0)
    assert board.stale(1.0, data_expected=False) == ["supervisor"]


def test_the_supervisors_change_of_state_or_reason_is_reported_as_a_change() -> None:
    from msgs_py.console_status import StatusBoard
    from msgs_py.convert import DiagnosticLevel, DiagnosticRecord

    board = StatusBoard("supervisor")
    running = {"state": "running", "reason": ""}
    assert board.seen(DiagnosticRecord(0, "supervisor", "r", "", running), 1.0, 100.0)
    assert not board.seen(DiagnosticRecord(0, "supervisor", "r", "", running), 1.5, 100.5)
    assert not board.seen(DiagnosticRecord(0, "model", "m", "", {"state": "x"}), 1.6)
    fault = {"state": "fault", "reason": "guard trip"}
    assert board.seen(
        DiagnosticRecord(DiagnosticLevel.ERROR, "supervisor", "f", "", fault), 2.0, 101.0
    )
    assert (board.state, board.reason, board.stamp_s) == ("fault", "guard trip", 101.0)


@pytest.mark.parametrize(
    "raw",
    [
        "[" * 1500 + "]" * 1500,  # the reported frame: 3 kB, under the size limit
        '{"type": "command", "command": "arm", "x": ' + "{" * 9 + "}" * 9 + "}",
        b"[" * 2000 + b"]" * 2000,
    ],
)
def test_deeply_nested_json_is_refused_without_parsing(raw):
    with pytest.raises(protocol.ProtocolError, match="nested"):
        protocol.parse_command(raw, None)


def test_brackets_inside_strings_do_not_count_as_nesting():
    raw = json.dumps({"type": "command", "command": "stop", "id": '[[[[[[[[[[[[{{{{{{{\\"['})
    assert protocol.parse_command(raw, None).name == "stop"


# --- DNS rebinding, nested frames, rate-limited warnings, the token's sources ---------------


async def _get(url: str, host: str) -> int:
    import aiohttp

    async with aiohttp.ClientSession() as session, session.get(url, headers={"Host": host}) as r:
        return r.status


@pytest.mark.parametrize("path", ["/", "/api/runs", "/static/console.js", "/ws"])
def test_a_request_for_a_foreign_host_is_refused_dns_rebinding(server: _Server, path: str):
    assert asyncio.run(_get(server.url(path), f"evil.example:{server.port}")) == 421
    assert asyncio.run(_get(server.url(path), "evil.example")) == 421


def test_a_rebound_page_cannot_open_a_writable_socket(server: _Server):
    """The reported attack: Host and Origin both the attacker's name, resolved to 127.0.0.1."""
    import aiohttp

    async def attack() -> int:
        evil = f"evil.example:{server.port}"
        headers = {"Host": evil, "Origin": f"http://{evil}"}
        async with aiohttp.ClientSession() as session:
            try:
                async with session.ws_connect(server.url(f"/ws?token={TOKEN}"), headers=headers):
                    return 101
            except aiohttp.WSServerHandshakeError as error:
                return error.status

    assert asyncio.run(attack()) == 421
    assert server.commands == []


@pytest.mark.parametrize("host", ["localhost", "127.0.0.1", "LOCALHOST"])
def test_loopback_names_are_served(server: _Server, host: str):
    assert asyncio.run(_get(server.url("/"), f"{host}:{server.port}")) == 200


def test_names_given_by_option_and_the_bind_address_are_allowed():
    from ros_nodes.console.server import allowed_hosts, host_name

    hosts = allowed_hosts("192.0.2.7", ["rig.lab.example", " "])
    assert {"rig.lab.example", "192.0.2.7", "localhost", "127.0.0.1", "::1"} == set(hosts)
    assert "0.0.0.0" not in allowed_hosts("0.0.0.0")  # a wildcard is no name
    assert host_name("[::1]:8080") == "::1"
    assert host_name("Rig.Lab.Example:80") == "rig.lab.example"
    assert host_name("::1") == "::1"


def test_a_deeply_nested_frame_is_answered_with_an_error_and_the_socket_stays(server: _Server):
    received = asyncio.run(
        _exchange(server.url("/ws"), ["[" * 1500 + "]" * 1500, '{"type": "hello"}'])
    )
    first, second = (json.loads(answer.data) for answer in received[1:])
    assert first["type"] == "error" and "nested" in first["message"]
    assert second["type"] == "error"  # the socket still answers after it


def test_refusals_are_logged_at_a_bounded_rate(server: _Server, caplog):
    caplog.set_level("WARNING", logger="hybrid_tunnel.console")
    flood = ["{bad"] * 200
    received = asyncio.run(_exchange(server.url("/ws"), flood))
    assert len(received) == 201  # every one answered
    warnings = [r for r in caplog.records if r.name == "hybrid_tunnel.console"]
    from ros_nodes.console.server import WARNINGS_PER_WINDOW

    assert 0 < len(warnings) <= WARNINGS_PER_WINDOW + 1
    assert server.server.refused_messages == 200


def test_the_rate_limited_log_says_how_many_it_left_out(monkeypatch, caplog):
    import logging

    from ros_nodes.console import server as module

    clock = [100.0]
    monkeypatch.setattr(module.time, "monotonic", lambda: clock[0])
    logger = logging.getLogger("test.rate")
    caplog.set_level("WARNING", logger="test.rate")
    limited = module.RateLimitedLog(logger, limit=3, window_s=10.0)
    for i in range(10):
        limited.warning("refused %d", i)
    assert [r.getMessage() for r in caplog.records] == ["refused 0", "refused 1", "refused 2"]
    clock[0] += 10.0
    limited.warning("refused %d", 10)
    assert [r.getMessage() for r in caplog.records][3:] == [
        "console: 7 more refusals not logged in the last 10 s",
        "refused 10",
    ]


def test_the_token_comes_from_a_file_or_the_environment_never_elsewhere(tmp_path: Path):
    from ros_nodes.console.server import TOKEN_ENV, TOKEN_FILE_ENV, read_token

    file = tmp_path / "token"
    file.write_text(TOKEN + "\n")
    assert read_token({}, file) == TOKEN
    assert read_token({TOKEN_FILE_ENV: str(file), TOKEN_ENV: "other"}) == TOKEN
    assert read_token({TOKEN_ENV: " " + TOKEN + " "}) == TOKEN
    assert read_token({}) == ""
    (tmp_path / "empty").write_text("")
    with pytest.raises(ConfigError, match="empty"):
        read_token({}, tmp_path / "empty")
    with pytest.raises(ConfigError, match="missing"):
        read_token({}, tmp_path / "missing")
    (tmp_path / "short").write_text("six666\n")  # the rule of --console-token, wherever it comes
    with pytest.raises(ConfigError, match="a token of 6 characters, expected at least 16"):
        read_token({}, tmp_path / "short")
    with pytest.raises(ConfigError, match=f"{TOKEN_ENV}: a token of 15 characters"):
        read_token({TOKEN_ENV: "x" * 15})
    assert read_token({TOKEN_ENV: "x" * 16}) == "x" * 16


def test_a_remote_bind_accepts_the_environments_token(monkeypatch):
    from ros_nodes.console.server import TOKEN_ENV, check_bind

    monkeypatch.delenv(TOKEN_ENV, raising=False)
    with pytest.raises(ConfigError, match=TOKEN_ENV):
        check_bind("0.0.0.0", None, True)
    monkeypatch.setenv(TOKEN_ENV, TOKEN)
    check_bind("0.0.0.0", None, True)


def test_the_console_params_file_never_holds_the_token(tmp_path: Path):
    from ros_nodes.console.server import TOKEN_ENV
    from ros_nodes.launcher.console_phase import ConsoleOptions, console_env, params_file

    options = ConsoleOptions(host="0.0.0.0", token=TOKEN, allow_remote=True)
    path = params_file(options, 8080, tmp_path, {"mode": "feedback"}, tmp_path / "p.yaml")
    assert TOKEN not in path.read_text()
    assert console_env(options, {"PATH": "/bin"}) == {"PATH": "/bin", TOKEN_ENV: TOKEN}


def test_the_console_process_gets_the_further_host_names(tmp_path: Path):
    from ros_nodes.console.server import HOSTS_ENV
    from ros_nodes.launcher.console_phase import ConsoleOptions, console_env

    options = ConsoleOptions(hosts=("rig.lab.example",))
    assert console_env(options, {HOSTS_ENV: "a.example"})[HOSTS_ENV] == "a.example,rig.lab.example"
    assert HOSTS_ENV not in console_env(ConsoleOptions(), {})


def test_stopping_the_server_with_a_page_open_closes_it_going_away(tmp_path: Path):
    import aiohttp

    served = _Server(None, tmp_path)

    async def watch() -> int | None:
        async with (
            aiohttp.ClientSession() as session,
            session.ws_connect(served.url("/ws")) as ws,
        ):
            await ws.receive(timeout=10)  # hello
            await asyncio.get_running_loop().run_in_executor(None, served.server.stop)
            message = await ws.receive(timeout=10)
            return message.data if message.type == aiohttp.WSMsgType.CLOSE else None

    assert asyncio.run(watch()) == 1001
