"""The excitation of platform identification: one periodic multisine per axis, inside a reduced
envelope, with consistent position, velocity and acceleration.

Each axis in turn (heave, then pitch; the other at rest at 0) is driven by

    x(t) = w(t) sum_i A_i sin(2 pi f_i t + phi_i)

with frequencies ``f_i`` on the grid ``m / T_p`` of the period ``T_p = 1 / f_min`` (so a whole
number of periods has no leakage), about ``n_lines`` of them spaced logarithmically from
``f_min_hz`` to ``f_max_hz``; amplitudes ``A_i`` proportional to ``1 / f_i`` (a flat velocity
spectrum) and Schroeder phases ``phi_i = -pi i (i + 1) / n`` (a low crest factor; Schroeder,
IEEE Trans. Inf. Theory 16, 1970). ``w(t)`` is a raised-cosine fade over the first and last
period. An axis's segment is: fade-in, ``n_settle_periods`` (the transients decay), then
``n_periods`` analysed periods, then the fade-out. The scale makes the peaks of position,
velocity, acceleration and jerk at most ``envelope_fraction`` of the axis's stroke and limits.

Sample ``k`` of the command is due at ``t_(k+1) = (k + 1) T`` (as a setpoint stamped ``t_k`` is),
so the derivatives are those of ``x`` at the due time, in the units of the axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim_core.config.schema import Validated, param
from sim_core.errors import ConfigError
from sim_core.loop.platform_config import AxisLimits

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ExcitationConfig(Validated):
    """The multisine of platform identification (module docstring)."""

    f_min_hz: float = param(0.5, description="lowest line, 1 / period", unit="Hz", gt=0)
    f_max_hz: float = param(40.0, description="highest line", unit="Hz", gt=0)
    n_lines: int = param(40, description="lines per axis (log-spaced)", ge=3, le=500)
    n_periods: int = param(4, description="analysed periods per axis", ge=2, le=100)
    n_settle_periods: int = param(1, description="periods before the analysed ones", ge=1)
    envelope_fraction: float = param(
        0.2, description="peaks as a fraction of stroke, velocity, acceleration, jerk", gt=0, le=1
    )

    def validate(self) -> None:
        if self.f_max_hz <= 2 * self.f_min_hz:
            raise ConfigError(
                f"f_max_hz = {self.f_max_hz!r}: expected > 2 f_min_hz = {2 * self.f_min_hz!r} Hz"
            )


@dataclass(frozen=True)
class AxisSegment:
    """Where one axis is driven in the command: ticks ``[start, stop)`` and the analysed ticks."""

    axis: int
    start: int
    analysed_start: int
    samples_per_period: int
    n_periods: int
    stop: int
    line_bins: NDArray[np.int64]
    """Excited DFT bins of one period (``f_i = bin / T_p``)."""

    @property
    def analysed_stop(self) -> int:
        return self.analysed_start + self.samples_per_period * self.n_periods


@dataclass(frozen=True)
class Excitation:
    """The whole identification command: ``command[k]`` (3, 2) due at ``(k + 1) period_s``."""

    period_s: float
    command: FloatArray
    """(n, 3, 2): rows position, velocity, acceleration; columns heave, pitch."""
    segments: tuple[AxisSegment, ...]
    config: ExcitationConfig

    @property
    def n_ticks(self) -> int:
        return int(self.command.shape[0])

    @property
    def frequencies_hz(self) -> FloatArray:
        """The excited frequencies (the same on both axes)."""
        segment = self.segments[0]
        return segment.line_bins / (segment.samples_per_period * self.period_s)


def line_bins(config: ExcitationConfig, samples_per_period: int) -> NDArray[np.int64]:
    """Distinct DFT bins of one period near log-spaced frequencies from f_min to f_max."""
    top = min(config.f_max_hz / config.f_min_hz, samples_per_period / 4)
    wanted = np.geomspace(1.0, top, config.n_lines)
    return np.unique(np.round(wanted).astype(np.int64))


def _faded_multisine(
    t: FloatArray, freqs: FloatArray, amps: FloatArray, phases: FloatArray, fade: FloatArray
) -> FloatArray:
    """Position and its first three derivatives (4, n) of ``w(t) sum A sin(w t + phi)``; ``fade``
    holds ``w`` and its first three derivatives (4, n)."""
    w = 2 * np.pi * freqs[:, None]
    arg = w * t[None, :] + phases[:, None]
    sin, cos = np.sin(arg), np.cos(arg)
    s = np.stack(
        [
            (amps[:, None] * sin).sum(0),
            (amps[:, None] * w * cos).sum(0),
            -(amps[:, None] * w**2 * sin).sum(0),
            -(amps[:, None] * w**3 * cos).sum(0),
        ]
    )
    # Leibniz: (w s)^(n) = sum_j C(n, j) w^(j) s^(n - j)
    out = np.zeros_like(s)
    for n in range(4):
        for j in range(n + 1):
            out[n] += math.comb(n, j) * fade[j] * s[n - j]
    return out


def _fade(t: FloatArray, fade_s: float, total_s: float) -> FloatArray:
    """Raised-cosine fade in over ``[0, fade_s]`` and out over the last ``fade_s``: value and three
    derivatives (4, n)."""
    out = np.zeros((4, t.size))
    out[0] = 1.0
    a = np.pi / fade_s
    for edge, where in ((t, t < fade_s), (total_s - t, t > total_s - fade_s)):
        sign = 1.0 if edge is t else -1.0
        u = a * edge[where]
        out[0, where] = 0.5 * (1 - np.cos(u))
        out[1, where] = sign * 0.5 * a * np.sin(u)
        out[2, where] = 0.5 * a**2 * np.cos(u)
        out[3, where] = -sign * 0.5 * a**3 * np.sin(u)
    return out


def _peak_scale(motion: FloatArray, limits: AxisLimits, fraction: float) -> float:
    """The largest factor keeping the peaks of (4, n) position..jerk inside ``fraction`` of the
    envelope."""
    bounds = (
        min(-limits.stroke_min, limits.stroke_max),
        limits.max_velocity,
        limits.max_acceleration,
        limits.max_jerk,
    )
    return min(
        fraction * bound / float(np.max(np.abs(row)))
        for bound, row in zip(bounds, motion, strict=True)
    )


def design_excitation(
    config: ExcitationConfig, limits: tuple[AxisLimits, AxisLimits], period_s: float
) -> Excitation:
    """The command that identifies both axes in turn (module docstring)."""
    samples_per_period = round(1.0 / (config.f_min_hz * period_s))
    if abs(samples_per_period * period_s * config.f_min_hz - 1.0) > 1e-9:
        raise ConfigError(
            f"f_min_hz = {config.f_min_hz!r}: expected 1 / (a whole number of loop periods of "
            f"{period_s!r} s)"
        )
    bins = line_bins(config, samples_per_period)
    period_len_s = samples_per_period * period_s
    freqs = bins / period_len_s
    n = bins.size
    phases = -np.pi * np.arange(n) * (np.arange(n) + 1) / n
    amps = freqs[0] / freqs
    n_segment_periods = 1 + config.n_settle_periods + config.n_periods + 1
    n_segment = n_segment_periods * samples_per_period
    t = (np.arange(n_segment, dtype=np.float64) + 1.0) * period_s  # due times
    total_s = (n_segment + 1) * period_s  # at rest again one period after the last sample
    fade = _fade(t, period_len_s, total_s)
    shape = _faded_multisine(t, freqs, amps, phases, fade)
    command = np.zeros((2 * n_segment + 1, 3, 2))  # one tick at rest at the end
    segments = []
    for axis, axis_limits in enumerate(limits):
        scale = _peak_scale(shape, axis_limits, config.envelope_fraction)
        start = axis * n_segment
        command[start : start + n_segment, :, axis] = scale * shape[:3].T
        segments.append(
            AxisSegment(
                axis=axis,
                start=start,
                analysed_start=start + (1 + config.n_settle_periods) * samples_per_period,
                samples_per_period=samples_per_period,
                n_periods=config.n_periods,
                stop=start + n_segment,
                line_bins=bins,
            )
        )
    return Excitation(period_s, command, tuple(segments), config)
