"""The platform's tick with its rules: command hold, the simulated servo axes, following error.

:class:`PlatformStage` is what the motion platform node and the offline loop both step once per
tick (stage protocol of :mod:`sim_core.loop.tick`): the command of
:class:`~sim_core.run.hold.CommandHold` (the newest setpoint, extrapolated when late, the hold
along the jerk-limited stop when stale) drives :class:`~sim_core.loop.simulated_platform.Platform`,
and the :class:`~sim_core.run.watchdog.TrackingWatchdog` compares command and measurement. The
first fault (the hold, or the following error) is latched in :attr:`~PlatformStage.fault` with what
and when.
"""

from __future__ import annotations

from sim_core.loop.platform_config import PlatformConfig
from sim_core.loop.simulated_platform import Platform, PlatformStatus
from sim_core.loop.tick import Motion, motion
from sim_core.run.hold import CommandHold, HoldConfig, HoldStatus
from sim_core.run.policy import TrackingConfig
from sim_core.run.timebase import s_to_ns


class PlatformStage:
    """Setpoints in, the measured platform state out (module docstring)."""

    def __init__(
        self,
        config: PlatformConfig,
        period_s: float,
        hold: HoldConfig | None = None,
        tracking: TrackingConfig | None = None,
        *,
        subject: str = "setpoint",
    ) -> None:
        self.hold = CommandHold(config.limits(), period_s, hold)
        self.platform = Platform(config, period_s)
        self.tracking = (tracking or TrackingConfig()).watchdog()
        self.subject = subject
        self.measured = motion()
        self.counts = {"saturated_steps": 0, "nonfinite_commands": 0}
        self.fault = ""

    def reset(self) -> None:
        """The platform at rest at 0 and a new run's rules (:meth:`restart`)."""
        self.platform.reset()
        self.measured[:] = 0.0
        self.restart()

    def restart(self) -> None:
        """A new run on the same platform: no hold, no fault, the watchdog cleared."""
        self.hold.reset()
        self.tracking.reset()
        self.fault = ""

    def latch(self, fault: str) -> bool:
        """Latch ``fault`` unless one is latched; whether it was."""
        if self.fault:
            return False
        self.fault = fault
        return True

    def step(self, t_s: float, inp: float) -> tuple[Motion, HoldStatus]:
        """The state at loop time ``t_s`` (the tick's new time) under the command; ``inp`` is the
        age of the newest setpoint (:meth:`sim_core.run.hold.CommandHold.step`)."""
        command, status = self.hold.step(t_s, inp)
        if status == HoldStatus.HOLDING:
            self.latch(f"stale: {self.subject}: {self.hold.reason}")
        m, platform_status = self.platform.step(t_s, command)
        measured = self.measured
        measured[:] = m
        trip = self.tracking.check(command[0], measured[0], s_to_ns(t_s))
        if trip is not None:
            self.latch(f"{trip.watchdog}: {trip.message}")
        if platform_status == PlatformStatus.SATURATED:
            self.counts["saturated_steps"] += 1
        elif platform_status == PlatformStatus.NONFINITE_COMMAND:
            self.counts["nonfinite_commands"] += 1
        return measured, status
