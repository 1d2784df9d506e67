"""The console's web server: one page, its static files, a WebSocket, the run directories.

An :mod:`aiohttp` application on its own event loop in a daemon thread, so a slow page or a
stalled socket never blocks the node's executor (and so never the loop): :meth:`broadcast` is
thread-safe and drops the oldest frame of a client whose queue is full. Routes:

- ``GET /``: the page; ``GET /static/...``: its script, style and the vendored uPlot;
- ``GET /ws``: the WebSocket of :mod:`msgs_py.console_protocol`;
- ``GET /api/runs``: earlier runs under the output directory (name, state, summary present);
- ``GET /runs/{run}/{file}``: a run's ``summary.json`` and its plots (``*.png``) only.

Safety: every request whose ``Host`` is not one of the console's own names (the loopback names,
the bind address, names given by option: :func:`allowed_hosts`) is refused with 421, so a site
that rebinds its DNS name to 127.0.0.1 cannot reach the page or the socket; a WebSocket whose
``Origin`` is another site is refused (a page from elsewhere in the operator's browser must not
reach the buttons); a server bound beyond loopback must have a token, and a client without it is
read-only (``hello.read_only``; its commands are refused). Refusals are logged at most
:data:`WARNINGS_PER_WINDOW` times per :data:`WARNING_WINDOW_S` (then a count of those left out).
"""

from __future__ import annotations

import asyncio
import ipaddress
import json
import logging
import socket
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from aiohttp import WSMsgType, web

from msgs_py import console_protocol as protocol
from sim_core.errors import ConfigError

STATIC_DIR = Path(__file__).resolve().parent / "static"
CLIENT_QUEUE_FRAMES = 64
"""Frames buffered per client before the oldest is dropped (a few seconds of updates)."""
MAX_FRAME_BYTES = 4 * protocol.MAX_MESSAGE_BYTES
"""Incoming frames larger than this close the socket (WebSocket code 1009)."""
WARNINGS_PER_WINDOW = 5
WARNING_WINDOW_S = 10.0
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
RUN_FILES = ("summary.json",)
RUN_SUFFIXES = (".png",)

Reply = Callable[[str], None]
CommandHandler = Callable[[protocol.Command, Reply], None]

log = logging.getLogger("hybrid_tunnel.console")


