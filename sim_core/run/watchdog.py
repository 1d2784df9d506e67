"""Watchdogs of the hybrid loop: pure detectors that say what went wrong, when, and by how much.

Each detector is fed with explicit integer nanosecond times (the caller's clock: sim time in
lockstep, steady time in realtime) and returns ``None`` while all is well, or a :class:`Trip` the
first time its condition holds. A tripped detector stays tripped (it returns the same trip again)
until :meth:`reset`: a fault is latched, its reason does not flicker.

- :class:`StaleWatchdog`: no input for longer than ``timeout_s`` after :meth:`~StaleWatchdog.arm`
  (balance wrench at the supervisor, targets at the setpoint publisher, setpoints at the platform,
  diagnostics heartbeats of every node);
- :class:`DivergenceWatchdog`: a model state that is non-finite or beyond ``bound``
  (:class:`sim_core.loop.tick.KernelStatus` ``DIVERGED`` is the kernel's own verdict);
- :class:`OverrunWatchdog`: loop cycles longer than ``max_interval_s``, or more than
  ``max_late_fraction`` of the last ``window`` cycles late (longer than 1.5 periods);
- :class:`TrackingWatchdog`: commanded minus measured platform position beyond a per-axis bound
  for ``n_consecutive`` samples (a drive's following-error monitor);
- :func:`target_violation`: which envelope bound a setpoint target breaks (the envelope guard's
  reason for braking, :mod:`sim_core.run.guard`).

The decisions taken on a trip (brake, hold, fault) are the run policy's: :mod:`sim_core.run.guard`,
:mod:`sim_core.run.hold` and :mod:`sim_core.run.supervisor`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim_core.errors import ConfigError
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.stop import stop_range, stop_segments
from sim_core.loop.tick import AXES
from sim_core.run.timebase import NS_PER_S


@dataclass(frozen=True)
class Trip:
    """One detected fault: which watchdog, on what, a human detail, and when (ns)."""

    watchdog: str
    subject: str
    detail: str
    stamp_ns: int

    @property
    def message(self) -> str:
        return f"{self.subject}: {self.detail} (at t = {self.stamp_ns / NS_PER_S:.6f} s)"


def _positive(name: str, value: float, unit: str) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ConfigError(f"{name} = {value!r} {unit}: expected a finite value > 0 {unit}")


class StaleWatchdog:
    """Input freshness: trips when nothing was fed for more than ``timeout_s``.

    Disarmed until :meth:`arm` (so nothing trips before the run starts); :meth:`feed` records an
    arrival; :meth:`check` compares the time since the last arrival (or since arming) with the
    timeout.
    """

    def __init__(self, subject: str, timeout_s: float) -> None:
        _positive(f"{subject} timeout", timeout_s, "s")
        self.subject = subject
        self.timeout_ns = round(timeout_s * NS_PER_S)
        self._armed = False
        self._last_ns = 0
        self._fed = False
        self.trip: Trip | None = None

    @property
    def armed(self) -> bool:
        return self._armed

    def arm(self, now_ns: int) -> None:
        """Start watching at ``now_ns`` (the first input is due within the timeout)."""
        self._armed = True
        self._fed = False
        self._last_ns = now_ns
        self.trip = None

    def disarm(self) -> None:
        self._armed = False

    def feed(self, now_ns: int) -> None:
        self._fed = True
        self._last_ns = max(self._last_ns, now_ns)

    def age_ns(self, now_ns: int) -> int:
        return now_ns - self._last_ns

    def check(self, now_ns: int) -> Trip | None:
        if self.trip is not None or not self._armed:
            return self.trip
        age_ns = now_ns - self._last_ns
        if age_ns > self.timeout_ns:
            since = "the last one" if self._fed else "arming"
            self.trip = Trip(
                "stale",
                self.subject,
                f"nothing for {age_ns / NS_PER_S:.3f} s since {since} "
                f"(timeout {self.timeout_ns / NS_PER_S:g} s)",
                now_ns,
            )
        return self.trip

    def reset(self) -> None:
        self.trip = None
        self._armed = False


class DivergenceWatchdog:
    """A model state that grows without bound: non-finite, or ``max |x_i| > bound``."""

    def __init__(self, subject: str, bound: float) -> None:
        _positive(f"{subject} state bound", bound, "")
        self.subject = subject
        self.bound = bound
        self.trip: Trip | None = None

    def check(
        self, state: NDArray[np.float64], stamp_ns: int, *, diverged: bool = False
    ) -> Trip | None:
        """``diverged``: the kernel's own verdict (e.g. a non-finite step), reported as such."""
        if self.trip is not None:
            return self.trip
        finite = bool(np.isfinite(state).all())
        peak = float(np.max(np.abs(state))) if finite and state.size else 0.0
        if not finite or peak > self.bound or diverged:
            size = "non-finite" if not finite else f"max |x| = {peak:.4g}"
            self.trip = Trip(
                "diverged",
                self.subject,
                f"model state {size} (bound {self.bound:g}): the model diverged",
                stamp_ns,
            )
        return self.trip

    def reset(self) -> None:
        self.trip = None


