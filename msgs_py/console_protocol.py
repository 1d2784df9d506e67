"""The operator console's WebSocket protocol: JSON frames to the page, commands from it.

Frames the server sends (one JSON object per WebSocket text message, ``type`` first):

- ``hello``: ``{"type": "hello", "read_only": bool, "mode": str, "clock": str,
  "duration_s": float, "heartbeat_s": float, "limits": {"heave": [min, max], "pitch": [min,
  max]}, "reference": {...} | null}``; the reference is the offline free-flight run of the run's
  config over the run's duration, decimated: ``t_s``, ``heave_m``, ``pitch_rad``,
  ``moment_x_nm``, ``gust_m_s`` (equal-length lists). ``duration_s`` is the run's (the chart's
  time axis is 0 to it); a node or supervisor not heard for ``heartbeat_s`` is stale.
- ``samples``: ``{"type": "samples", "t_s": [...], "stamp_s": [...], "sent_s": float,
  "series": {name: [...]}}``, the decimated live signals, names of :data:`SERIES` (SI units in
  the names; ``null`` where not yet received). ``t_s`` is run time (0 at the run's start, in both
  clocks); ``stamp_s`` the balance sample's own stamp (sim time in lockstep, wall time in
  realtime); ``sent_s`` the console's wall time when it sent the frame. A sample is sent once,
  when it arrived: no frame means no new data.
- ``status``: ``{"type": "status", "state": str, "reason": str, "stamp_s": float | null,
  "reported_state": str, "supervisor_age_s": float | null, "data_age_s": float | null,
  "stale": [str], "nodes": {node: {"level": int, "message": str, "age_s": float, "stale":
  bool}}, "values": {key: str}}``, the
  supervisor's state and each node's last diagnostics (``values`` holds the loop timing and the
  compensator's and monitor's estimates where the run publishes them). ``stamp_s`` is the stamp
  of the supervisor's newest report (its clock: wall time in realtime), which told
  ``reported_state``;
  ``supervisor_age_s`` how long ago the supervisor was last heard; ``data_age_s`` how long ago
  the last sample arrived; ``stale`` names what is silent beyond the heartbeat (nodes,
  ``"supervisor"``, ``"data"``).
- ``reply``: ``{"type": "reply", "id": any, "command": str, "ok": bool, "message": str}``, the
  supervisor's answer to a command (or why it was refused before reaching it).
- ``error``: ``{"type": "error", "message": str}``: a malformed message was refused.

Commands the page sends: ``{"type": "command", "command": "arm"|"start"|"stop"|"estop",
"id": any, "token": str}``. ``token`` is required when the server was started with one (any
bind beyond loopback); without it, or with a wrong one, the command is refused and the page is
read-only. Every command goes to the supervisor's services (:data:`COMMAND_SERVICES`), which
refuse it as they would from the command line.
"""

from __future__ import annotations

import hmac
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

from msgs_py import topics
from sim_core.studies.simulation import RunResult, platform_heave

MAX_MESSAGE_BYTES: Final = 4096
"""Largest command message accepted (a command is well under 200 bytes)."""

COMMAND_SERVICES: Final[Mapping[str, str]] = {
    "arm": topics.SUPERVISOR_ARM,
    "start": topics.SUPERVISOR_START,
    "stop": topics.SUPERVISOR_STOP,
    "estop": topics.SUPERVISOR_ESTOP,
}
"""Command name -> the supervisor's std_srvs/Trigger service that carries it out."""

SERIES: Final = (
    "target_heave_m",
    "setpoint_heave_m",
    "measured_heave_m",
    "target_pitch_rad",
    "setpoint_pitch_rad",
    "measured_pitch_rad",
    "moment_x_nm",
    "force_z_n",
    "moment_y_nm",
)
"""Live signals of a ``samples`` frame (heave in m up, pitch in rad nose-up, balance loads in
the ``balance`` frame of :mod:`msgs_py.topics`)."""


MAX_NESTING: Final = 8
"""Deepest nesting of arrays and objects accepted in a command (a command is one flat object)."""


def _nesting(raw: str | bytes) -> int:
    """Deepest nesting of ``[``/``{`` in ``raw`` outside strings (a bound before parsing: a 4 KiB
    frame of brackets would exhaust the parser's recursion)."""
    text = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else raw
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


class ProtocolError(ValueError):
    """A message from the page that is not a valid command (the text says what was wrong)."""


@dataclass(frozen=True)
class Command:
    """A validated command: the name, the supervisor service and the page's request id."""

    name: str
    service: str
    request_id: Any


