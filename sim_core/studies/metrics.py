"""Quality metrics of a hybrid run, after the RTHS benchmark's evaluation criteria.

Silva, Dyke et al. (2020), "Evaluation of the real-time hybrid simulation benchmark", judge a run
by the tracking of the transfer system (commanded ``x_c`` against measured ``x_m`` platform
motion) and by the hybrid response ``y_h`` against a reference ``y_r`` (here the free-flight
aircraft):

- J1, tracking delay: the lag maximising the cross-correlation of ``x_m`` and ``x_c``
  (:func:`tracking_delay`), in seconds, positive when the measurement lags;
- J2, normalised RMS tracking error ``rms(x_m - x_c) / rms(x_c)``;
- J3, normalised peak tracking error ``max|x_m - x_c| / max|x_c|``;
- J4-J9 analogues (:func:`compare`): RMS and peak errors of heave, pitch and root bending
  moment, hybrid against free flight, both normalised by the free-flight peak ``max|y_r|``
  (docs/simulation_outputs.md). The normalised RMS is an RMS over the compared window (stated
  with it: a longer quiet tail lowers it); it is not J2's ``rms / rms``, which a reference
  that decays while the error does not (5 s against 2 s of the same gust) inflates;
- and :func:`peak_overestimate`, the clamped test's overestimate of the peak root bending moment.

The indices are fractions (multiply by 100 for the percentages of the paper). All functions take
one-dimensional numpy arrays sampled at a constant ``dt`` (s); signals of a comparison must have
the same length. Bad arguments raise :class:`~sim_core.errors.DataError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_core.errors import DataError


def _signal(x: ArrayLike, name: str, min_length: int = 1) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise DataError(f"{name}: expected a one-dimensional signal, got shape {arr.shape}")
    if arr.size < min_length:
        raise DataError(f"{name}: expected at least {min_length} samples, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{name}: expected finite samples, got NaN or infinite values")
    return arr


def _pair(actual: ArrayLike, reference: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    a = _signal(actual, "actual")
    r = _signal(reference, "reference")
    if a.shape != r.shape:
        raise DataError(f"actual has {a.size} samples, reference {r.size}: expected equal lengths")
    return a, r


def rms(x: ArrayLike) -> float:
    """Root mean square ``sqrt(sum(x_i^2) / N)``."""
    arr = _signal(x, "signal")
    return float(np.sqrt(np.mean(arr * arr)))


def rms_error(actual: ArrayLike, reference: ArrayLike) -> float:
    """RMS error ``sqrt(sum((a_i - r_i)^2) / N)``."""
    a, r = _pair(actual, reference)
    e = a - r
    return float(np.sqrt(np.mean(e * e)))


def peak_error(actual: ArrayLike, reference: ArrayLike) -> float:
    """Peak error ``max_i |a_i - r_i|``."""
    a, r = _pair(actual, reference)
    return float(np.max(np.abs(a - r)))


def normalized_rms_error(actual: ArrayLike, reference: ArrayLike) -> float:
    """Normalised RMS error ``rms(a - r) / rms(r)`` (J2 with a = measured, r = commanded)."""
    a, r = _pair(actual, reference)
    scale = rms(r)
    if scale == 0.0:
        raise DataError("reference: RMS is zero, cannot normalise the error")
    return rms_error(a, r) / scale


def normalized_peak_error(actual: ArrayLike, reference: ArrayLike) -> float:
    """Normalised peak error ``max|a - r| / max|r|`` (J3 with a = measured, r = commanded)."""
    a, r = _pair(actual, reference)
    scale = float(np.max(np.abs(r)))
    if scale == 0.0:
        raise DataError("reference: peak is zero, cannot normalise the error")
    return peak_error(a, r) / scale


def peak_overestimate(test: ArrayLike, reference: ArrayLike) -> float:
    """Relative overestimate of the peak magnitude ``max|t| / max|r| - 1`` (lengths may differ)."""
    t = _signal(test, "test")
    r = _signal(reference, "reference")
    scale = float(np.max(np.abs(r)))
    if scale == 0.0:
        raise DataError("reference: peak is zero, cannot normalise the overestimate")
    return float(np.max(np.abs(t))) / scale - 1.0


def tracking_delay(
    command: ArrayLike, measured: ArrayLike, dt: float, max_lag_s: float | None = None
) -> float:
    """J1: delay (s) of ``measured`` behind ``command`` from their cross-correlation.

    For each integer lag ``k`` (samples) the normalised cross-correlation over the overlap is

    ``rho_k = sum_n m_n c_(n-k) / sqrt(sum_n m_n^2 sum_n c_(n-k)^2)``

    (normalising by the overlapping energies removes the bias of the raw correlation towards lag
    zero that finite records have). The peak of the raw correlation ``sum_n m_n c_(n-k)`` in
    ``|k| <= max_lag_s / dt`` (default: half the record) selects which correlation peak (the one
    nearest zero lag, for periodic signals); ``k*`` is the local maximum of ``rho`` reached from it
    by climbing. The parabola through ``rho_(k*-1), rho_k*, rho_(k*+1)`` gives the
    sub-sample peak ``k* + (rho_(k*-1) - rho_(k*+1)) / (2 (rho_(k*-1) - 2 rho_k* + rho_(k*+1)))``;
    the delay is that times ``dt``. No mean is removed: pass signals about their neutral.
    """
    c, m = _pair(command, measured)
    if not (math.isfinite(dt) and dt > 0.0):
        raise DataError(f"dt = {dt!r}: expected a finite sampling period > 0 (s)")
    n = c.size
    if n < 3:
        raise DataError(f"command: expected at least 3 samples, got {n}")
    max_lag = n // 2 if max_lag_s is None else round(max_lag_s / dt)
    max_lag = max(1, min(max_lag, n - 2))
    from scipy.signal import correlate, correlation_lags  # here: a second at every CLI start

    raw = correlate(m, c, mode="full", method="auto")
    lags = correlation_lags(n, n, mode="full")
    # overlap energies: lag k >= 0 pairs m[k:] with c[:n-k]; k < 0 pairs m[:n+k] with c[-k:]
    cm = np.concatenate(([0.0], np.cumsum(m * m)))
    cc = np.concatenate(([0.0], np.cumsum(c * c)))
    pos = np.clip(lags, 0, None)
    neg = np.clip(-lags, 0, None)
    energy_m = cm[n - neg] - cm[pos]
    energy_c = cc[n - pos] - cc[neg]
    denom = np.sqrt(energy_m * energy_c)
    window = np.abs(lags) <= max_lag
    rho = np.full(raw.shape, -np.inf)
    valid = window & (denom > 0.0)
    rho[valid] = raw[valid] / denom[valid]
    if not np.any(valid):
        raise DataError("command and measured: zero energy, cannot correlate")
    # the raw correlation picks the peak nearest zero lag (rho of a periodic signal is ~1 at every
    # period); then climb rho to its local maximum, which the raw correlation's bias misplaces
    i = int(np.argmax(np.where(valid, raw, -np.inf)))
    while i + 1 < rho.size and rho[i + 1] > rho[i]:
        i += 1
    while i > 0 and rho[i - 1] > rho[i]:
        i -= 1
    shift = 0.0
    if 0 < i < rho.size - 1 and np.isfinite(rho[i - 1]) and np.isfinite(rho[i + 1]):
        curvature = rho[i - 1] - 2.0 * rho[i] + rho[i + 1]
        if curvature < 0.0:
            shift = 0.5 * (rho[i - 1] - rho[i + 1]) / curvature
    return float((lags[i] + shift) * dt)


@dataclass(frozen=True)
class TrackingIndices:
    """Transfer-system tracking quality (J1 in s, J2 and J3 as fractions)."""

    delay_s: float
    normalized_rms_error: float
    normalized_peak_error: float


def tracking_indices(
    command: ArrayLike, measured: ArrayLike, dt: float, max_lag_s: float | None = None
) -> TrackingIndices:
    """J1, J2 and J3 of commanded against measured platform motion."""
    return TrackingIndices(
        delay_s=tracking_delay(command, measured, dt, max_lag_s),
        normalized_rms_error=normalized_rms_error(measured, command),
        normalized_peak_error=normalized_peak_error(measured, command),
    )


@dataclass(frozen=True)
class Comparison:
    """Errors of a hybrid signal against its reference (J4-J9 analogues)."""

    rms_error: float
    peak_error: float
    normalized_rms_error: float | None
    """``rms(y_h - y_r) / max|y_r|``: the RMS error as a fraction of the reference's peak."""
    normalized_peak_error: float | None
    """``max|y_h - y_r| / max|y_r|``. Both are None when the reference never moves."""


