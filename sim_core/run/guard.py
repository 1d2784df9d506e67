"""The envelope guard: the setpoint stage of the loop with its latch, its brake and its stops.

:class:`SetpointGuard` wraps the guarded ruckig generator (:class:`SetpointGenerator`, which keeps
every setpoint inside the envelope whatever the target) with the rules of a run, one
:meth:`~SetpointGuard.step` per tick (the stage protocol of :mod:`sim_core.loop.tick`: target in,
setpoint out as a :data:`~sim_core.loop.tick.Motion`, and a :class:`GuardStatus`):

- *commands* (the supervisor's :data:`~sim_core.loop.setpoints.COMMANDS`): ``track`` follows the
  targets and clears the latch (the next run); ``brake`` is a jerk-limited stop, then hold;
  ``return_to_neutral`` a stop, then a gentle move to 0;
- *latch*: a target the generator had to clamp (outside the stroke, velocity or acceleration
  limit, or whose stop would leave the stroke), a non-finite target or a refused message
  (:meth:`~SetpointGuard.refuse`) switches to ``brake`` at once (the setpoint of that tick is
  already the safe one); the first reason (which axis, which bound, the target, the loop time)
  stays until the next ``track``;
- *stale targets*: ``None`` in place of a target means none arrived for this tick. While tracking,
  the last target is repeated; once none has arrived for ``target_timeout_s`` of loop time the
  guard trips (``target stale``) and brakes, so a frozen or dead model cannot leave a moving
  command behind;
- *stops*: :attr:`~SetpointGuard.last_stop_s` is the loop time the last stop took, from the
  command to rest (periods counted), which the supervisor compares with ``stopping_time_s``.

Construction refuses a ``stopping_time_s`` shorter than the envelope's worst-case jerk-limited
stop (:func:`sim_core.loop.stop.worst_case_stop_s`): that is the stopping time an e-stop
guarantees.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sim_core.config.schema import Validated, param
from sim_core.errors import ConfigError
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.setpoints import (
    SetpointCommand,
    SetpointConfig,
    SetpointGenerator,
    SetpointStatus,
)
from sim_core.loop.stop import worst_case_stop_s
from sim_core.loop.tick import Motion, motion
from sim_core.run.timebase import s_to_ns
from sim_core.run.watchdog import StaleWatchdog, target_violation

_GUARDED = (SetpointStatus.CLAMPED, SetpointStatus.NONFINITE_INPUT)
"""Generator statuses that mean the target left the envelope: brake and report."""


@dataclass(frozen=True)
class GuardConfig(Validated):
    """The envelope guard's tunables (run config section ``guard``)."""

    stopping_time_s: float = param(
        0.15,
        description="guaranteed stopping time of a brake or e-stop from any state (loop time)",
        unit="s",
        gt=0.0,
    )
    target_timeout_s: float = param(
        0.75,
        description="brake when no target arrived for this long while tracking (loop time; the "
        "realtime node measures it on its steady clock)",
        unit="s",
        gt=0.0,
    )

    def check_envelope(self, limits: Sequence[AxisLimits]) -> None:
        """Refuse a stopping time shorter than the envelope's worst-case jerk-limited stop (the
        run config's check, so a file, a parameter set and the offline run refuse it alike)."""
        worst = max(worst_case_stop_s(lim) for lim in limits)
        if worst > self.stopping_time_s:
            raise ConfigError(
                f"guard.stopping_time_s = {self.stopping_time_s} s: the platform envelope needs "
                f"up to {worst:.4f} s for a jerk-limited stop (raise guard.stopping_time_s or "
                "the acceleration/jerk limits)"
            )


class GuardStatus(enum.IntEnum):
    """Outcome of one guard step; larger is worse."""

    OK = 0
    STOPPING = 1
    """A commanded brake or return to neutral (no fault)."""
    TRIPPED = 2
    """The latch holds a fault reason: braking."""


@dataclass(frozen=True)
class SetpointReport:
    """What the guard tells the supervisor (as diagnostics values on ROS)."""

    command: str = "track"
    at_rest: bool = True
    at_neutral: bool = True
    fault: str = ""
    last_stop_s: float = 0.0
    stopping_time_s: float = float("inf")

    def values(self) -> dict[str, object]:
        return {
            "command": self.command,
            "at_rest": self.at_rest,
            "at_neutral": self.at_neutral,
            "fault": self.fault,
            "last_stop_s": self.last_stop_s,
            "stopping_time_s": self.stopping_time_s,
        }

    @classmethod
    def from_values(cls, values: Mapping[str, str]) -> SetpointReport:
        """Read back :meth:`values` as strings (a diagnostics record); missing keys: defaults."""
        return cls(
            command=values.get("command", ""),
            at_rest=values.get("at_rest") == "True",
            at_neutral=values.get("at_neutral") == "True",
            fault=values.get("fault", ""),
            last_stop_s=float(values.get("last_stop_s", "0") or 0.0),
            stopping_time_s=float(values.get("stopping_time_s", "inf") or "inf"),
        )