class OverrunWatchdog:
    """Loop timing: one cycle longer than ``max_interval_s``, or too many late cycles.

    A cycle is *late* when it lasts more than 1.5 nominal periods. :attr:`missed_cycles` counts
    the periods that had no cycle at all, on the grid of a period timer started at the first tick
    (as rcl's timers are: a late tick keeps its slot, a tick more than a period late is skipped):
    ``floor((now - first) / period) + 1`` slots so far minus the ticks seen. The late fraction is
    taken over the last ``window`` cycles (only once ``window`` cycles have been seen);
    ``max_late_fraction = 1`` switches that criterion off.
    """

    def __init__(
        self,
        subject: str,
        period_s: float,
        max_interval_s: float,
        *,
        window: int = 1000,
        max_late_fraction: float = 1.0,
    ) -> None:
        _positive(f"{subject} period", period_s, "s")
        _positive(f"{subject} max_interval_s", max_interval_s, "s")
        if max_interval_s < period_s:
            raise ConfigError(
                f"{subject} max_interval_s = {max_interval_s} s: expected >= the loop period "
                f"{period_s} s"
            )
        if not 0.0 < max_late_fraction <= 1.0:
            raise ConfigError(
                f"{subject} max_late_fraction = {max_late_fraction}: expected in (0, 1]"
            )
        if window < 1:
            raise ConfigError(f"{subject} window = {window} cycles: expected >= 1")
        self.subject = subject
        self.period_ns = round(period_s * NS_PER_S)
        self.max_interval_ns = round(max_interval_s * NS_PER_S)
        self.max_late_fraction = max_late_fraction
        self._late: deque[bool] = deque(maxlen=window)
        self._n_late = 0
        self._last_ns: int | None = None
        self.cycles = 0
        self.late_cycles = 0
        self.missed_cycles = 0
        self._missed_before = 0
        self._first_ns = 0
        self._ticks_since_first = 0
        self.max_seen_ns = 0
        self.trip: Trip | None = None

    def tick(self, now_ns: int) -> Trip | None:
        """One loop cycle completed at ``now_ns``."""
        if self._last_ns is None:
            self._last_ns = self._first_ns = now_ns
            self._ticks_since_first = 1
            return self.trip
        self._ticks_since_first += 1
        slots = (now_ns - self._first_ns) // self.period_ns + 1
        self.missed_cycles = self._missed_before + max(slots - self._ticks_since_first, 0)
        interval = now_ns - self._last_ns
        self._last_ns = now_ns
        self.cycles += 1
        self.max_seen_ns = max(self.max_seen_ns, interval)
        late = interval * 2 > 3 * self.period_ns
        if len(self._late) == self._late.maxlen and self._late[0]:
            self._n_late -= 1
        self._late.append(late)
        self._n_late += late
        self.late_cycles += late
        if self.trip is not None:
            return self.trip
        if interval > self.max_interval_ns:
            self.trip = Trip(
                "overrun",
                self.subject,
                f"cycle of {interval / NS_PER_S * 1e3:.1f} ms "
                f"(budget {self.max_interval_ns / NS_PER_S * 1e3:g} ms, "
                f"period {self.period_ns / NS_PER_S * 1e3:g} ms)",
                now_ns,
            )
        elif (
            self.max_late_fraction < 1.0
            and len(self._late) == self._late.maxlen
            and self._n_late > self.max_late_fraction * len(self._late)
        ):
            self.trip = Trip(
                "overrun",
                self.subject,
                f"{self._n_late} of the last {len(self._late)} cycles late "
                f"(budget {self.max_late_fraction:.0%})",
                now_ns,
            )
        return self.trip

    def restart(self) -> None:
        """Forget the last tick time (after a deliberate pause, e.g. deactivation)."""
        self._last_ns = None
        self._missed_before = self.missed_cycles


