"""The synchronisation watchdog: does the platform follow the loop, and is the loop growing?

The two rules that fault a closed loop that has gone unstable, *out of sync* and *energy
growth*, beside the other watchdogs of :mod:`sim_core.run.watchdog` and reporting in their shape
(a latched :class:`~sim_core.run.watchdog.Trip`). It is built for every feedback run, with or
without compensation (:mod:`sim_core.hybrid.builder`).

Per axis it compares the measured motion at ``t_k`` with the motion the loop wanted at ``t_k``
(the setpoint of the tick that aimed at ``t_k``: ``lead`` periods earlier, that axis's horizon
of the compensator; one period for the bare loop), and keeps

- the *tracking indicator* after Mercan and Ricles (2007), the area enclosed by the curve of the
  measured against the wanted position, ``TI = 1/2 sum (x_m dx_w - x_w dx_m)`` (trapezoids): for
  a sine lagging by ``phi`` it changes by ``-pi A^2 sin(phi)`` per cycle, so it runs away
  negative while the platform lags (the transfer system feeds energy into the loop) and positive
  while it leads;
- the RMS tracking error and the RMS wanted motion over consecutive windows of ``window_s``;
  the platform is *out of sync* when the error exceeds both ``ratio`` times the wanted motion
  and ``floor`` in ``n_windows`` windows in a row: an unstable loop (growing, or held in a limit
  cycle by the platform's saturations), seen before the envelope guard has to stop it;
- the *energy* the transfer system feeds into the loop over each window, ``E = -dTI`` (the
  tracking indicator's change), against what a sine of the window's wanted motion would take at
  a lag ``phi``: for ``w = A sin(omega t)`` and ``x_m = A sin(omega t - phi)``,
  ``-dTI/dt = A^2 omega sin(phi) / 2`` and ``sqrt(<w^2> <w'^2>) = A^2 omega / 2``, so
  ``s = E / (T_w sqrt(<w^2> <w'^2>)) = sin(phi)``, the effective lag whatever the amplitude and
  frequency (exactly so over whole half cycles; slower motion reads high). Over the last
  ``n_windows`` windows together, the loop's *energy grows* when that ``s`` exceeds
  ``energy_ratio`` and the energy fed exceeds ``energy_floor`` (units^2 per second) times their
  length: the platform keeps feeding the loop
  energy the structure has to dissipate (a growing loop, or one held in a limit cycle by the
  platform's saturations). A stable loop after a gust feeds energy in both directions, or
  little. For a sine lagging by ``phi`` this latches ``n_windows`` windows after the start when
  ``sin(phi) > energy_ratio``, never otherwise.

The monitor watches the loop only while it is closed: once the supervisor's command is no longer
``track`` (a stop, a brake, the return to neutral) the platform follows the stop trajectory, not
the model's target, and :meth:`pause` freezes the indicators (the windows under way are dropped);
:meth:`resume` starts the windows afresh.

Statuses: ``OK``; ``OUT_OF_SYNC`` (the tracking error), ``ENERGY_GROWTH`` (the energy), each
latched until :meth:`reset`; the step reports the larger of those latched.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from sim_core.loop.tick import FloatArray, Motion
from sim_core.run.timebase import s_to_ns
from sim_core.run.watchdog import Trip


class SyncStatus(enum.IntEnum):
    OK = 0
    OUT_OF_SYNC = 1
    """The tracking error stays large against the motion: the loop is unstable."""
    ENERGY_GROWTH = 2
    """The platform keeps feeding the loop energy at a large effective lag: a growing loop."""


class SyncWatchdog:
    """A :class:`sim_core.loop.tick.Stage` with input (setpoint sent at this tick, measured
    motion at this tick), each (3, 2); output the tracking indicators (2,).

    ``lead_periods``: per axis (heave, pitch), how many ticks before ``t_k`` the setpoint that
    aims at ``t_k`` was sent (one number: both axes)."""

    def __init__(
        self,
        period_s: float,
        lead_periods: int | tuple[int, int],
        *,
        window_s: float = 0.05,
        ratio: float = 0.2,
        n_windows: int = 3,
        floor: tuple[float, float] = (1e-4, 1e-4),
        energy_ratio: float = 0.25,
        energy_floor: tuple[float, float] = (1e-6, 1e-6),
    ) -> None:
        leads = (lead_periods, lead_periods) if isinstance(lead_periods, int) else lead_periods
        if len(leads) != 2 or min(leads) < 1:
            raise ValueError(f"lead_periods = {lead_periods}: expected >= 1 per axis")
        self.lead_periods: tuple[int, int] = (int(leads[0]), int(leads[1]))
        # Python lists and floats: the step is scalar arithmetic (cheaper than numpy's)
        self._wanted = [[0.0, 0.0] for _ in range(max(self.lead_periods))]
        self._window = max(1, round(window_s / period_s))
        self._ratio, self._n_windows = ratio, n_windows
        self._floor = floor
        self.period_s = period_s
        self._energy_ratio, self._energy_floor = energy_ratio, energy_floor
        self.tracking_indicator = np.zeros(2)
        """Per axis, the area enclosed by measured against wanted position (module docstring)."""
        self.rms_error = np.zeros(2)
        self.energy_lag = np.zeros(2)
        """``s`` of the last ``n_windows`` windows per axis (the sine of the effective lag; 0
        without motion)."""
        # per window of the last n_windows: energy fed, sum of w^2, sum of (dw)^2, ticks
        self._fed = [[0.0, 0.0] for _ in range(n_windows)]
        self._wanted_sq = [[0.0, 0.0] for _ in range(n_windows)]
        self._step_sq = [[0.0, 0.0] for _ in range(n_windows)]
        self._ticks = [0] * n_windows
        self.out_of_sync_at_s: float | None = None
        self.energy_growth_at_s: float | None = None
        self.reset()  # the indicators, the last tick's positions and the windows

    def reset(self) -> None:
        for wanted in self._wanted:
            wanted[:] = [0.0, 0.0]
        self._tick = 0
        self.tracking_indicator[:] = 0.0
        self._indicator = [0.0, 0.0]
        self.rms_error[:] = 0.0
        self.energy_lag[:] = 0.0
        self._drop_windows()
        self._previous = [0.0, 0.0]  # (wanted, measured) positions of the last tick, per axis
        self._previous_measured = [0.0, 0.0]
        self._fresh = False
        self.out_of_sync_at_s = None
        self.energy_growth_at_s = None
        self.paused = False

    @property
    def status(self) -> SyncStatus:
        """The larger latched status (``OK`` if none)."""
        if self.energy_growth_at_s is not None:
            return SyncStatus.ENERGY_GROWTH
        if self.out_of_sync_at_s is not None:
            return SyncStatus.OUT_OF_SYNC
        return SyncStatus.OK

    @property
    def fault_at_s(self) -> float | None:
        """When the first criterion latched (``None``: neither)."""
        times = [t for t in (self.out_of_sync_at_s, self.energy_growth_at_s) if t is not None]
        return min(times) if times else None

    def reason(self) -> str:
        """What latched first, in words (empty if nothing)."""
        if self.fault_at_s is None:
            return ""
        if self.fault_at_s == self.out_of_sync_at_s:
            return f"tracking error beyond {100 * self._ratio:g} % of the motion"
        lag = math.degrees(math.asin(min(self._energy_ratio, 1.0)))
        return f"energy growth: the platform feeding the loop energy at a lag beyond {lag:.1f} deg"

    @property
    def trip(self) -> Trip | None:
        """The first rule that latched, in the watchdogs' shape (``None``: neither)."""
        at_s = self.fault_at_s
        if at_s is None:
            return None
        rule = "out_of_sync" if at_s == self.out_of_sync_at_s else "energy_growth"
        detail = f"out of sync with the model ({self.reason()}): the loop is unstable"
        return Trip(rule, "platform", detail, s_to_ns(at_s))

    def values(self) -> dict[str, float]:
        """The tracking indicator, RMS tracking error and energy lag per axis, named with their
        units, as a report carries them."""
        indicator, error, lag = self.tracking_indicator, self.rms_error, self.energy_lag
        return {
            "tracking_indicator_heave_m2": float(indicator[0]),
            "tracking_indicator_pitch_rad2": float(indicator[1]),
            "tracking_rms_error_heave_m": float(error[0]),
            "tracking_rms_error_pitch_rad": float(error[1]),
            "energy_lag_heave": float(lag[0]),
            "energy_lag_pitch": float(lag[1]),
        }

    def pause(self) -> None:
        """The loop is open (the platform stops): no comparison until :meth:`resume`."""
        self.paused = True
        self._drop_windows()

    def resume(self) -> None:
        """The loop is closed again: the next step starts a new window."""
        if self.paused:
            self.paused = False
            self._drop_windows()
            self._fresh = True  # the positions of the last tick watched are stale

    def _drop_windows(self) -> None:
        self._sum_sq = [0.0, 0.0]
        self._sum_wanted = [0.0, 0.0]
        self._count = 0
        self._rises = [0, 0]
        self._sum_dw2 = [0.0, 0.0]
        self._energy_start = list(self._indicator)
        self._windows = 0
        for rows in (self._fed, self._wanted_sq, self._step_sq):
            for row in rows:
                row[:] = [0.0, 0.0]
        self._ticks[:] = [0] * len(self._ticks)

    def step(self, t_s: float, inp: tuple[Motion, Motion]) -> tuple[FloatArray, SyncStatus]:
        setpoint, measured = inp
        if self.paused:
            return self.tracking_indicator, self.status
        # the setpoint sent lead ticks ago aimed at this instant (a ring of the last setpoints)
        self._tick = n = self._tick + 1
        history = self._wanted
        size = len(history)
        lead_h, lead_p = self.lead_periods
        wanted = history[(n - lead_h) % size][0], history[(n - lead_p) % size][1]
        slot = history[n % size]
        slot[0], slot[1] = setpoint.item(0), setpoint.item(1)
        now = measured.item(0), measured.item(1)
        if not math.isfinite(wanted[0] + wanted[1] + now[0] + now[1]):
            self._fresh = True  # a tick not watched (refused upstream): the next one restarts
            return self.tracking_indicator, self.status
        indicator, previous, previous_m = self._indicator, self._previous, self._previous_measured
        sum_sq, sum_wanted, sum_dw2 = self._sum_sq, self._sum_wanted, self._sum_dw2
        fresh = self._fresh
        for axis in range(2):
            w, m = wanted[axis], now[axis]
            w0, m0 = (w, m) if fresh else (previous[axis], previous_m[axis])
            indicator[axis] += 0.25 * ((m + m0) * (w - w0) - (w + w0) * (m - m0))
            previous[axis], previous_m[axis] = w, m
            sum_sq[axis] += (m - w) ** 2
            sum_wanted[axis] += w * w
            sum_dw2[axis] += (w - w0) ** 2
        self._fresh = False
        self.tracking_indicator[0], self.tracking_indicator[1] = indicator
        self._count += 1
        if self._count == self._window:
            self._close_window(t_s)
        return self.tracking_indicator, self.status

    def _close_window(self, t_s: float) -> None:
        n = self._count
        slot = self._windows % self._n_windows
        self._windows += 1
        self._ticks[slot] = n
        span = sum(self._ticks)
        for axis in range(2):
            rms = math.sqrt(self._sum_sq[axis] / n)
            wanted_ms = self._sum_wanted[axis] / n
            self.rms_error[axis] = rms
            bad = rms > self._floor[axis] and rms > self._ratio * math.sqrt(wanted_ms)
            self._rises[axis] = self._rises[axis] + 1 if bad else 0
            if self._rises[axis] >= self._n_windows and self.out_of_sync_at_s is None:
                self.out_of_sync_at_s = t_s
            # the energy fed over the last windows against a sine's at the lag (docstring)
            self._fed[slot][axis] = self._energy_start[axis] - self._indicator[axis]
            self._wanted_sq[slot][axis] = self._sum_wanted[axis]
            self._step_sq[slot][axis] = self._sum_dw2[axis]
            fed = sum(row[axis] for row in self._fed)
            mean_sq = sum(row[axis] for row in self._wanted_sq) / span
            rate_sq = sum(row[axis] for row in self._step_sq) / span / self.period_s**2
            scale = span * self.period_s * math.sqrt(mean_sq * rate_sq)
            self.energy_lag[axis] = fed / scale if scale > 0.0 else 0.0
            growing = (
                self._windows >= self._n_windows
                and fed > self._energy_floor[axis] * span * self.period_s
                and fed > self._energy_ratio * scale
            )
            if growing and self.energy_growth_at_s is None:
                self.energy_growth_at_s = t_s
            self._sum_sq[axis] = self._sum_wanted[axis] = self._sum_dw2[axis] = 0.0
        self._energy_start[:] = self._indicator
        self._count = 0
