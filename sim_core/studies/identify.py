"""Platform identification: delay, bandwidth, damping and gain per axis from a multisine record.

A :class:`Record` holds what was commanded (``command[k]``, the setpoint stamped ``t_k``, due at
``t_(k+1)``) and what was measured (``measured[k]`` at ``t_k``, ``k = 0..n``), from the simulated
:class:`~sim_core.loop.simulated_platform.Platform` (:func:`record_offline`) or over ROS from the
platform node or a real driver. For each axis, over the analysed periods of its segment
(:mod:`sim_core.studies.multisine`), the DFT of one period of the commanded position ``C`` and of
the measured one ``M`` (shifted one tick: the sample due at ``t_(k+1)`` against the one measured
there) give the measured frequency response ``H_p(f_i) = M_p / C`` of every period ``p`` at the
excited lines; their mean is ``H`` and their scatter its noise ``sigma``. The model of
:class:`~sim_core.loop.assumed_platform.AssumedAxis`::

    G(f) = g omega_n^2 / (omega_n^2 - omega^2 + 2 j zeta omega_n omega) exp(-j omega tau)

is fitted by weighted complex least squares (``scipy.optimize.least_squares``; ``|G|`` does not
depend on ``tau``, so ``g, f_n, zeta`` come from the magnitude first, ``tau`` from the phase left,
then all four together). A response the excitation cannot tell from a pure delay (the servo's
``f_n`` fitted beyond ``NO_SERVO_FACTOR`` times the highest line) is reported without servo lag
(``natural_frequency_hz: null``).

A record that cannot give a trustworthy model is refused with :class:`RecordError` and the reason:
too short, non-finite, stamps off the loop grid, saturated, no response above the noise, or a
model that does not fit (relative residual above ``max_fit_error``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from sim_core.errors import RecordError
from sim_core.loop.assumed_platform import AssumedAxis, AssumedPlatform
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.simulated_platform import Platform, PlatformStatus
from sim_core.loop.tick import AXES
from sim_core.studies.multisine import AxisSegment, Excitation

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

NO_SERVO_FACTOR = 2.5
"""A servo fitted above this times the highest line is reported as no servo lag."""
MIN_SNR = 10.0
"""The response at the excited lines must stand this far above its noise (median)."""


@dataclass(frozen=True)
class Record:
    """Commanded and measured motion of an identification run (module docstring)."""

    command: FloatArray
    """(n, 3, 2): the setpoint of tick ``k``, due at ``t_(k+1)``."""
    measured: FloatArray
    """(n + 1, 3, 2): the measured state at ``t_k``."""
    stamps_ns: NDArray[np.int64]
    """(n + 1,): stamps of ``measured``."""
    period_s: float
    saturated_ticks: int = 0
    """Ticks the platform reported saturated (offline; over ROS from the measured envelope)."""


@dataclass(frozen=True)
class AxisFit:
    """The identified axis, its measured and fitted responses and the fit's quality."""

    axis: str
    model: AssumedAxis
    frequencies_hz: FloatArray
    measured: ComplexArray
    noise: FloatArray
    fitted: ComplexArray
    fit_error: float
    """``rms|G - H| / rms|H|`` over the lines."""
    snr: float
    """Median ``|H| / sigma`` over the lines."""


def record_offline(platform: Platform, excitation: Excitation) -> Record:
    """Drive the simulated platform with the excitation from rest at 0 (the platform is reset)."""
    platform.reset()
    n = excitation.n_ticks
    measured = np.zeros((n + 1, 3, 2))
    saturated = 0
    for k in range(n):
        state, status = platform.step(k * excitation.period_s, excitation.command[k])
        measured[k + 1] = state
        saturated += status == PlatformStatus.SATURATED
    period_ns = round(excitation.period_s * 1e9)
    stamps = np.arange(n + 1, dtype=np.int64) * period_ns
    return Record(excitation.command.copy(), measured, stamps, excitation.period_s, saturated)