class TrackingWatchdog:
    """Platform following error: ``|commanded - measured| > bound`` on an axis for
    ``n_consecutive`` samples in a row (one sample of measurement noise does not trip)."""

    def __init__(self, bounds: Sequence[float], n_consecutive: int = 10) -> None:
        for axis, bound in zip(AXES, bounds, strict=True):
            _positive(f"{axis} tracking error bound", bound, "m or rad")
        if n_consecutive < 1:
            raise ConfigError(f"tracking n_consecutive = {n_consecutive}: expected >= 1")
        self.bounds = tuple(float(b) for b in bounds)
        self.n_consecutive = n_consecutive
        self._count = [0, 0]
        self.peak = [0.0, 0.0]
        self.trip: Trip | None = None

    def check(
        self,
        commanded: Sequence[float] | NDArray[np.float64],
        measured: Sequence[float] | NDArray[np.float64],
        stamp_ns: int,
    ) -> Trip | None:
        if self.trip is not None:
            return self.trip
        for i, axis in enumerate(AXES):
            error = abs(float(commanded[i]) - float(measured[i]))
            if not math.isfinite(error):
                error = math.inf
            self.peak[i] = max(self.peak[i], error)
            self._count[i] = self._count[i] + 1 if error > self.bounds[i] else 0
            if self._count[i] >= self.n_consecutive:
                unit = "m" if axis == "heave" else "rad"
                self.trip = Trip(
                    "tracking",
                    f"{axis} tracking",
                    f"|commanded - measured| = {error:.4g} {unit} beyond {self.bounds[i]:g} {unit}"
                    f" for {self._count[i]} samples",
                    stamp_ns,
                )
                break
        return self.trip

    def reset(self) -> None:
        self._count = [0, 0]
        self.trip = None


def target_violation(
    limits: Sequence[AxisLimits],
    position: Sequence[float],
    velocity: Sequence[float],
    acceleration: Sequence[float],
) -> str:
    """Why a target is outside the envelope (first axis and bound found), or ``""``.

    Checks in order: non-finite components, stroke, velocity, acceleration, and whether the
    jerk-limited stop from the target state stays inside the stroke and below the velocity limit.
    """
    for i, (axis, lim) in enumerate(zip(AXES, limits, strict=True)):
        unit = "m" if axis == "heave" else "rad"
        p, v, a = float(position[i]), float(velocity[i]), float(acceleration[i])
        if not (math.isfinite(p) and math.isfinite(v) and math.isfinite(a)):
            return f"{axis} target non-finite (p={p}, v={v}, a={a})"
        if not lim.stroke_min <= p <= lim.stroke_max:
            return (
                f"{axis} target position {p:.6g} {unit} outside the stroke "
                f"[{lim.stroke_min:g}, {lim.stroke_max:g}] {unit}"
            )
        if abs(v) > lim.max_velocity:
            return f"{axis} target velocity {v:.6g} {unit}/s beyond {lim.max_velocity:g} {unit}/s"
        if abs(a) > lim.max_acceleration:
            return (
                f"{axis} target acceleration {a:.6g} {unit}/s^2 beyond "
                f"{lim.max_acceleration:g} {unit}/s^2"
            )
        if abs(v) + a * a / (2.0 * lim.max_jerk) > lim.max_velocity:
            return f"{axis} target (v={v:.6g}, a={a:.6g}) would need more than {lim.max_velocity:g}"
        lo, hi = stop_range(p, v, a, stop_segments(v, a, lim.max_acceleration, lim.max_jerk))
        if lo < lim.stroke_min or hi > lim.stroke_max:
            return (
                f"{axis} target (p={p:.6g} {unit}, v={v:.6g} {unit}/s) cannot stop inside the "
                f"stroke [{lim.stroke_min:g}, {lim.stroke_max:g}] {unit}: its stop reaches "
                f"[{lo:.6g}, {hi:.6g}]"
            )
    return ""
