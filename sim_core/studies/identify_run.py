"""Platform identification from a run's own record: commanded against measured motion of a
feedback or feedforward run (a gust response: broadband but coloured, short, not periodic).

The :class:`~sim_core.studies.identify.Record` is the run's: ``command[k]`` the setpoint sent at
``t_k`` (``/platform/setpoint``, due at ``t_(k+1)``), ``measured[k]`` the state measured at
``t_k`` (``/platform/measured``), from a bag (:func:`msgs_py.bag.arrays.platform_record`) or from
an offline run (:func:`record_from_run`). Per axis, the model of
:class:`~sim_core.loop.assumed_platform.AssumedAxis`::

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
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from sim_core.errors import RecordError
from sim_core.loop.assumed_platform import AssumedAxis, AssumedPlatform
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.tick import AXES
from sim_core.studies.identify import NO_SERVO_FACTOR, AxisFit, Record, check_grid

FloatArray = NDArray[np.float64]

DELAY_SD_PERIODS = 1.0 / 6.0
"""Largest standard error of the delay, in loop periods (3 sigma: half a period)."""
SERVO_SD = 0.10 / 3.0
"""Largest relative standard error of the natural frequency and the damping (3 sigma: 10 %)."""
BAND_SNR = 10.0
"""A frequency is in the command's band where ``|C(f)|`` is this far above the noise's DFT."""
MIN_BAND_HZ = 10.0
"""The command must stand out of the noise up to at least this frequency (default): a servo
beyond ``NO_SERVO_FACTOR`` times the band's top is not seen (its lag is taken as delay), so a
narrow record could call a 12 Hz servo a pure delay."""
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
    check_grid(
        record.stamps_ns,
        record.period_s,
        "stamps",
        ": a step without both a setpoint and a measured state",
    )
    if record.saturated_ticks:
        raise RecordError(f"the platform saturated in {record.saturated_ticks} ticks")
    for axis, lim in enumerate(limits):
        state = record.measured[:, :, axis]
        margin = 1e-3 * (lim.stroke_max - lim.stroke_min)
        checks = (
            (
                "reached its end stop",
                (state[:, 0] >= lim.stroke_max - margin) | (state[:, 0] <= lim.stroke_min + margin),
            ),
            ("reached its velocity limit", np.abs(state[:, 1]) >= 0.999 * lim.max_velocity),
            ("reached its acceleration limit", np.abs(state[:, 2]) >= 0.999 * lim.max_acceleration),
        )
        for what, hit in checks:
            if hit.any():
                raise RecordError(
                    f"{AXES[axis]} {what} at tick {int(np.argmax(hit))}: the record is not of "
                    "the linear platform the model describes"
                )


def _response(params: FloatArray, f_hz: FloatArray) -> NDArray[np.complex128]:
    """``g exp(-s tau) / (1 + a_1 s + a_2 s^2)`` of ``params = (tau, g, a_1, a_2)``: the model
    with ``a_1 = 2 zeta / omega_n`` and ``a_2 = 1 / omega_n^2``, smooth through ``a_1 = a_2 = 0``
    (no servo lag), so the covariance of the delay is defined with a servo or without."""
    tau, gain, a1, a2 = params
    s = 2j * np.pi * f_hz
    return np.asarray(gain * np.exp(-s * tau) / (1.0 + a1 * s + a2 * s * s), dtype=np.complex128)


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
    """``(tau, g, a_1, a_2)`` (:func:`_response`)."""
    cost: float
    """Sum of squared residuals."""
    covariance: FloatArray
    """Of the free parameters, ``sigma^2 (J^T J)^-1`` (infinite where ``J^T J`` is singular)."""
    residual: FloatArray


class _Problem:
    """The output-error problem of one axis: ``u`` commanded, ``y`` measured, from rest."""

    def __init__(self, u: FloatArray, y: FloatArray, period_s: float) -> None:
        self.u, self.y, self.period_s = u, y, period_s
        self.n = u.size
        self.f_hz: FloatArray = np.asarray(np.fft.rfftfreq(2 * self.n, period_s), np.float64)
        self.spectrum: NDArray[np.complex128] = np.asarray(
            np.fft.rfft(u, 2 * self.n), np.complex128
        )

    def fit(
        self,
        starts: list[list[float]],
        *,
        tau: float | None = None,
        servo: bool = True,
        a2_min: float = 0.0,
    ) -> _Solution:
        """The least-squares fit from each start, the best kept; ``tau`` fixes the delay,
        ``servo=False`` fixes ``a_1 = a_2 = 0``, ``a2_min`` bounds the servo's ``f_n`` from
        above."""
        free = np.array([tau is None, True, servo, servo])
        lower = np.array([0.0, 1e-3, 0.0, a2_min])[free]
        upper = np.array([1.0, 100.0, 1.0, 1.0])[free]
        scale = np.array([self.period_s, 1e-2, self.period_s, (10 * self.period_s) ** 2])[free]
        full = np.zeros(4)
        if tau is not None:
            full[0] = tau

        def residual(x: FloatArray) -> FloatArray:
            full[free] = x
            return (
                np.fft.irfft(self.spectrum * _response(full, self.f_hz), 2 * self.n)[: self.n]
                - self.y
            )

        best = None
        for start in starts:
            x0 = np.clip(np.asarray(start)[free], lower, np.nextafter(upper, 0))
            x0 = np.maximum(x0, lower)
            solution = least_squares(residual, x0, bounds=(lower, upper), x_scale=scale)
            if best is None or solution.cost < best.cost:
                best = solution
        assert best is not None
        params = np.zeros(4)
        params[0] = tau if tau is not None else 0.0
        params[free] = best.x
        return _Solution(params, 2.0 * best.cost, self._covariance(best), best.fun)

    def _covariance(self, solution: Any) -> FloatArray:
        size = solution.x.size
        sigma2 = 2.0 * solution.cost / max(self.n - 4, 1)
        jtj = solution.jac.T @ solution.jac
        if not np.isfinite(jtj).all() or np.linalg.cond(jtj) > 1e14:
            return np.full((size, size), np.inf)
        return np.asarray(sigma2 * np.linalg.inv(jtj), dtype=np.float64)


def _starts(tau_eq: float) -> list[list[float]]:
    """Starts sharing the equivalent delay between the delay and the servo's lag ``a_1``."""
    starts = []
    for share in (1.0, 0.75, 0.5, 0.25):
        a1 = (1 - share) * tau_eq
        starts.append([share * tau_eq, 1.0, a1, (a1 / 1.4) ** 2])
    return starts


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
    axis: int,
    command: FloatArray,
    measured: FloatArray,
    period_s: float,
    *,
    min_band_hz: float = MIN_BAND_HZ,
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
    problem = _Problem(u, y, period_s)
    starts = _starts(_equivalent_delay(u, y, period_s))
    solution = problem.fit(starts)
    noise_std = math.sqrt(solution.cost / max(u.size - 4, 1))
    band = _band(u, noise_std, period_s)
    if band[1] == 0.0:
        raise RecordError(
            f"{name}: the command (peak-to-peak {np.ptp(u):.3g}) does not stand out of the "
            f"measurement noise ({noise_std:.3g}) at any frequency"
        )
    if band[1] < min_band_hz:
        raise RecordError(
            f"{name}: the command has energy only up to {band[1]:.3g} Hz (expected up to at "
            f"least {min_band_hz:g} Hz): too little to tell the delay from the lag of a servo "
            f"above {NO_SERVO_FACTOR * band[1]:.3g} Hz"
        )
    a2_min = (1.0 / (2 * math.pi * NO_SERVO_FACTOR * band[1])) ** 2
    tau, gain, a1, a2 = (float(v) for v in solution.params)
    if a2 < a2_min or a1 <= 0.0:  # no servo the record can see: refit without one
        solution = problem.fit(starts, servo=False)
        model = AssumedAxis(delay_s=float(solution.params[0]), gain=float(solution.params[1]))
    else:
        f_n = 1.0 / (2 * math.pi * math.sqrt(a2))
        model = AssumedAxis(tau, f_n, min(a1 * math.pi * f_n, 10.0), gain)
    errors = _standard_errors(solution)
    where = f"its command has energy from {band[0]:.2g} to {band[1]:.3g} Hz"
    _check_delay(
        name, problem, solution, starts=starts, a2_min=a2_min, noise_std=noise_std, where=where
    )
    _check_servo(name, model, errors, where)
    return _axis_fit(
        name,
        model,
        u=u,
        y=y,
        solution=solution,
        errors=errors,
        band=band,
        noise_std=noise_std,
        period_s=period_s,
    )