class SetpointGuard:
    """Guarded setpoints with the run's latch, brake and stale-target rule (module docstring)."""

    def __init__(
        self,
        setpoints: SetpointConfig,
        limits: tuple[AxisLimits, AxisLimits],
        period_s: float,
        config: GuardConfig | None = None,
    ) -> None:
        self.config = config or GuardConfig()
        self.limits = limits
        self.config.check_envelope(limits)
        self.period_s = period_s
        self.generator = SetpointGenerator(setpoints, limits, period_s)
        self._stale = StaleWatchdog("target", self.config.target_timeout_s)
        self._out = motion()
        self._last_target = motion()
        self.reset()

    def reset(self) -> None:
        self.generator.reset()
        self.command_name = "track"
        self.fault = ""
        self.updates = 0
        self.last_stop_s = 0.0
        self.at_rest = self.at_neutral = True
        self.changed = False
        """Whether the last step changed ``at_rest`` or ``at_neutral`` (worth reporting)."""
        self.status_counts = {status.name: 0 for status in SetpointStatus}
        self._stop_updates: int | None = None
        self._problem = ""
        self._stale.reset()
        self._last_target[:] = 0.0
        self._out[:] = 0.0

    @property
    def mode(self) -> SetpointCommand:
        return self.generator.mode

    @property
    def settled(self) -> bool:
        """A stop is over: at rest when braking, at neutral when returning to neutral."""
        if self.mode is SetpointCommand.RETURN_TO_NEUTRAL:
            return self.generator.at_neutral
        return self.generator.at_rest and self.mode is SetpointCommand.BRAKE

    def report(self) -> SetpointReport:
        return SetpointReport(
            self.command_name,
            self.at_rest,
            self.at_neutral,
            self.fault,
            self.last_stop_s,
            self.config.stopping_time_s,
        )

    def command(self, name: str) -> None:
        """Apply a supervisor command (``ValueError`` for a name not in ``COMMANDS``)."""
        was_tracking = self.mode is SetpointCommand.TRACK
        self.generator.command(name)
        self.command_name = name
        if name == "track":
            self.fault = ""
            self._stop_updates = None
            self._stale.disarm()  # armed again by the first target
        elif was_tracking or self._stop_updates is None:
            self._stop_updates = self.updates

    def trip(self, reason: str) -> bool:
        """Latch a brake with ``reason``; ``False`` if a reason was latched already."""
        if self.fault:
            return False
        self.fault = reason
        if self.mode is SetpointCommand.TRACK:
            self.command(SetpointCommand.BRAKE)
        return True

    def refuse(self, problem: str) -> None:
        """The next step's target came in a message that was refused (``problem``)."""
        self._problem = problem

    def step(self, t_s: float, inp: Motion | None) -> tuple[Motion, GuardStatus]:
        """One tick at loop time ``t_s`` with the target (``None``: none arrived)."""
        now_ns = s_to_ns(t_s)
        target = self._last_target
        if inp is None:
            trip = self._stale.check(now_ns) if self.mode is SetpointCommand.TRACK else None
            if trip is not None:
                self.trip(f"target stale: {trip.message}")
        else:
            if not self._stale.armed and self.command_name == "track" and not self.fault:
                self._stale.arm(now_ns)
            self._stale.feed(now_ns)
            target[:] = inp
        setpoint, status = self.generator.step(t_s, target)
        reason = f"target refused: {self._problem}" if self._problem else ""
        self._problem = ""
        if status in _GUARDED and not reason:
            reason = (
                target_violation(self.limits, target[0], target[1], target[2])
                or "target outside the planning envelope (clamped)"
            )
        out = self._out
        out[:] = setpoint
        self._count(status)
        if reason:
            self.trip(f"envelope guard at t = {t_s:.6f} s: {reason}")
        if self.fault:
            return out, GuardStatus.TRIPPED
        return out, GuardStatus.OK if self.mode is SetpointCommand.TRACK else GuardStatus.STOPPING

    def _count(self, status: SetpointStatus) -> None:
        self.updates += 1
        self.status_counts[status.name] += 1
        at_rest, at_neutral = self.generator.at_rest, self.generator.at_neutral
        self.changed = at_rest != self.at_rest or at_neutral != self.at_neutral
        if not self.changed:
            return
        self.at_rest, self.at_neutral = at_rest, at_neutral
        if at_rest and self._stop_updates is not None:
            self.last_stop_s = (self.updates - self._stop_updates) * self.period_s
            if self.mode is SetpointCommand.BRAKE:
                self._stop_updates = None


def nan_target() -> Motion:
    """A target of NaNs (what a refused message stands for)."""
    return np.full((3, 2), np.nan)