def compare(hybrid: ArrayLike, reference: ArrayLike) -> Comparison:
    """RMS and peak errors of ``hybrid`` against ``reference``, absolute and normalised by the
    reference's peak (module docstring)."""
    rms_e, peak_e = rms_error(hybrid, reference), peak_error(hybrid, reference)
    scale = float(np.max(np.abs(np.asarray(reference, dtype=float))))
    moved = scale > 0
    return Comparison(
        rms_error=rms_e,
        peak_error=peak_e,
        normalized_rms_error=rms_e / scale if moved else None,
        normalized_peak_error=peak_e / scale if moved else None,
    )


@dataclass(frozen=True)
class Envelope:
    """Peak magnitudes of a signal and of its first three finite-difference derivatives."""

    peak: float
    peak_rate: float
    peak_second_derivative: float
    peak_jerk: float


def envelope(signal: ArrayLike, dt: float) -> Envelope:
    """Peaks ``max|x|``, ``max|D x|``, ``max|D^2 x|``, ``max|D^3 x|`` by forward differences.

    ``D x_i = (x_(i+1) - x_i) / dt``, applied repeatedly (``numpy.diff(x, n) / dt^n``); a
    derivative that the record is too short for is reported as 0. For a position signal the
    entries are position, velocity, acceleration and jerk peaks.
    """
    x = _signal(signal, "signal")
    if not (math.isfinite(dt) and dt > 0.0):
        raise DataError(f"dt = {dt!r}: expected a finite sampling period > 0 (s)")
    peaks = []
    for order in range(4):
        d = np.diff(x, n=order) / dt**order if order else x
        peaks.append(float(np.max(np.abs(d))) if d.size else 0.0)
    return Envelope(*peaks)