def _standard_errors(solution: _Solution) -> dict[str, float]:
    """One standard error of each reported parameter: from the covariance, the servo's by the
    delta method (``f_n ~ a_2^(-1/2)``, ``zeta ~ a_1 a_2^(-1/2)``)."""
    cov = solution.covariance
    errors = {"delay_s": math.sqrt(max(cov[0, 0], 0.0)), "gain": math.sqrt(max(cov[1, 1], 0.0))}
    _, _, a1, a2 = solution.params
    if cov.shape[0] == 4:
        block = cov[2:, 2:]
        grad_zeta = np.array([1.0 / a1, -0.5 / a2])
        errors["natural_frequency_hz"] = (
            0.5 * math.sqrt(max(block[1, 1], 0.0)) / a2 / (2 * math.pi * math.sqrt(a2))
        )
        zeta = a1 / (2 * math.sqrt(a2))
        errors["damping_ratio"] = zeta * math.sqrt(max(float(grad_zeta @ block @ grad_zeta), 0.0))
    return errors


def _check_delay(
    name: str,
    problem: _Problem,
    solution: _Solution,
    *,
    starts: list[list[float]],
    a2_min: float,
    noise_std: float,
    where: str,
) -> None:
    """Refuse a record that does not pin the delay: the delay moved by ``3 DELAY_SD_PERIODS``
    loop periods either way, the rest refitted (with a servo the record can see, or none), must
    cost at least ``9 sigma^2`` more (a likelihood ratio: the delay's 3-sigma interval within
    half a period). The standard error the linearisation gives is blind where a small servo lag
    and the delay are the same to first order; this is not."""
    step = 3 * DELAY_SD_PERIODS * problem.period_s
    tau = float(solution.params[0])
    for moved in (tau - step, tau + step):
        if moved < 0:
            continue
        cost = min(
            problem.fit(starts, tau=moved, servo=False).cost,
            problem.fit(starts, tau=moved, a2_min=a2_min).cost,
        )
        rise = (cost - solution.cost) / noise_std**2
        if rise < 9.0:
            raise RecordError(
                f"{name}: a delay of {1e3 * moved:.2f} ms instead of {1e3 * tau:.2f} ms explains "
                f"the record as well (within {math.sqrt(max(rise, 0.0)):.1f} standard errors; "
                f"expected the record to pin the delay to half a loop period): too little "
                f"command energy to tell the delay from the servo's lag ({where})"
            )


