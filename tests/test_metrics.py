"""Tests of the hybrid-run quality metrics (sim_core.studies.metrics).

Reference values are computed by hand (small arrays) or analytically: a sine delayed by ``d`` has
``rms(sin(w (t - d)) - sin(w t)) / rms(sin(w t)) = 2 |sin(w d / 2)|`` over whole periods, and the
same normalised peak error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.errors import DataError
from sim_core.studies.metrics import (
    compare,
    envelope,
    normalized_peak_error,
    normalized_rms_error,
    peak_error,
    peak_overestimate,
    rms,
    rms_error,
    tracking_delay,
    tracking_indices,
)

DT = 0.001


@pytest.mark.parametrize("f_hz", [0.5, 2.0, 10.0])
@pytest.mark.parametrize("delay_samples", [0.0, 2.7, 12.3456, -4.1, 0.5])
def test_j1_recovers_known_delay_of_a_sine_within_a_fraction_of_a_sample(
    f_hz: float, delay_samples: float
) -> None:
    t = np.arange(5000) * DT
    command = np.sin(2 * math.pi * f_hz * t)
    measured = np.sin(2 * math.pi * f_hz * (t - delay_samples * DT))
    delay = tracking_delay(command, measured, DT)
    assert abs(delay / DT - delay_samples) < 0.01, (
        f"J1 = {delay / DT:.4f} samples, expected {delay_samples} (tolerance 0.01 sample)"
    )


def test_j1_on_a_broadband_signal() -> None:
    t = np.arange(8000) * DT
    freqs = np.array([0.7, 1.9, 4.2, 7.3, 13.1])
    phases = np.array([0.1, 1.2, 2.3, 0.4, 5.0])
    delay_s = 0.0175  # 17.5 samples

    def signal(time: np.ndarray) -> np.ndarray:
        return np.sum(np.sin(2 * math.pi * np.outer(time, freqs) + phases), axis=1)

    delay = tracking_delay(signal(t), signal(t - delay_s), DT, max_lag_s=0.05)
    assert delay == pytest.approx(delay_s, abs=0.02 * DT)


def test_j2_j3_of_a_delayed_sine_match_the_analytic_values() -> None:
    f_hz, delay_s = 2.0, 0.01
    t = np.arange(5000) * DT  # 10 whole periods
    command = np.sin(2 * math.pi * f_hz * t)
    measured = np.sin(2 * math.pi * f_hz * (t - delay_s))
    expected = 2 * abs(math.sin(math.pi * f_hz * delay_s))  # 0.12533
    indices = tracking_indices(command, measured, DT)
    assert indices.delay_s == pytest.approx(delay_s, abs=0.01 * DT)
    assert indices.normalized_rms_error == pytest.approx(expected, rel=1e-9)
    assert indices.normalized_peak_error == pytest.approx(expected, rel=1e-5)


def test_rms_and_peak_errors_against_hand_computed_values() -> None:
    actual = np.array([1.0, 2.0, 3.0, 4.0])
    reference = np.array([1.0, 1.0, 1.0, 1.0])
    # errors 0, 1, 2, 3: rms = sqrt(14 / 4), peak 3; rms(reference) = 1, peak(reference) = 1
    assert rms_error(actual, reference) == pytest.approx(math.sqrt(3.5), rel=1e-15)
    assert peak_error(actual, reference) == 3.0
    assert normalized_rms_error(actual, reference) == pytest.approx(math.sqrt(3.5), rel=1e-15)
    assert normalized_peak_error(actual, reference) == 3.0
    # reference (3, -4): rms = sqrt(25 / 2), peak 4; actual zero: errors rms sqrt(12.5), peak 4,
    # both normalised by the reference's peak 4 (docs/simulation_outputs.md)
    assert rms(np.array([3.0, -4.0])) == pytest.approx(math.sqrt(12.5), rel=1e-15)
    result = compare(np.zeros(2), np.array([3.0, -4.0]))
    assert result.rms_error == pytest.approx(math.sqrt(12.5), rel=1e-15)
    assert result.peak_error == 4.0
    assert result.normalized_rms_error == pytest.approx(math.sqrt(12.5) / 4.0, rel=1e-15)
    assert result.normalized_peak_error == 1.0
    # a reference that never moves has no scale: absolute errors only
    still = compare(np.array([1.0, -2.0]), np.zeros(2))
    assert (still.rms_error, still.peak_error) == (pytest.approx(math.sqrt(2.5)), 2.0)
    assert still.normalized_rms_error is None and still.normalized_peak_error is None


def test_the_normalised_rms_against_free_flight_is_scaled_by_the_peak_not_the_rms() -> None:
    """issue 20: docs/simulation_outputs.md says 'normalised by the free-flight peak'; the code
    divided by the reference's RMS, which a reference decaying while the error persists inflates
    (1.84 % over 2 s, 2.66 % over 5 s). A constant error 0.01 against a decaying reference of
    peak 1: rms(e) / peak = 0.01 over any window, whatever the reference's RMS."""
    t = np.linspace(0.0, 5.0, 5001)
    reference = np.exp(-3.0 * t) * np.cos(2 * np.pi * 2.0 * t)  # peak 1 at t = 0
    for window in (2001, 5001):
        result = compare(reference[:window] + 0.01, reference[:window])
        assert result.normalized_rms_error == pytest.approx(0.01, rel=1e-12), window
        assert result.normalized_peak_error == pytest.approx(0.01, rel=1e-12), window


def test_peak_overestimate_of_the_clamped_test() -> None:
    clamped = np.array([0.0, 1.2, -0.5])
    free_flight = np.array([1.0, -0.8])  # lengths may differ
    assert peak_overestimate(clamped, free_flight) == pytest.approx(0.2, rel=1e-12)


def test_envelope_of_a_cubic_by_forward_differences() -> None:
    # x = t^3 on [0, 1] with h = 0.01: max D x = (1 - 0.99^3) / h = 2.9701,
    # max D^2 x = 6 (t + h) at t = 1 - 2h: 5.94, and D^3 x = 6 exactly (up to round-off)
    h = 0.01
    t = np.arange(101) * h
    result = envelope(t**3, h)
    assert result.peak == pytest.approx(1.0, rel=1e-12)
    assert result.peak_rate == pytest.approx(2.9701, rel=1e-9)
    assert result.peak_second_derivative == pytest.approx(5.94, rel=1e-8)
    assert result.peak_jerk == pytest.approx(6.0, rel=1e-6)


def test_bad_signals_raise_data_errors() -> None:
    with pytest.raises(DataError, match="equal lengths"):
        rms_error(np.zeros(3), np.zeros(4))
    with pytest.raises(DataError, match="RMS is zero"):
        normalized_rms_error(np.ones(3), np.zeros(3))
    with pytest.raises(DataError, match="finite"):
        peak_error(np.array([1.0, math.nan]), np.zeros(2))
    with pytest.raises(DataError, match="one-dimensional"):
        rms(np.zeros((2, 2)))
    with pytest.raises(DataError, match="dt"):
        tracking_delay(np.ones(10), np.ones(10), 0.0)
