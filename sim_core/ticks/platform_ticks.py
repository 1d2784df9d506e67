"""When the platform ticks, and the times of a tick: the bookkeeping of the motion platform node.

- Lockstep (:meth:`PlatformTicks.due`): tick 0 on the first ``/clock``; tick ``k + 1`` once
  ``/clock`` has reached ``t_{k+1} = t_k + T`` *and* the setpoint stamped ``t_k`` has arrived,
  stamped exactly ``t_{k+1}``. When ``/clock`` is re-sent while the first step has waited more than
  ``republish_after_s`` (steady), the first measured state is to be sent again
  (:meth:`PlatformTicks.clock`; idempotent: the nodes answer a repeated stamp with their output).
- Both clocks: the age of the newest setpoint at a tick (:func:`sim_core.run.hold.age_s`) and the
  run time of a tick, since the stamp of the run's first tick (:meth:`PlatformTicks.begin` starts
  a run); a steady time told in run time, for the overrun watchdog's trips.
"""

from __future__ import annotations

from sim_core.run.hold import age_s
from sim_core.run.timebase import S_PER_NS, s_to_ns


class PlatformTicks:
    """The ticks' counter and stamps, the newest setpoint's and ``/clock``'s (module docstring)."""

    def __init__(self, period_ns: int, republish_after_s: float = 1.0) -> None:
        self.period_ns = period_ns
        self.republish_after_ns = s_to_ns(republish_after_s)
        self.origin_ns: int | None = None  # the stamp of a run's first tick: run time 0
        self.run_steady_ns = 0  # the steady time of that tick
        self.clear()

    def clear(self) -> None:
        """No tick yet, no setpoint, no ``/clock``."""
        self.k = 0
        self.last_stamp_ns = self.setpoint_stamp_ns = self.clock_ns = -1
        self.first_tick_steady_ns = 0

    def begin(self) -> None:
        """A run begins: its run time starts at its next tick."""
        self.origin_ns = None

    def setpoint(self, stamp_ns: int) -> None:
        self.setpoint_stamp_ns = stamp_ns

    def clock(self, clock_ns: int, steady_ns: int) -> bool:
        """``/clock`` at ``clock_ns``; whether the first measured state is to be sent again."""
        resent = clock_ns == self.clock_ns
        self.clock_ns = max(self.clock_ns, clock_ns)
        waiting = self.k == 1 and self.setpoint_stamp_ns != self.last_stamp_ns
        waited_ns = steady_ns - self.first_tick_steady_ns
        return resent and waiting and waited_ns > self.republish_after_ns

    def due(self) -> int | None:
        """Lockstep: the stamp of the tick due now, or None (wait)."""
        if self.clock_ns < 0:
            return None
        if self.k == 0:
            return self.clock_ns
        next_ns = self.last_stamp_ns + self.period_ns
        if self.clock_ns >= next_ns and self.setpoint_stamp_ns == self.last_stamp_ns:
            return next_ns
        return None

    def start(self, stamp_ns: int, steady_ns: int) -> tuple[float, float]:
        """A tick stamped ``stamp_ns`` starts (at steady ``steady_ns``): its run time and the
        newest setpoint's age, both s."""
        if self.origin_ns is None:
            self.origin_ns, self.run_steady_ns = stamp_ns, steady_ns
        run_time_s = (stamp_ns - self.origin_ns) * S_PER_NS
        return run_time_s, age_s(self.last_stamp_ns, self.setpoint_stamp_ns)

    def done(self, stamp_ns: int, steady_ns: int) -> None:
        """The tick stamped ``stamp_ns`` is published (at steady ``steady_ns``)."""
        self.last_stamp_ns = stamp_ns
        if self.k == 0:
            self.first_tick_steady_ns = steady_ns
        self.k += 1

    def run_ns(self, steady_ns: int) -> int:
        """The steady time ``steady_ns`` in run time (0 before the run's first tick)."""
        return steady_ns - self.run_steady_ns if self.origin_ns is not None else 0
