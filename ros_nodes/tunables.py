"""A node's typed parameters: declared once, checked on every set, applied after it.

:class:`Tunables` holds the config sections a node exposes as ROS parameters (through
:func:`ros_nodes.params.declare_config`). Declaring a section twice returns the first
declaration's values, so a managed node configured again after ``cleanup`` reads its parameters
instead of declaring them a second time.

Once :meth:`Tunables.watch` is called, every ``set_parameters`` request (what ``ros2 param set``
and ``--params-file`` loading at run time send) goes through two gates before rclpy accepts it:

1. ``busy()``: a non-empty reason (for rclpy's ``use_sim_time`` too, never ``true`` on a
   realtime node) (a run is armed or running, the managed node is active) refuses
   the whole request with that reason;
2. the new values are put into the typed sections and validated exactly as a config file is
   (:func:`sim_core.config.schema.from_mapping`: strict bounds, choices, cross-field checks), then
   by the node's own ``check`` (e.g. the setpoint publisher's stopping time against the envelope).

rclpy itself enforces the descriptors first (read-only, type, inclusive ranges). An accepted set
is handed to the node's ``apply`` with the new sections, which rebuilds what depends on them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from ros_nodes import params
from sim_core.errors import HybridTunnelError

SIM_TIME = "use_sim_time"
"""rclpy's own parameter, gated like the tunables: refused during a run, and ``true`` on a
realtime node (its loop would be stamped by a clock nobody advances)."""

Sections = Mapping[str, Any]
"""Section key -> config instance: the prefix of a run-config section (``"supervisor"``), the
class name of node options declared without a prefix (``"NodeOptions"``)."""


@dataclass(frozen=True)
class _Section:
    prefix: str
    instance: Any
    exclude: tuple[str, ...]
    read_only: str


def section_key(prefix: str, instance: Any) -> str:
    """The key of a section in :attr:`Tunables.sections`."""
    return prefix or type(instance).__name__


def _idle() -> str:
    return ""


class Tunables:
    """The typed parameter sections of one node."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._sections: dict[str, _Section] = {}
        self._owner: dict[str, str] = {}
        self._busy: Callable[[], str] = _idle
        self._check: Callable[[Sections], None] | None = None
        self._apply: Callable[[Sections], None] | None = None
        self._accepted: dict[str, Any] | None = None
        self._watching = False

    def declare(
        self, prefix: str, instance: Any, *, exclude: Sequence[str] = (), read_only: str = ""
    ) -> Any:
        """Declare ``instance``'s fields as ``prefix.<field>`` and return it read back from the
        parameters (validated); a section declared before is returned as it stands."""
        key = section_key(prefix, instance)
        if key in self._sections:
            return self._sections[key].instance
        params.declare_config(self._node, prefix, instance, exclude, read_only)
        value = params.read_config(self._node, prefix, instance, exclude)
        self._sections[key] = _Section(prefix, value, tuple(exclude), read_only)
        for leaf in params.leaves(instance, prefix, exclude):
            self._owner[leaf.name] = key
        return value

    def __getitem__(self, key: str) -> Any:
        return self._sections[key].instance

    def __contains__(self, key: str) -> bool:
        return key in self._sections

    @property
    def sections(self) -> dict[str, Any]:
        return {key: section.instance for key, section in self._sections.items()}

    def watch(
        self,
        *,
        busy: Callable[[], str] = _idle,
        check: Callable[[Sections], None] | None = None,
        apply: Callable[[Sections], None] | None = None,
    ) -> None:
        """Gate later sets by ``busy`` and ``check`` and hand accepted ones to ``apply``
        (registered with rclpy once; a later call replaces the three functions)."""
        self._busy, self._check, self._apply = busy, check, apply
        if not self._watching:
            self._node.add_on_set_parameters_callback(self._on_set)
            self._node.add_post_set_parameters_callback(self._after_set)
            self._watching = True

    def candidate(self, changes: Sequence[Parameter]) -> dict[str, Any]:
        """Every section with ``changes`` put in and validated (raises ConfigError)."""
        values: dict[str, dict[str, Any]] = {}
        for change in changes:
            values.setdefault(self._owner[change.name], {})[change.name] = change.value
        result = self.sections
        for key, changed in values.items():
            section = self._sections[key]
            result[key] = params.rebuild(section.instance, section.prefix, changed, section.exclude)
        return result

    def _on_set(self, changes: list[Parameter]) -> SetParametersResult:
        mine = [change for change in changes if change.name in self._owner]
        sim_time = [change for change in changes if change.name == SIM_TIME]
        if not mine and not sim_time:
            return SetParametersResult(successful=True)
        names = ", ".join(change.name for change in mine + sim_time)
        why = self._busy()
        if why:
            return self._refuse(f"{names}: not settable while {why}")
        realtime = self._clock_mode() == "realtime"
        for change in sim_time:  # a realtime node's time is the wall clock, fixed at start-up
            if realtime and change.value:
                return self._refuse(
                    f"{SIM_TIME} = true: the node runs on the realtime clock (clock_mode, fixed "
                    "at start-up), whose time is the wall clock; nothing publishes /clock"
                )
        if not mine:
            return SetParametersResult(successful=True)
        try:
            candidate = self.candidate(mine)
            if self._check is not None:
                self._check(candidate)
        except HybridTunnelError as exc:
            return self._refuse(str(exc))
        self._accepted = candidate
        return SetParametersResult(successful=True)

    def _clock_mode(self) -> str:
        """The node's ``clock_mode`` parameter ("" if it has none)."""
        if not self._node.has_parameter("clock_mode"):
            return ""
        return str(self._node.get_parameter("clock_mode").value)

    def _refuse(self, reason: str) -> SetParametersResult:
        self._node.get_logger().warning(f"parameter set refused: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    def _after_set(self, changes: list[Parameter]) -> None:
        accepted, self._accepted = self._accepted, None
        if accepted is None:
            return
        for key, instance in accepted.items():
            section = self._sections[key]
            self._sections[key] = _Section(
                section.prefix, instance, section.exclude, section.read_only
            )
        names = ", ".join(change.name for change in changes if change.name in self._owner)
        self._node.get_logger().info(f"parameters set: {names}")
        if self._apply is not None:
            self._apply(accepted)