def parse_command(raw: str | bytes, token: str | None) -> Command:
    """Validate one WebSocket message from the page; raise :class:`ProtocolError` if it is bad.

    ``token`` is the server's token (``None``: none needed, loopback only). The check is a
    constant-time comparison.
    """
    if len(raw) > MAX_MESSAGE_BYTES:
        raise ProtocolError(
            f"message of {len(raw)} bytes refused: expected at most {MAX_MESSAGE_BYTES}"
        )
    if _nesting(raw) > MAX_NESTING:
        raise ProtocolError(f"JSON nested deeper than {MAX_NESTING} levels refused")
    try:
        message = json.loads(raw)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ProtocolError(f"not JSON: {exc}") from None
    except RecursionError:  # a guard behind the nesting check: never a traceback
        raise ProtocolError("JSON nested too deep to parse") from None
    if not isinstance(message, dict):
        raise ProtocolError(f"expected a JSON object, got {type(message).__name__}")
    if message.get("type") != "command":
        raise ProtocolError(f"type = {message.get('type')!r}: expected 'command'")
    name = message.get("command")
    if not isinstance(name, str) or name not in COMMAND_SERVICES:
        raise ProtocolError(f"command = {name!r}: expected one of {', '.join(COMMAND_SERVICES)}")
    if token is not None:
        given = message.get("token")
        if not isinstance(given, str) or not hmac.compare_digest(given, token):
            raise ProtocolError(f"{name}: refused, the console is read-only without its token")
    return Command(name=name, service=COMMAND_SERVICES[name], request_id=message.get("id"))


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def samples_frame(
    times_s: Sequence[float],
    rows: Sequence[Sequence[float]],
    stamps_s: Sequence[float] | None = None,
    sent_s: float | None = None,
) -> str:
    """A ``samples`` frame: ``rows[i]`` holds the :data:`SERIES` values at run time
    ``times_s[i]``, stamped ``stamps_s[i]`` (default: the run times); ``sent_s`` is the
    console's wall time when it sent the frame (splits the delay to the page)."""
    series = {name: [_finite(row[i]) for row in rows] for i, name in enumerate(SERIES)}
    stamps = list(stamps_s) if stamps_s is not None else list(times_s)
    return json.dumps(
        {
            "type": "samples",
            "t_s": list(times_s),
            "stamp_s": stamps,
            "sent_s": sent_s,
            "series": series,
        }
    )


def status_frame(
    state: str,
    reason: str,
    nodes: Mapping[str, Mapping[str, Any]],
    values: Mapping[str, str],
    *,
    stamp_s: float | None = None,
    reported_state: str = "",
    supervisor_age_s: float | None = None,
    data_age_s: float | None = None,
    stale: Sequence[str] = (),
) -> str:
    return json.dumps(
        {
            "type": "status",
            "state": state,
            "reason": reason,
            "stamp_s": stamp_s,
            "reported_state": reported_state,
            "supervisor_age_s": supervisor_age_s,
            "data_age_s": data_age_s,
            "stale": list(stale),
            "nodes": nodes,
            "values": values,
        }
    )


def reply_frame(command: str, request_id: Any, ok: bool, message: str) -> str:
    return json.dumps(
        {"type": "reply", "id": request_id, "command": command, "ok": ok, "message": message}
    )


def error_frame(message: str) -> str:
    return json.dumps({"type": "error", "message": message})


def hello_frame(
    *,
    read_only: bool,
    mode: str,
    clock: str,
    limits: Mapping[str, Sequence[float]],
    reference: Mapping[str, Sequence[float]] | None,
    duration_s: float | None = None,
    heartbeat_s: float | None = None,
) -> str:
    return json.dumps(
        {
            "type": "hello",
            "read_only": read_only,
            "mode": mode,
            "clock": clock,
            "duration_s": duration_s,
            "heartbeat_s": heartbeat_s,
            "limits": {axis: list(bounds) for axis, bounds in limits.items()},
            "reference": (
                {name: [_finite(v) for v in values] for name, values in reference.items()}
                if reference is not None
                else None
            ),
        }
    )


REFERENCE_POINTS: Final = 1000
"""Largest number of samples of the reference sent to the page."""


def reference_series(
    result: RunResult, max_points: int = REFERENCE_POINTS
) -> dict[str, list[float]]:
    """The free-flight reference of a ``hello`` frame: every n-th sample of ``result``."""
    stride = max(1, math.ceil(result.times_s.size / max_points))
    columns = result.columns
    picked = {
        "t_s": result.times_s,
        "heave_m": platform_heave(columns),
        "pitch_rad": columns["pitch_rad"],
        "moment_x_nm": columns["moment_x_nm"],
        "gust_m_s": columns["gust_wing_m_s"],
    }
    return {name: [float(v) for v in values[::stride]] for name, values in picked.items()}