def check_grid(stamps_ns: NDArray[np.int64], period_s: float, what: str, why: str) -> None:
    """Refuse stamps that leave the loop grid (a step more than half a period off): ``what``
    names them, ``why`` (may be empty) says what a missed or repeated tick means there."""
    steps = np.diff(stamps_ns)
    period_ns = round(period_s * 1e9)
    off = np.abs(steps - period_ns) > 0.5 * period_ns
    if off.any():
        k = int(np.argmax(off))
        raise RecordError(
            f"{what} off the loop grid: {steps[k] * 1e-6:.3f} ms between ticks {k} and {k + 1}, "
            f"expected {period_ns * 1e-6:.3f} ms (missed or repeated ticks{why})"
        )


def check_record(
    record: Record, excitation: Excitation, limits: tuple[AxisLimits, AxisLimits]
) -> None:
    """Refuse a record that cannot be analysed (:class:`RecordError` with the reason)."""
    need = excitation.segments[-1].analysed_stop + 1
    have = record.measured.shape[0]
    if have < need:
        raise RecordError(
            f"record of {have} ticks ({have * record.period_s:.2f} s): expected at least {need} "
            f"({need * record.period_s:.2f} s) to cover the analysed periods; it stopped early"
        )
    missing = record.stamps_ns[:need] < 0
    if missing.any():
        raise RecordError(
            f"{int(missing.sum())} of {need} measured states not received (the first at tick "
            f"{int(np.argmax(missing))}): lost in transport, or the platform's loop missed "
            "ticks (a loaded machine); realtime identification needs the loop rate kept"
        )
    bad = ~np.isfinite(record.measured[:need]).all(axis=(1, 2))
    if bad.any():
        raise RecordError(f"non-finite measured value at tick {int(np.argmax(bad))}")
    check_grid(record.stamps_ns[:need], record.period_s, "measured stamps", "")
    if record.saturated_ticks:
        raise RecordError(
            f"the platform saturated in {record.saturated_ticks} ticks: lower the excitation "
            "(--envelope) or raise the limits"
        )
    for axis, axis_limits in enumerate(limits):
        position = record.measured[:need, 0, axis]
        margin = 1e-3 * (axis_limits.stroke_max - axis_limits.stroke_min)
        hit = (position >= axis_limits.stroke_max - margin) | (
            position <= axis_limits.stroke_min + margin
        )
        if hit.any():
            raise RecordError(
                f"{AXES[axis]} reached its end stop at tick {int(np.argmax(hit))}: lower the "
                "excitation (--envelope)"
            )


def measured_response(
    record: Record, segment: AxisSegment
) -> tuple[ComplexArray, FloatArray, ComplexArray]:
    """``H`` at the lines, its standard error ``sigma`` and the commanded line amplitudes ``C``."""
    n, p = segment.samples_per_period, segment.n_periods
    a = segment.analysed_start
    commanded = record.command[a : a + n * p, 0, segment.axis].reshape(p, n)
    measured = record.measured[a + 1 : a + 1 + n * p, 0, segment.axis].reshape(p, n)
    c = np.fft.rfft(commanded, axis=1)[:, segment.line_bins]
    m = np.fft.rfft(measured, axis=1)[:, segment.line_bins]
    per_period = m / c
    mean = per_period.mean(axis=0)
    variance = np.sum(np.abs(per_period - mean) ** 2, axis=0) / (p - 1)
    sigma = np.sqrt(variance / p)
    return mean, sigma, c.mean(axis=0)


def _model(params: FloatArray, f_hz: FloatArray, servo: bool) -> ComplexArray:
    tau, gain = params[0], params[1]
    s = 2j * np.pi * f_hz
    response = gain * np.exp(-s * tau)
    if servo:
        wn = 2 * np.pi * params[2]
        response = response * wn**2 / (s**2 + 2 * params[3] * wn * s + wn**2)
    return np.asarray(response, dtype=np.complex128)


