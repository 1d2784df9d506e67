"""The setpoint publisher's inputs of one tick, in order: targets and verdicts.

:class:`TickOrder` (lockstep): the target of tick ``k`` is stepped once the supervisor's verdict
of tick ``k`` is in (with its command, as the offline loop does); targets are stepped in stamp
order, and the verdicts of ticks up to a stepped one are dropped.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from sim_core.loop.tick import FloatArray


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

    def ready(self) -> Iterator[tuple[int, FloatArray, str, str]]:
        """``(stamp, target, problem, command)`` of each target that may be stepped now, oldest
        first."""
        while self._targets:
            stamp_ns = min(self._targets)
            command = self._verdicts.get(stamp_ns)
            if command is None:
                return
            target, problem = self._targets.pop(stamp_ns)
            for old in [s for s in self._verdicts if s <= stamp_ns]:
                del self._verdicts[old]
            yield stamp_ns, target, problem, command
