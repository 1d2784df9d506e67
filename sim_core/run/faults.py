"""Fault injection at a loop time: the one hook that offline runs and the ROS nodes both take.

Drills and the offline/lockstep equivalence tests inject faults through the ``faults`` section of
the run config (:class:`FaultInjection`, every time in s of loop time, negative: off). The offline
loop (:func:`sim_core.studies.simulation.simulate_hybrid`) and the nodes ask the same
:class:`FaultInjector` what to do at the loop time ``t_s`` of each tick, so a fault lands on the
same tick in both:

- ``nan_wrench_at_s``, ``nan_wrench_count``: the balance wrench of that many ticks is all NaN
  (the load source publishes it; the load kernel itself is unaffected);
- ``target_heave_at_s``, ``target_heave_m``: the heave target position of that one tick is
  replaced by ``target_heave_m`` (beyond the stroke, it trips the envelope guard);
- ``stale_target_at_s``: from that tick on the setpoint stage receives no target (a frozen or
  dead model; the setpoint publisher drops what arrives);
- ``estop_at_s``, ``stop_at_s``: the supervisor receives an e-stop or a stop request on that tick.

A tick at loop time ``t`` is "at" ``at_s`` when ``|t - at_s| < period / 2``, so a time given in
round milliseconds hits exactly one tick of a 1 kHz loop.
"""

from __future__ import annotations

from dataclasses import dataclass

from sim_core.config.schema import Validated, param
from sim_core.errors import ConfigError


@dataclass(frozen=True)
class FaultInjection(Validated):
    """Faults injected at a loop time (drills and tests); every time negative: off."""

    nan_wrench_at_s: float = param(
        -1.0, description="loop time of the first all-NaN balance wrench (negative: off)", unit="s"
    )
    nan_wrench_count: int = param(1, description="number of NaN wrenches in a row", ge=1)
    target_heave_at_s: float = param(
        -1.0,
        description="loop time of the one tick whose heave target is replaced (negative: off)",
        unit="s",
    )
    target_heave_m: float = param(
        0.0,
        description="the injected heave target position (beyond the stroke: a guard trip)",
        unit="m",
    )
    stale_target_at_s: float = param(
        -1.0,
        description="loop time from which the setpoint stage receives no target (negative: off)",
        unit="s",
    )
    estop_at_s: float = param(
        -1.0, description="loop time of an e-stop at the supervisor (negative: off)", unit="s"
    )
    stop_at_s: float = param(
        -1.0, description="loop time of a stop request at the supervisor (negative: off)", unit="s"
    )


class FaultInjector:
    """What :class:`FaultInjection` injects at a loop time ``t_s`` (module docstring)."""

    def __init__(self, faults: FaultInjection, period_s: float) -> None:
        if not period_s > 0.0:
            raise ConfigError(f"fault injection period_s = {period_s!r}: expected > 0 s")
        self.faults = faults
        self._half = 0.5 * period_s
        self.period_s = period_s

    @property
    def active(self) -> bool:
        """Whether any fault is configured."""
        f = self.faults
        times = (f.nan_wrench_at_s, f.target_heave_at_s, f.stale_target_at_s)
        return any(t >= 0.0 for t in (*times, f.estop_at_s, f.stop_at_s))

    def _at(self, t_s: float, at_s: float) -> bool:
        return at_s >= 0.0 and abs(t_s - at_s) < self._half

    def nan_wrench(self, t_s: float) -> bool:
        """Whether the balance wrench of this tick is replaced by NaN."""
        start = self.faults.nan_wrench_at_s
        if start < 0.0:
            return False
        first = start - self._half
        return first <= t_s < first + self.faults.nan_wrench_count * self.period_s

    def target_heave(self, t_s: float) -> float | None:
        """The injected heave target position of this tick, or ``None``."""
        if self._at(t_s, self.faults.target_heave_at_s):
            return self.faults.target_heave_m
        return None

    def target_dropped(self, t_s: float) -> bool:
        """Whether the setpoint stage receives no target on this tick."""
        start = self.faults.stale_target_at_s
        return start >= 0.0 and t_s > start - self._half

    def estop(self, t_s: float) -> bool:
        return self._at(t_s, self.faults.estop_at_s)

    def stop(self, t_s: float) -> bool:
        return self._at(t_s, self.faults.stop_at_s)
