"""The setpoint publisher's inputs of one tick, in order: targets, verdicts, measured states.

- :class:`MeasuredStates`: the measured platform states by stamp (at most ``keep``, the oldest go
  first) and the newest one; a tick without its own state uses the newest (realtime).
- :class:`TickOrder` (lockstep): the target of tick ``k`` is stepped once the supervisor's verdict
  of tick ``k`` is in (with its command, as the offline loop does) and, when the adaptive
  estimator needs it, the measured state of tick ``k``; targets are stepped in stamp order, and
  the verdicts of ticks up to a stepped one are dropped.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator

import numpy as np

from sim_core.loop.tick import FloatArray

KEEP = 64
"""Measured states kept for the targets still waiting."""


class MeasuredStates:
    """Measured states by stamp and the newest (module docstring)."""

    def __init__(self, keep: int = KEEP) -> None:
        self.keep = keep
        self.latest = np.zeros((3, 2))
        self._states: OrderedDict[int, FloatArray] = OrderedDict()

    def add(self, stamp_ns: int, state: FloatArray) -> None:
        """A copy of ``state`` as the state of ``stamp_ns`` and the newest."""
        self.latest = np.array(state, dtype=np.float64)
        self._states[stamp_ns] = self.latest
        while len(self._states) > self.keep:
            self._states.popitem(last=False)

    def __contains__(self, stamp_ns: int) -> bool:
        return stamp_ns in self._states

    def at(self, stamp_ns: int) -> FloatArray:
        """The state of ``stamp_ns``, or the newest when it has none."""
        return self._states.get(stamp_ns, self.latest)


class TickOrder:
    """Lockstep: targets waiting for their tick's verdict (module docstring)."""

    def __init__(self) -> None:
        self._targets: dict[int, tuple[FloatArray, str]] = {}
        self._verdicts: dict[int, str] = {}

    def target(self, stamp_ns: int, target: FloatArray, problem: str) -> None:
        """The target (copied) of ``stamp_ns`` and what was wrong with it (``""``: nothing)."""
        self._targets[stamp_ns] = (np.array(target, dtype=np.float64), problem)

    def waiting(self, stamp_ns: int) -> bool:
        return stamp_ns in self._targets

    def verdict(self, stamp_ns: int, command: str) -> None:
        self._verdicts[stamp_ns] = command

    def ready(
        self, states: MeasuredStates | None = None
    ) -> Iterator[tuple[int, FloatArray, str, str]]:
        """``(stamp, target, problem, command)`` of each target that may be stepped now, oldest
        first (with ``states``: only once its tick's measured state is in)."""
        while self._targets:
            stamp_ns = min(self._targets)
            command = self._verdicts.get(stamp_ns)
            if command is None or (states is not None and stamp_ns not in states):
                return
            target, problem = self._targets.pop(stamp_ns)
            for old in [s for s in self._verdicts if s <= stamp_ns]:
                del self._verdicts[old]
            yield stamp_ns, target, problem, command
