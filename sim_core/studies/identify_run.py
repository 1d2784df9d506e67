"""Platform identification from a run's own record: commanded against measured motion of a
feedback or feedforward run (a gust response: broadband but coloured, short, not periodic).

The :class:`~sim_core.studies.identify.Record` is the run's: ``command[k]`` the setpoint sent at
``t_k`` (``/platform/setpoint``, due at ``t_(k+1)``), ``measured[k]`` the state measured at
``t_k`` (``/platform/measured``), from a bag (:func:`msgs_py.bag_arrays.platform_record`) or from
an offline run (:func:`record_from_run`). Per axis, the model of
:class:`~sim_core.loop.platform_model.AssumedAxis`::

    G(f) = g omega_n^2 / (omega_n^2 - omega^2 + 2 j zeta omega_n omega) exp(-j omega tau)

is fitted by **output error**: the commanded position (from rest: its first value subtracted
from command and measurement) is run through ``G`` and the result compared with the measured
position, sample by sample, the residual minimised over ``(tau, g, f_n, zeta)`` with
``scipy.optimize.least_squares`` from a few starts around the equivalent delay of the
cross-correlation. ``G`` is applied in the frequency domain on the record zero-padded to twice
its length, which is the linear (causal, from rest) convolution, so a record that does not end
at rest (the heave of a gust response drifts) is fitted exactly as it is. For white measurement
noise this is the maximum-likelihood fit, and the same as a fit of the measured frequency
response ``M / C`` weighted by the command's spectrum ``|C|`` (Parseval): the weighting by the
command's energy the signal-to-noise ratio asks for. ``benchmarks/identify_from_run.py``
compares it with a plain fit of the measured frequency response over the command's band
(docs/platform_identify.md).

The residual's variance is the noise ``sigma^2``, and ``sigma^2 (J^T J)^-1`` (``J`` the
residual's Jacobian at the solution) the covariance of the parameters: what the record can tell.
A record is refused (:class:`~sim_core.errors.RecordError`, naming the axis and why) whose
command does not move an axis, or whose command has too little energy where it must (near the
servo's bandwidth, or at all) to give the delay within :data:`DELAY_SD_PERIODS` loop periods
(one standard error; three are half a period, what the loop's whole-period delay rounding needs)
and the natural frequency and damping within :data:`SERVO_SD` (relative; three are 10 %). A
servo the record cannot tell from a pure delay (the fit without servo as good within the noise,
or ``f_n`` beyond ``NO_SERVO_FACTOR`` times the top of the command's band) is reported without
servo lag, as the multisine path does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from sim_core.errors import RecordError
from sim_core.loop.platform import AxisLimits
from sim_core.loop.platform_model import AssumedAxis, AssumedPlatform
from sim_core.loop.tick import AXES
from sim_core.studies.identify import NO_SERVO_FACTOR, AxisFit, Record, _model

FloatArray = NDArray[np.float64]

DELAY_SD_PERIODS = 1.0 / 6.0
"""Largest standard error of the delay, in loop periods (3 sigma: half a period)."""
SERVO_SD = 0.10 / 3.0
"""Largest relative standard error of the natural frequency and the damping (3 sigma: 10 %)."""
BAND_SNR = 10.0
"""A frequency is in the command's band where ``|C(f)|`` is this far above the noise's DFT."""
NO_SERVO_F = 10.0
"""The fit without servo is kept when its cost exceeds the servo fit's by less than this many
noise variances (an F-test for the two servo parameters, 99 %)."""
MIN_TICKS = 200
"""A record must hold at least this many commanded ticks."""


@dataclass(frozen=True)
class RunAxisFit(AxisFit):
    """An axis identified from a run: the fit, the command's band and the standard errors."""

    band_hz: tuple[float, float]
    """Lowest and highest frequency (above 0) at which the command stands out of the noise."""
    standard_errors: Mapping[str, float]
    """One standard error of ``delay_s``, ``gain`` and, with a servo, ``natural_frequency_hz`` and
    ``damping_ratio`` (their units)."""
    noise_std: float
    """The residual's standard deviation: the measurement noise (axis unit)."""