def _check_servo(name: str, model: AssumedAxis, errors: Mapping[str, float], where: str) -> None:
    """Refuse a servo whose natural frequency or damping the record does not pin down."""
    if model.natural_frequency_hz is None:
        return
    for key, value, label in (
        ("natural_frequency_hz", model.natural_frequency_hz, "natural frequency"),
        ("damping_ratio", model.damping_ratio, "damping"),
    ):
        relative = errors[key] / value
        if not relative <= SERVO_SD:
            raise RecordError(
                f"{name}: the record gives the servo's {label} only to +-{100 * relative:.1f} % "
                f"(one standard error; expected <= {100 * SERVO_SD:.1f} %): too little command "
                f"energy near the servo's bandwidth ({model.natural_frequency_hz:.3g} Hz; {where})"
            )


def _axis_fit(
    name: str,
    model: AssumedAxis,
    *,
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
    f_hz = np.asarray(f_all[bins], dtype=np.float64)
    measured = np.asarray(m[bins] / c[bins], dtype=np.complex128)
    noise = noise_std * gain / np.abs(c[bins])
    fitted = model.frequency_response(f_hz)
    residual = solution.residual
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
    min_band_hz: float = MIN_BAND_HZ,
) -> tuple[AssumedPlatform, tuple[RunAxisFit, RunAxisFit]]:
    """The platform model identified from a run's record and the per-axis fits;
    :class:`RecordError` when the record is refused (module docstring)."""
    check_run_record(record, limits)
    fits = tuple(
        fit_run_axis(
            axis,
            record.command[:, 0, axis],
            record.measured[1:, 0, axis],
            record.period_s,
            min_band_hz=min_band_hz,
        )
        for axis in range(2)
    )
    heave, pitch = fits
    return AssumedPlatform(heave=heave.model, pitch=pitch.model, source=source), (heave, pitch)
