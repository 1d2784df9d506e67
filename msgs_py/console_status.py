"""What the console's status frame tells of the nodes: each node's newest diagnostics (level,
message, when seen), every value as ``<node>.<key>``, the supervisor's reason and the stamp of
its report, and what has been silent beyond the heartbeat (stale)."""

from __future__ import annotations

from typing import Any

from msgs_py import console_protocol as protocol
from msgs_py.convert import DiagnosticRecord

SUPERVISOR_STALE = "supervisor"
DATA_STALE = "data"


class StatusBoard:
    """The newest diagnostics of each node, fed with a monotonic time in seconds.

    ``heartbeat_s``: a node (the supervisor included) not heard for longer is stale; so are the
    data when the last sample is older while the run is running (``data_expected``).
    """

    def __init__(self, supervisor: str, heartbeat_s: float = 2.0) -> None:
        self.supervisor = supervisor
        self.heartbeat_s = heartbeat_s
        self.reason = ""
        self.state = ""
        """The state in the supervisor's newest diagnostics ("" before the first)."""
        self.stamp_s: float | None = None
        """The stamp of the supervisor's newest diagnostics (its clock)."""
        self.nodes: dict[str, dict[str, Any]] = {}
        self.values: dict[str, str] = {}
        self.data_seen_s: float | None = None

    def seen(self, record: DiagnosticRecord, now_s: float, stamp_s: float | None = None) -> bool:
        """Take one node's report; True when it changed the supervisor's state or reason."""
        self.nodes[record.name] = {
            "level": int(record.level),
            "message": record.message,
            "seen": now_s,
        }
        changed = False
        if record.name == self.supervisor:
            reason = record.values.get("reason", self.reason)
            state = record.values.get("state", self.state)
            changed = (reason, state) != (self.reason, self.state)
            self.reason, self.state, self.stamp_s = reason, state, stamp_s
        for key, value in record.values.items():
            self.values[f"{record.name}.{key}"] = value
        return changed

    def sample(self, now_s: float) -> None:
        """A live sample arrived at ``now_s``."""
        self.data_seen_s = now_s

    def stale(self, now_s: float, *, data_expected: bool) -> list[str]:
        """What is silent beyond the heartbeat: node names, ``supervisor`` (never heard counts
        once another node has been), ``data`` (while ``data_expected``)."""
        silent = [
            name
            for name, entry in sorted(self.nodes.items())
            if now_s - entry["seen"] > self.heartbeat_s
        ]
        out = [name for name in silent if name != self.supervisor]
        if self.supervisor in silent or (self.nodes and self.supervisor not in self.nodes):
            out.insert(0, SUPERVISOR_STALE)
        if data_expected and (
            self.data_seen_s is None or now_s - self.data_seen_s > self.heartbeat_s
        ):
            out.append(DATA_STALE)
        return out

    def frame(self, state: str, now_s: float, *, data_expected: bool = False) -> str:
        """The status frame of the run ``state``: each node with the age of its diagnostics."""
        nodes = {
            name: {
                "level": entry["level"],
                "message": entry["message"],
                "age_s": round(now_s - entry["seen"], 3),
                "stale": now_s - entry["seen"] > self.heartbeat_s,
            }
            for name, entry in self.nodes.items()
        }
        supervisor = self.nodes.get(self.supervisor)
        return protocol.status_frame(
            state,
            self.reason,
            nodes,
            self.values,
            stamp_s=self.stamp_s,
            reported_state=self.state,
            supervisor_age_s=None if supervisor is None else round(now_s - supervisor["seen"], 3),
            data_age_s=None if self.data_seen_s is None else round(now_s - self.data_seen_s, 3),
            stale=self.stale(now_s, data_expected=data_expected),
        )