def _fit(
    f_hz: FloatArray, h: ComplexArray, weight: FloatArray, servo: bool
) -> tuple[FloatArray, float]:
    """Weighted complex least squares of the model; parameters ``(tau, g[, f_n, zeta])`` and the
    weighted cost."""
    f_top = float(f_hz[-1])

    def residual(params: FloatArray) -> FloatArray:
        e = (_model(params, f_hz, servo) - h) * weight
        return np.concatenate([e.real, e.imag])

    def magnitude_residual(params: FloatArray) -> FloatArray:
        full = np.array([0.0, *params])
        return (np.abs(_model(full, f_hz, True)) - np.abs(h)) * weight

    gain0 = float(np.abs(h[0]))
    if servo:
        lower, upper = [1e-3, 0.05 * f_hz[0], 0.05], [100.0, 20 * f_top, 5.0]
        starts = [
            least_squares(magnitude_residual, [gain0, f0, 0.7], bounds=(lower, upper)).x
            for f0 in (0.3 * f_top, f_top, 3 * f_top)
        ]
        gain_fn_zeta = min(starts, key=lambda x: float(np.sum(magnitude_residual(x) ** 2)))
        servo_phase = np.angle(_model(np.array([0.0, *gain_fn_zeta]), f_hz, True))
    else:
        gain_fn_zeta = np.array([gain0])
        servo_phase = np.zeros_like(f_hz)
    lag = np.unwrap(np.angle(h) - servo_phase)
    tau0 = max(0.0, float(-np.polyfit(2 * np.pi * f_hz, lag, 1)[0]))
    x0 = np.array([tau0, *gain_fn_zeta])
    lower_all = [0.0, 1e-3] + ([0.05 * f_hz[0], 0.05] if servo else [])
    upper_all = [1.0, 100.0] + ([20 * f_top, 5.0] if servo else [])
    x0 = np.clip(x0, lower_all, upper_all)
    solution = least_squares(residual, x0, bounds=(lower_all, upper_all), x_scale="jac")
    return solution.x, float(np.sum(solution.fun**2))


def fit_axis(axis: str, f_hz: FloatArray, h: ComplexArray, sigma: FloatArray) -> AxisFit:
    """The delay + second-order model fitted to one axis's measured response (module doc)."""
    weight = 1.0 / np.maximum(sigma, 1e-6 * np.abs(h))
    params, _ = _fit(f_hz, h, weight, servo=True)
    servo = params[2] <= NO_SERVO_FACTOR * f_hz[-1]
    if servo:
        model = AssumedAxis(float(params[0]), float(params[2]), float(params[3]), float(params[1]))
    else:
        params, _ = _fit(f_hz, h, weight, servo=False)
        model = AssumedAxis(delay_s=float(params[0]), gain=float(params[1]))
    fitted = model.frequency_response(f_hz)
    error = float(np.sqrt(np.mean(np.abs(fitted - h) ** 2) / np.mean(np.abs(h) ** 2)))
    snr = float(np.median(np.abs(h) / np.maximum(sigma, 1e-300)))
    return AxisFit(axis, model, f_hz, h, sigma, fitted, error, snr)


def identify(
    record: Record,
    excitation: Excitation,
    limits: tuple[AxisLimits, AxisLimits],
    *,
    source: str = "hybrid-tunnel platform identify",
) -> tuple[AssumedPlatform, tuple[AxisFit, AxisFit]]:
    """The identified platform model and the per-axis fits; :class:`RecordError` when the record
    is refused (module docstring)."""
    check_record(record, excitation, limits)
    fits = []
    for segment in excitation.segments:
        name = AXES[segment.axis]
        h, sigma, _ = measured_response(record, segment)
        snr = float(np.median(np.abs(h) / np.maximum(sigma, 1e-300)))
        if snr < MIN_SNR:
            raise RecordError(
                f"{name}: no response above the noise (median |H| / sigma = {snr:.1f}, expected "
                f">= {MIN_SNR:g}): is the platform enabled and following its setpoint?"
            )
        fits.append(fit_axis(name, excitation.frequencies_hz, h, sigma))
    heave, pitch = fits
    model = AssumedPlatform(heave=heave.model, pitch=pitch.model, source=source)
    return model, (heave, pitch)


def check_fits(fits: tuple[AxisFit, AxisFit], max_fit_error: float = 0.05) -> None:
    """Refuse fits whose model does not describe the measurement (:class:`RecordError`)."""
    for fit in fits:
        if fit.fit_error > max_fit_error:
            raise RecordError(
                f"{fit.axis}: the delay + second-order model does not fit the measured response "
                f"(residual {100 * fit.fit_error:.1f} % > {100 * max_fit_error:g} %): a "
                "nonlinear or higher-order rig, or a disturbed record; see the Bode plot"
            )