def record_from_run(columns: Mapping[str, FloatArray], period_s: float) -> Record:
    """The record of an offline hybrid run's columns
    (:func:`sim_core.studies.simulation.simulate_hybrid`): setpoint and measured motion."""
    names = (("heave", "m"), ("pitch", "rad"))
    units = [("", ""), ("_rate", "_s"), ("_acc", "_s2")]
    n = columns["heave_m"].shape[0]
    command = np.zeros((n, 3, 2))
    measured = np.zeros((n, 3, 2))
    for axis, (name, unit) in enumerate(names):
        for row, (suffix, per) in enumerate(units):
            command[:, row, axis] = columns[f"setpoint_{name}{suffix}_{unit}{per}"]
            measured[:, row, axis] = columns[f"{name}{suffix}_{unit}{per}"]
    stamps = np.arange(n, dtype=np.int64) * round(period_s * 1e9)
    return Record(command[:-1], measured, stamps, period_s)


def check_run_record(record: Record, limits: tuple[AxisLimits, AxisLimits]) -> None:
    """Refuse a run record that cannot be analysed (:class:`RecordError` with the reason)."""
    n = record.command.shape[0]
    if n < MIN_TICKS or record.measured.shape[0] != n + 1:
        raise RecordError(
            f"record of {n} commanded and {record.measured.shape[0]} measured ticks: expected at "
            f"least {MIN_TICKS} commanded ticks and one more measured"
        )
    for label, values in (("commanded", record.command), ("measured", record.measured)):
        bad = ~np.isfinite(values).all(axis=(1, 2))
        if bad.any():
            raise RecordError(f"non-finite {label} value at tick {int(np.argmax(bad))}")
    steps = np.diff(record.stamps_ns)
    period_ns = round(record.period_s * 1e9)
    off = np.abs(steps - period_ns) > 0.5 * period_ns
    if off.any():
        k = int(np.argmax(off))
        raise RecordError(
            f"stamps off the loop grid: {steps[k] * 1e-6:.3f} ms between ticks {k} and {k + 1}, "
            f"expected {period_ns * 1e-6:.3f} ms (missed or repeated ticks: a step without both "
            "a setpoint and a measured state)"
        )
    if record.saturated_ticks:
        raise RecordError(f"the platform saturated in {record.saturated_ticks} ticks")
    for axis, lim in enumerate(limits):
        state = record.measured[:, :, axis]
        margin = 1e-3 * (lim.stroke_max - lim.stroke_min)
        checks = (
            ("reached its end stop", (state[:, 0] >= lim.stroke_max - margin)
             | (state[:, 0] <= lim.stroke_min + margin)),
            ("reached its velocity limit", np.abs(state[:, 1]) >= 0.999 * lim.max_velocity),
            ("reached its acceleration limit",
             np.abs(state[:, 2]) >= 0.999 * lim.max_acceleration),
        )
        for what, hit in checks:
            if hit.any():
                raise RecordError(
                    f"{AXES[axis]} {what} at tick {int(np.argmax(hit))}: the record is not of "
                    "the linear platform the model describes"
                )


def _simulate(params: FloatArray, spectrum: NDArray[np.complex128], f_hz: FloatArray,
              n: int, servo: bool) -> FloatArray:
    """The model's response to the zero-padded command whose spectrum is ``spectrum``."""
    response = spectrum * _model(params, f_hz, servo)
    return np.fft.irfft(response, 2 * n)[:n]


