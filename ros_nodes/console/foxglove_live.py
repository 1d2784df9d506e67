"""Foxglove live: the console's decimated channels on a Foxglove WebSocket server.

Started by the console node when ``foxglove_port`` > 0 (``hybrid-tunnel run --foxglove``), with
the ``foxglove-sdk`` package: Foxglove (app or web, "Open connection", ``ws://HOST:PORT``) then
shows a live run with the same channels the console page draws, JSON-encoded with JSON schemas:

- ``/console/motion``: ``t_s`` and heave/pitch target, setpoint and measured;
- ``/console/loads``: ``t_s`` and the balance's Mx, Fz, My;
- ``/console/state``: the supervisor's state and reason.

``docs/foxglove_layout.json`` is a layout with these plots. Messages carry the run's time stamp
(sim time in lockstep) as their log time; ``t_s`` is run time (0 at the run's start).

The server binds loopback only (:data:`HOST`), whatever the page's bind: the Foxglove protocol
(subprotocol ``foxglove.sdk.v1``) has no token, so a remote viewer goes through an SSH tunnel
(``ssh -L 8765:127.0.0.1:8765 rig``).
"""

from __future__ import annotations

from typing import Any

from msgs_py import console_protocol as protocol

HOST = "127.0.0.1"
"""The Foxglove server's bind address: loopback, always (module docstring)."""
SUBPROTOCOL = "foxglove.sdk.v1"
"""The WebSocket subprotocol the server speaks (``foxglove.websocket.v1`` is refused)."""

MOTION = [name for name in protocol.SERIES if "heave" in name or "pitch" in name]
LOADS = [name for name in protocol.SERIES if name not in MOTION]


def _schema(title: str, fields: list[str]) -> dict[str, Any]:
    properties: dict[str, Any] = {"t_s": {"type": "number", "description": "run time (s)"}}
    properties.update({name: {"type": ["number", "null"]} for name in fields})
    return {"title": title, "type": "object", "properties": properties}


class FoxgloveLive:
    """A Foxglove WebSocket server with the console's three channels."""

    def __init__(self, port: int) -> None:
        import foxglove

        self.host = HOST
        self.server = foxglove.start_server(name="hybrid-tunnel", host=HOST, port=port)
        self.port = int(self.server.port)
        self._motion = foxglove.Channel(
            "/console/motion", schema=_schema("hybrid_tunnel.Motion", MOTION)
        )
        self._loads = foxglove.Channel(
            "/console/loads", schema=_schema("hybrid_tunnel.Loads", LOADS)
        )
        state_schema = {
            "title": "hybrid_tunnel.State",
            "type": "object",
            "properties": {"state": {"type": "string"}, "reason": {"type": "string"}},
        }
        self._state = foxglove.Channel("/console/state", schema=state_schema)

    def log_sample(self, t_s: float, stamp_s: float, values: dict[str, float | None]) -> None:
        log_time = int(max(stamp_s, 0.0) * 1e9)
        self._motion.log({"t_s": t_s, **{name: values[name] for name in MOTION}}, log_time=log_time)
        self._loads.log({"t_s": t_s, **{name: values[name] for name in LOADS}}, log_time=log_time)

    def log_state(self, stamp_s: float, state: str, reason: str) -> None:
        self._state.log({"state": state, "reason": reason}, log_time=int(max(stamp_s, 0.0) * 1e9))

    def stop(self) -> None:
        self.server.stop()