def is_loopback(host: str) -> bool:
    """Whether ``host`` names the loopback interface only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def allowed_hosts(bind_host: str, extra: Iterable[str] = ()) -> frozenset[str]:
    """The ``Host`` names the console answers to (lower case, without port or brackets): the
    loopback names, the bind address (unless a wildcard) and ``extra``."""
    names = {*LOOPBACK_NAMES, *(name.strip().lower() for name in extra if name.strip())}
    if bind_host not in ("0.0.0.0", "::", ""):
        names.add(bind_host.lower().strip("[]"))
    return frozenset(names)


def host_name(host_header: str) -> str:
    """The name of a ``Host`` header (``name:port``, ``[v6]:port``), lower case."""
    host = host_header.strip().lower()
    if host.startswith("["):
        return host[1 : host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


class RateLimitedLog:
    """At most ``limit`` warnings per ``window_s``; the next one after a window says how many
    were left out."""

    def __init__(
        self, logger: logging.Logger, limit: int = WARNINGS_PER_WINDOW, window_s: float = 10.0
    ) -> None:
        self._log = logger
        self._limit = limit
        self._window_s = window_s
        self._start = -float("inf")
        self._count = 0
        self.suppressed = 0

    def warning(self, message: str, *args: object) -> None:
        now = time.monotonic()
        if now - self._start >= self._window_s:
            if self.suppressed:
                self._log.warning(
                    "console: %d more refusals not logged in the last %g s",
                    self.suppressed,
                    self._window_s,
                )
            self._start, self._count, self.suppressed = now, 0, 0
        if self._count < self._limit:
            self._count += 1
            self._log.warning(message, *args)
        else:
            self.suppressed += 1


def check_bind(host: str, token: str | None, allow_remote: bool) -> None:
    """Refuse a bind beyond loopback unless it is asked for explicitly and has a token
    (``token``, else the one of the environment: :func:`read_token`)."""
    if is_loopback(host):
        return
    token = token or read_token() or None
    if not allow_remote:
        raise ConfigError(
            f"console host = {host!r}: binding beyond loopback needs the explicit option "
            "(--console-allow-remote, or --allow-remote of 'hybrid-tunnel console') and a token"
        )
    if not token or len(token) < MIN_TOKEN_LENGTH:
        raise ConfigError(
            f"console host = {host!r}: a bind beyond loopback needs a token of at least "
            f"{MIN_TOKEN_LENGTH} "
            f"characters (in the environment variable {TOKEN_ENV}, or a file named by "
            f"{TOKEN_FILE_ENV} or --console-token-file / --token-file)"
        )


MIN_TOKEN_LENGTH = 16
"""The shortest token the console takes, from wherever it comes (:func:`read_token`)."""
TOKEN_ENV = "HYBRID_TUNNEL_CONSOLE_TOKEN"
"""Environment variable holding the console's token (never a ROS parameter nor on a command
line: ``ps`` and ``ros2 param get`` would show it)."""
HOSTS_ENV = "HYBRID_TUNNEL_CONSOLE_HOSTS"
"""Environment variable: further ``Host`` names the console answers to, comma-separated (the
rig's DNS name when the page is opened by name; :func:`allowed_hosts`)."""
TOKEN_FILE_ENV = "HYBRID_TUNNEL_CONSOLE_TOKEN_FILE"
"""Environment variable naming a file whose first line is the token."""


def read_token(environ: dict[str, str] | None = None, path: str | Path | None = None) -> str:
    """The console's token: the first line of ``path`` or of the file named by
    :data:`TOKEN_FILE_ENV`, else :data:`TOKEN_ENV`; "" when none is given. A token shorter than
    :data:`MIN_TOKEN_LENGTH` is a ``ConfigError``, whatever the bind (the rule of
    ``--console-token``)."""
    import os

    env = os.environ if environ is None else environ
    file = path or env.get(TOKEN_FILE_ENV, "")
    if file:
        try:
            lines = Path(file).read_text().splitlines()
        except OSError as exc:
            raise ConfigError(f"console token file {file}: {exc.strerror or exc}") from None
        token, source = (lines[0].strip() if lines else ""), f"console token file {file}"
        if not token:
            raise ConfigError(f"{source}: empty, expected the token")
    else:
        token, source = env.get(TOKEN_ENV, "").strip(), TOKEN_ENV
    if token and len(token) < MIN_TOKEN_LENGTH:
        raise ConfigError(
            f"{source}: a token of {len(token)} characters, expected at least {MIN_TOKEN_LENGTH}"
        )
    return token


class ConsoleServer:
    """The web side of the console; ``on_command`` runs on the server's thread."""

    def __init__(
        self,
        *,
        host: str,
        port: int,
        token: str | None,
        runs_dir: Path | None,
        hello: Callable[[bool], str],
        on_command: CommandHandler,
        hosts: Iterable[str] = (),
    ) -> None:
        self.host = host
        self.allowed_hosts = allowed_hosts(host, hosts)
        self.port = port
        self.token = token or None
        self.runs_dir = runs_dir
        self._hello = hello
        self._on_command = on_command
        self._clients: set[asyncio.Queue[str]] = set()
        self._loop = asyncio.new_event_loop()
        self._runner: web.AppRunner | None = None
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)
        self.dropped_frames = 0
        self.refused_messages = 0
        self._latest_status: str | None = None
        self._warn = RateLimitedLog(log)
        self._sockets: set[web.WebSocketResponse] = set()

    # --- life ------------------------------------------------------------------------------

    def start(self) -> int:
        """Bind and serve; returns the bound port (``port`` 0 picks a free one)."""
        self._thread.start()
        future = asyncio.run_coroutine_threadsafe(self._start(), self._loop)
        return future.result(timeout=10.0)

    async def _start(self) -> int:
        app = web.Application(middlewares=[self._check_host])
        app.router.add_get("/", self._index)
        app.router.add_get("/favicon.ico", self._no_icon)
        app.router.add_get("/ws", self._websocket)
        app.router.add_get("/api/runs", self._runs)
        app.router.add_get("/runs/{run}/{file}", self._run_file)
        app.router.add_static("/static/", STATIC_DIR)
        self._runner = web.AppRunner(app, access_log=None)
        await self._runner.setup()
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((self.host, self.port))  # bound here, so port 0 gives the port it chose
        await web.SockSite(self._runner, sock).start()
        return int(sock.getsockname()[1])

    def stop(self) -> None:
        """Close the pages' sockets (code 1001, going away) and the server; bounded, quiet."""
        if not self._thread.is_alive():
            return
        if self._runner is not None:
            future = asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop)
            try:
                future.result(5.0)
            except (TimeoutError, OSError) as exc:
                log.info("console: the server's shutdown did not finish cleanly (%r)", exc)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5.0)

    async def _shutdown(self) -> None:
        for ws in list(self._sockets):
            try:
                await asyncio.wait_for(ws.close(code=1001, message=b"console closing"), 1.0)
            except (TimeoutError, ConnectionError) as exc:
                log.info("console: a page's socket did not close cleanly (%r)", exc)
        assert self._runner is not None
        await self._runner.cleanup()

    # --- frames out ------------------------------------------------------------------------

    def broadcast(self, frame: str, *, status: bool = False) -> None:
        """Queue ``frame`` for every client (thread-safe; never blocks)."""
        if status:
            self._latest_status = frame
        if self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._fan_out, frame)

    def _fan_out(self, frame: str) -> None:
        for queue in self._clients:
            if queue.full():
                queue.get_nowait()
                self.dropped_frames += 1
            queue.put_nowait(frame)

    # --- routes ----------------------------------------------------------------------------

    async def _index(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(STATIC_DIR / "index.html")

    async def _no_icon(self, request: web.Request) -> web.StreamResponse:
        return web.Response(status=204)

    @web.middleware
    async def _check_host(self, request: web.Request, handler: Any) -> web.StreamResponse:
        """Refuse a ``Host`` that is not the console's (DNS rebinding: a foreign name resolved
        to this address carries the foreign name)."""
        name = host_name(request.headers.get("Host", ""))
        if name not in self.allowed_hosts:
            self.refused_messages += 1
            self._warn.warning("console: request for Host %r refused", name)
            raise web.HTTPMisdirectedRequest(
                text=f"Host {name!r} refused: this console answers to "
                f"{', '.join(sorted(self.allowed_hosts))}"
            )
        return await handler(request)

    def _same_origin(self, request: web.Request) -> bool:
        origin = request.headers.get("Origin")
        if origin is None:  # not a browser: no cross-site risk
            return True
        parts = urlsplit(origin)
        return parts.netloc == request.host and (parts.hostname or "") in self.allowed_hosts

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        if not self._same_origin(request):
            self.refused_messages += 1
            self._warn.warning(
                "console: WebSocket from origin %s refused", request.headers["Origin"]
            )
            raise web.HTTPForbidden(text="cross-origin WebSocket refused")
        token_ok = self.token is None or request.query.get("token") == self.token
        ws = web.WebSocketResponse(max_msg_size=MAX_FRAME_BYTES, heartbeat=10.0)
        await ws.prepare(request)
        queue: asyncio.Queue[str] = asyncio.Queue(maxsize=CLIENT_QUEUE_FRAMES)
        await ws.send_str(self._hello(not token_ok))
        if self._latest_status is not None:
            await ws.send_str(self._latest_status)
        self._clients.add(queue)
        self._sockets.add(ws)
        sender = asyncio.ensure_future(self._send_loop(ws, queue))
        try:
            await self._receive_loop(ws, queue)
        finally:
            self._clients.discard(queue)
            self._sockets.discard(ws)
            sender.cancel()
        return ws

    async def _send_loop(self, ws: web.WebSocketResponse, queue: asyncio.Queue[str]) -> None:
        while not ws.closed:
            frame = await queue.get()
            try:
                await ws.send_str(frame)
            except ConnectionError:
                return

    async def _receive_loop(self, ws: web.WebSocketResponse, queue: asyncio.Queue[str]) -> None:
        loop = self._loop

        def reply(frame: str) -> None:  # called from the node's thread
            loop.call_soon_threadsafe(self._put, queue, frame)

        async for message in ws:
            if message.type == WSMsgType.TEXT:
                try:
                    command = protocol.parse_command(message.data, self.token)
                except protocol.ProtocolError as exc:
                    self._refuse(queue, str(exc))
                    continue
                self._on_command(command, reply)
            elif message.type == WSMsgType.BINARY:
                self._refuse(queue, "binary message refused: expected a JSON text message")
            elif message.type == WSMsgType.ERROR:
                self.refused_messages += 1
                self._warn.warning("console: WebSocket closed with %s", ws.exception())

    def _refuse(self, queue: asyncio.Queue[str], reason: str) -> None:
        self.refused_messages += 1
        self._warn.warning("console: refused a message from the page: %s", reason)
        self._put(queue, protocol.error_frame(reason))

    def _put(self, queue: asyncio.Queue[str], frame: str) -> None:
        if queue.full():
            queue.get_nowait()
            self.dropped_frames += 1
        queue.put_nowait(frame)

    async def _runs(self, request: web.Request) -> web.StreamResponse:
        return web.json_response(list_runs(self.runs_dir))

    async def _run_file(self, request: web.Request) -> web.StreamResponse:
        path = run_file(self.runs_dir, request.match_info["run"], request.match_info["file"])
        if path is None:
            raise web.HTTPNotFound()
        return web.FileResponse(path)


def list_runs(runs_dir: Path | None) -> list[dict[str, Any]]:
    """Run directories under ``runs_dir`` (newest first) with their end state and plots."""
    if runs_dir is None or not runs_dir.is_dir():
        return []
    runs = []
    for directory in sorted(runs_dir.iterdir(), key=lambda p: p.stat().st_mtime, reverse=True):
        if not directory.is_dir() or directory.is_symlink() or directory.name.startswith("."):
            continue
        summary = directory / "summary.json"
        state = ""
        if summary.is_file():
            try:
                state = str(json.loads(summary.read_text()).get("final_state", ""))
            except (OSError, ValueError):
                state = "unreadable summary"
        runs.append(
            {
                "name": directory.name,
                "state": state,
                "summary": summary.is_file(),
                "plots": sorted(p.name for p in directory.glob("*.png")),
            }
        )
    return runs


def run_file(runs_dir: Path | None, run: str, name: str) -> Path | None:
    """The file ``name`` of run ``run`` if it is one the console serves, else ``None``."""
    if runs_dir is None or "/" in run or "/" in name or run.startswith("."):
        return None
    if name not in RUN_FILES and not name.endswith(RUN_SUFFIXES):
        return None
    path = (runs_dir / run / name).resolve()
    if path.parent.parent != runs_dir.resolve() or not path.is_file():
        return None
    return path