def _equivalent_delay(u: FloatArray, y: FloatArray, period_s: float) -> float:
    """The lag of ``y`` behind ``u`` at the peak of their cross-correlation (of the rates, so a
    drift does not dominate), s."""
    du, dy = np.diff(u), np.diff(y)
    n = du.size
    size = 2 * n
    corr = np.fft.irfft(np.fft.rfft(dy, size) * np.conj(np.fft.rfft(du, size)), size)
    max_lag = min(n // 2, round(0.2 / period_s))
    lag = int(np.argmax(corr[: max_lag + 1]))
    return lag * period_s


@dataclass(frozen=True)
class _Solution:
    params: FloatArray
    cost: float
    covariance: FloatArray
    servo: bool


def _solve(u: FloatArray, y: FloatArray, period_s: float, servo: bool,
           tau_eq: float) -> _Solution:
    n = u.size
    f_hz = np.fft.rfftfreq(2 * n, period_s)
    spectrum = np.fft.rfft(u, 2 * n)

    def residual(params: FloatArray) -> FloatArray:
        return _simulate(params, spectrum, f_hz, n, servo) - y

    if servo:
        lower, upper = [0.0, 1e-3, 0.05, 0.05], [1.0, 100.0, 0.45 / period_s, 5.0]
        starts = []
        for share in (0.25, 0.5, 0.75):
            lag = max((1 - share) * tau_eq, 2 * period_s)
            starts.append([share * tau_eq, 1.0, 2 * 0.7 / (2 * math.pi * lag), 0.7])
        scale = [period_s, 1e-2, 1.0, 0.1]
    else:
        lower, upper = [0.0, 1e-3], [1.0, 100.0]
        starts = [[tau_eq, 1.0]]
        scale = [period_s, 1e-2]
    best = None
    for x0 in starts:
        x0 = np.clip(x0, lower, upper)
        solution = least_squares(residual, x0, bounds=(lower, upper), x_scale=scale)
        if best is None or solution.cost < best.cost:
            best = solution
    assert best is not None
    dof = max(n - len(best.x), 1)
    sigma2 = 2.0 * best.cost / dof
    jtj = best.jac.T @ best.jac
    covariance = sigma2 * np.linalg.pinv(jtj)
    return _Solution(best.x, 2.0 * best.cost, covariance, servo)


def _windowed(x: FloatArray) -> tuple[NDArray[np.complex128], float]:
    """The Hann-windowed DFT of ``x`` (a record that does not end where it started leaks less)
    and the factor ``sqrt(sum w^2)`` that turns a white noise's std into its DFT's."""
    window = np.hanning(x.size)
    return np.fft.rfft(x * window), float(np.sqrt(np.sum(window**2)))


def _band(u: FloatArray, noise_std: float, period_s: float) -> tuple[float, float]:
    """The command's band: frequencies above 0 where its windowed DFT exceeds :data:`BAND_SNR`
    times the noise's; ``(0, 0)`` if none."""
    c, gain = _windowed(u)
    f = np.fft.rfftfreq(u.size, period_s)
    above = np.nonzero((np.abs(c) > BAND_SNR * noise_std * gain) & (f > 0))[0]
    if above.size == 0:
        return 0.0, 0.0
    return float(f[above[0]]), float(f[above[-1]])


def fit_run_axis(
    axis: int, command: FloatArray, measured: FloatArray, period_s: float
) -> RunAxisFit:
    """Identify one axis from its commanded positions ``command[k]`` (due at ``t_(k+1)``) and
    measured ``measured[k + 1]`` (module docstring); :class:`RecordError` when the record cannot
    say what the model needs."""
    name = AXES[axis]
    u = command - command[0]
    y = measured - command[0]
    if np.ptp(u) == 0.0:
        raise RecordError(
            f"{name}: the command does not move (peak-to-peak 0): nothing to identify the axis "
            "from; a run that moves it is needed"
        )
    tau_eq = _equivalent_delay(u, y, period_s)
    servo = _solve(u, y, period_s, True, tau_eq)
    plain = _solve(u, y, period_s, False, tau_eq)
    noise2 = servo.cost / max(u.size - 4, 1)
    band = _band(u, math.sqrt(noise2), period_s)
    if band[1] == 0.0:
        raise RecordError(
            f"{name}: the command (peak-to-peak {np.ptp(u):.3g}) does not stand out of the "
            f"measurement noise ({math.sqrt(noise2):.3g}) at any frequency"
        )
    f_n = float(servo.params[2])
    no_servo = f_n > NO_SERVO_FACTOR * band[1] or (plain.cost - servo.cost) < NO_SERVO_F * noise2
    chosen = plain if no_servo else servo
    sd = np.sqrt(np.maximum(np.diag(chosen.covariance), 0.0))
    names = ("delay_s", "gain", "natural_frequency_hz", "damping_ratio")
    errors = {key: float(value) for key, value in zip(names, sd, strict=False)}
    p = chosen.params
    if no_servo:
        model = AssumedAxis(delay_s=float(p[0]), gain=float(p[1]))
    else:
        model = AssumedAxis(float(p[0]), float(p[2]), float(p[3]), float(p[1]))
    _check_information(name, model, errors, band, period_s)
    return _axis_fit(name, model, u, y, chosen, errors, band, math.sqrt(noise2), period_s)


def _check_information(
    name: str,
    model: AssumedAxis,
    errors: Mapping[str, float],
    band: tuple[float, float],
    period_s: float,
) -> None:
    """Refuse a fit whose parameters the record does not pin down (module docstring)."""
    where = f"its command has energy from {band[0]:.2g} to {band[1]:.3g} Hz"
    limit_s = DELAY_SD_PERIODS * period_s
    if errors["delay_s"] > limit_s:
        raise RecordError(
            f"{name}: the record gives the delay only to +-{1e3 * errors['delay_s']:.2f} ms "
            f"(one standard error; expected <= {1e3 * limit_s:.2f} ms): too little command "
            f"energy to tell the delay from the servo's lag ({where})"
        )
    if model.natural_frequency_hz is None:
        return
    for key, value, label in (
        ("natural_frequency_hz", model.natural_frequency_hz, "natural frequency"),
        ("damping_ratio", model.damping_ratio, "damping"),
    ):
        relative = errors[key] / value
        if relative > SERVO_SD:
            raise RecordError(
                f"{name}: the record gives the servo's {label} only to +-{100 * relative:.1f} % "
                f"(one standard error; expected <= {100 * SERVO_SD:.1f} %): too little command "
                f"energy near the servo's bandwidth ({model.natural_frequency_hz:.3g} Hz; {where})"
            )


def _axis_fit(
    name: str,
    model: AssumedAxis,
    u: FloatArray,
    y: FloatArray,
    solution: _Solution,
    errors: Mapping[str, float],
    band: tuple[float, float],
    noise_std: float,
    period_s: float,
) -> RunAxisFit:
    """The fit with the measured frequency response ``M / C`` (windowed DFTs) over the command's
    band (for the figures: the DFT bins between the band's ends, at most 400 of them)."""
    n = u.size
    f_all = np.fft.rfftfreq(n, period_s)
    (c, gain), (m, _) = _windowed(u), _windowed(y)
    bins = np.nonzero((f_all >= band[0]) & (f_all <= band[1]))[0]
    if bins.size > 400:
        bins = np.unique(np.geomspace(bins[0], bins[-1], 400).round().astype(np.int64))
    f_hz = f_all[bins]
    measured = m[bins] / c[bins]
    noise = noise_std * gain / np.abs(c[bins])
    fitted = model.frequency_response(f_hz)
    residual = _simulate(solution.params, np.fft.rfft(u, 2 * n), np.fft.rfftfreq(2 * n, period_s),
                         n, solution.servo) - y
    fit_error = float(np.sqrt(np.mean(residual**2) / np.mean((y - y.mean()) ** 2)))
    snr = float(np.median(np.abs(measured) / np.maximum(noise, 1e-300)))
    return RunAxisFit(
        name, model, f_hz, measured, noise, fitted, fit_error, snr, band, dict(errors), noise_std
    )


def identify_run(
    record: Record,
    limits: tuple[AxisLimits, AxisLimits],
    *,
    source: str = "hybrid-tunnel platform identify, from a run's record",
) -> tuple[AssumedPlatform, tuple[RunAxisFit, RunAxisFit]]:
    """The platform model identified from a run's record and the per-axis fits;
    :class:`RecordError` when the record is refused (module docstring)."""
    check_run_record(record, limits)
    fits = tuple(
        fit_run_axis(axis, record.command[:, 0, axis], record.measured[1:, 0, axis],
                     record.period_s)
        for axis in range(2)
    )
    heave, pitch = fits
    return AssumedPlatform(heave=heave.model, pitch=pitch.model, source=source), (heave, pitch)
