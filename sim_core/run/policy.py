"""The rules of a run in one bundle: the tunables every run-policy object is built from.

:class:`RunPolicy` holds one typed, frozen config per rule (the supervisor's state machine, the
envelope guard, the platform's command hold, the following-error watchdog). Each is a section of
the run config (``supervisor``, ``guard``, ``hold``, ``tracking``; ``overrun`` for the realtime
platform): the offline loop takes them from the config (``policy`` of
:class:`sim_core.hybrid.builder.LoopBuilder`), each node declares its part as parameters under
the same names (``guard.stopping_time_s``), so an offline run and a ROS run of the same config
follow the same rules.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sim_core.config.schema import Validated, param
from sim_core.run.guard import GuardConfig
from sim_core.run.hold import HoldConfig
from sim_core.run.supervisor import SupervisorConfig
from sim_core.run.watchdog import OverrunWatchdog, TrackingWatchdog


@dataclass(frozen=True)
class TrackingConfig(Validated):
    """The platform's following-error watchdog (run config section ``tracking``)."""

    tracking_error_heave_m: float = param(
        0.02, description="following-error bound of heave", unit="m", gt=0.0
    )
    tracking_error_pitch_rad: float = param(
        0.1, description="following-error bound of pitch", unit="rad", gt=0.0
    )
    tracking_n_consecutive: int = param(
        20, description="ticks in a row beyond the bound before the watchdog trips", ge=1
    )

    def watchdog(self) -> TrackingWatchdog:
        bounds = (self.tracking_error_heave_m, self.tracking_error_pitch_rad)
        return TrackingWatchdog(bounds, self.tracking_n_consecutive)


@dataclass(frozen=True)
class OverrunConfig(Validated):
    """The realtime platform's loop-timing watchdog (run config section ``overrun``)."""

    overrun_max_interval_s: float = param(
        0.5,
        description="realtime: fault when one tick interval is longer than this",
        unit="s",
        gt=0.0,
    )
    overrun_max_late_fraction: float = param(
        1.0,
        description="realtime: fault when more of the last 1000 ticks are late (1: off)",
        gt=0.0,
        le=1.0,
    )

    def watchdog(self, period_s: float) -> OverrunWatchdog:
        return OverrunWatchdog(
            "platform loop",
            period_s,
            self.overrun_max_interval_s,
            max_late_fraction=self.overrun_max_late_fraction,
        )


@dataclass(frozen=True)
class RunPolicy:
    """Every run-policy tunable (module docstring)."""

    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    guard: GuardConfig = field(default_factory=GuardConfig)
    hold: HoldConfig = field(default_factory=HoldConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
