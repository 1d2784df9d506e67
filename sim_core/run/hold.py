"""The platform's command policy: what it applies when setpoints come late or stop coming.

:class:`CommandHold` sits between the setpoint stage and the platform (stage protocol of
:mod:`sim_core.loop.tick`): fed every setpoint that arrives (:meth:`~CommandHold.setpoint`), it
returns at each tick the command the platform applies, as a :data:`~sim_core.loop.tick.Motion`,
and a :class:`HoldStatus`:

- *on time*: the newest setpoint, as it came;
- *late* (``age_s > 0``: the newest setpoint answers an older state than the previous tick's,
  which happens on the realtime clock only): carried ``age_s`` along its own motion
  (:func:`sim_core.loop.simulated_platform.extrapolate_command`) when ``age_s`` is at most
  ``late_setpoint_extrapolation_s``, held as it is beyond that, so a late answer does not add a
  period of delay;
- *stale*: no setpoint arrived for more than ``setpoint_timeout_s`` of loop time: the platform
  *holds*, i.e. continues the last command along its jerk-limited stop
  (:class:`sim_core.loop.stop.StopTrajectory`) and ignores later setpoints until :meth:`reset`
  (the next run). A frozen or dead setpoint publisher never leaves a moving command behind.
  (Every setpoint the generator accepts has its stop inside the stroke, so this stop is too.)
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

from sim_core.config.schema import Validated, param
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.simulated_platform import extrapolate_command
from sim_core.loop.stop import StopTrajectory
from sim_core.loop.tick import Motion, motion
from sim_core.run.timebase import S_PER_NS


@dataclass(frozen=True)
class HoldConfig(Validated):
    """The platform's tunables on late and stale setpoints (run config section ``hold``)."""

    setpoint_timeout_s: float = param(
        1.0,
        description="hold (jerk-limited stop) when no setpoint came for this long (loop time)",
        unit="s",
        gt=0.0,
    )
    late_setpoint_extrapolation_s: float = param(
        0.02,
        description="a setpoint answering an older state than the previous tick's is carried "
        "along its motion (p + v dt + a dt^2/2) by up to this much instead of being held, so a "
        "late answer does not add a period of delay; 0: hold it (default: 20 periods at 1 kHz)",
        unit="s",
        ge=0.0,
    )


class HoldStatus(enum.IntEnum):
    """Outcome of one tick of the command policy; larger is worse."""

    OK = 0
    LATE = 1
    """The newest setpoint answered an older state (extrapolated or held)."""
    HOLDING = 2
    """Setpoints stale: the command follows the jerk-limited stop of the last one."""


class CommandHold:
    """Setpoints in, the platform's command out (module docstring)."""

    def __init__(
        self, limits: Sequence[AxisLimits], period_s: float, config: HoldConfig | None = None
    ) -> None:
        self.config = config or HoldConfig()
        self.limits = (limits[0], limits[1])
        self.period_s = period_s
        self._setpoint = motion()
        self._command = motion()
        self.reset()

    def reset(self) -> None:
        """At rest at 0, no setpoint yet, not holding; the timeout counts from the next step."""
        self._setpoint[:] = 0.0
        self._command[:] = 0.0
        self._have_setpoint = False
        self._fresh = False
        self._last_fresh_s: float | None = None
        self.hold: StopTrajectory | None = None
        self.reason = ""
        self.late_setpoints = 0
        self._hold_ticks = 0

    def setpoint(self, value: Motion) -> None:
        """A setpoint arrived (ignored while holding)."""
        self._setpoint[:] = value
        self._have_setpoint = True
        self._fresh = True
        if self.hold is None:
            self._command[:] = value

    def step(self, t_s: float, inp: float) -> tuple[Motion, HoldStatus]:
        """The command for the tick at loop time ``t_s``; ``inp`` is the age of the newest
        setpoint (s): how much older a state it answers than the previous tick's (0: on time)."""
        if self._fresh or self._last_fresh_s is None:
            self._last_fresh_s = t_s
        self._fresh = False
        if self.hold is None and t_s - self._last_fresh_s > self.config.setpoint_timeout_s:
            self._begin_hold(t_s, t_s - self._last_fresh_s)
        status = HoldStatus.OK
        if inp > 0.0:
            self.late_setpoints += 1
            status = HoldStatus.LATE
            limit_s = self.config.late_setpoint_extrapolation_s
            if self.hold is None and self._have_setpoint and inp <= limit_s + 1e-12:
                extrapolate_command(self._setpoint, inp, self.limits, self._command)
        if self.hold is not None:
            self._hold_ticks += 1
            self.hold.at(self._hold_ticks * self.period_s, self._command)
            status = HoldStatus.HOLDING
        return self._command, status

    def _begin_hold(self, t_s: float, age_s: float) -> None:
        c = self._command
        self.hold = StopTrajectory(self.limits, c[0], c[1], c[2])
        self._hold_ticks = 0
        self.reason = (
            f"no setpoint for {age_s:.3f} s (timeout {self.config.setpoint_timeout_s:g} s, "
            f"at t = {t_s:.6f} s); holding: jerk-limited stop from the last setpoint"
        )

    @property
    def holding(self) -> bool:
        return self.hold is not None


def age_s(previous_tick_ns: int, setpoint_stamp_ns: int) -> float:
    """Age of a setpoint stamped ``setpoint_stamp_ns`` at a tick whose predecessor was stamped
    ``previous_tick_ns`` (both ns): 0 when it answers the previous tick's state."""
    if setpoint_stamp_ns < 0:
        return 0.0
    return max(previous_tick_ns - setpoint_stamp_ns, 0) * S_PER_NS
