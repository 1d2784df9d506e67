"""The simulated balance of the load source: low-pass cut-off, bias, seeded noise.

References are closed forms of what the config says: a first-order low-pass with cut-off f_c
passes |H| = 1 / sqrt(1 + (f / f_c)^2) (1/sqrt(2), -3 dB, at f_c); a bias adds a constant; white
noise of standard deviation sigma has sample standard deviation sigma within its sampling error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.load_source import LoadSourceKernel
from sim_core.run_config import load_run_config, with_changes

PERIOD_S = 0.001
FZ = 2  # wrench index of the vertical force


def _config(**balance: float):
    return with_changes(
        load_run_config(),
        gust={"amplitude_m_s": 0.0},
        balance={**balance},
        loop={"period_s": PERIOD_S},
    )


def _wrench_under_heave(kernel: LoadSourceKernel, f_hz: float, duration_s: float) -> np.ndarray:
    """The balance wrench (n, 6) while the platform heaves 1 mm at ``f_hz``."""
    w = 2 * math.pi * f_hz
    n = round(duration_s / PERIOD_S)
    out = np.zeros((n, 6))
    kernel.reset()
    for k in range(n):
        t = k * PERIOD_S
        motion = np.zeros((3, 2))  # rows position, velocity, acceleration; columns heave, pitch
        motion[:, 0] = 1e-3 * np.array(
            [math.sin(w * t), w * math.cos(w * t), -w * w * math.sin(w * t)]
        )
        wrench, _ = kernel.step(t, motion)
        out[k] = wrench
    return out


def _amplitude(signal: np.ndarray, f_hz: float) -> float:
    """Least-squares amplitude of the f_hz component over the last 40 periods."""
    n = round(40 / f_hz / PERIOD_S)
    t = np.arange(signal.size)[-n:] * PERIOD_S
    basis = np.column_stack(
        [np.sin(2 * math.pi * f_hz * t), np.cos(2 * math.pi * f_hz * t), np.ones(n)]
    )
    coef, *_ = np.linalg.lstsq(basis, signal[-n:], rcond=None)
    return float(math.hypot(coef[0], coef[1]))


@pytest.mark.parametrize("ratio", [1.0, 0.5])
def test_low_pass_passes_one_over_root_two_at_its_cut_off(ratio: float) -> None:
    cutoff_hz = 20.0
    f_hz = ratio * cutoff_hz
    raw = _wrench_under_heave(LoopBuilder(_config()).load_source(), f_hz, 6.0)[:, FZ]
    filtered = _wrench_under_heave(
        LoopBuilder(_config(cutoff_hz=cutoff_hz)).load_source(), f_hz, 6.0
    )
    gain = _amplitude(filtered[:, FZ], f_hz) / _amplitude(raw, f_hz)
    expected = 1.0 / math.sqrt(1.0 + ratio**2)
    assert gain == pytest.approx(expected, rel=0.01), (
        f"|H| at {f_hz:g} Hz with cut-off {cutoff_hz:g} Hz: {gain:.4f}, first order {expected:.4f}"
    )


def test_bias_is_added_to_every_sample() -> None:
    kernel = LoopBuilder(_config(force_bias_n=0.7, moment_bias_nm=-0.05)).load_source()
    rest = np.zeros((3, 2))
    for k in range(50):
        wrench, _ = kernel.step(k * PERIOD_S, rest)
        np.testing.assert_allclose(wrench, [0.7] * 3 + [-0.05] * 3, atol=1e-12)


def test_noise_has_the_configured_standard_deviation_and_is_seeded() -> None:
    kernel = LoopBuilder(
        _config(force_noise_std_n=0.2, moment_noise_std_nm=0.01, seed=4)
    ).load_source()
    rest = np.zeros((3, 2))

    def record() -> np.ndarray:
        kernel.reset()
        return np.array([kernel.step(k * PERIOD_S, rest)[0].copy() for k in range(20000)])

    first = record()
    # sampling error of a standard deviation over 20000 samples: 1/sqrt(2 n) = 0.5 %
    np.testing.assert_allclose(first.std(axis=0), [0.2] * 3 + [0.01] * 3, rtol=0.03)
    # the mean is zero within 5 standard errors sigma / sqrt(n)
    assert np.all(np.abs(first.mean(axis=0)) < 5 * np.array([0.2] * 3 + [0.01] * 3) / 141.4)
    np.testing.assert_array_equal(record(), first)  # the same seed, the same noise
