"""Balance processing (sim_core.loop.balance): a calibration matrix and an offset the device applies
are removed by the calibration and a tare at rest to 1e-9, and a fixture's inertial load by the
inertial tare; the fixture's load itself against Newton's law by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.errors import ConfigError
from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.balance import fixture_load
from sim_core.run_config import BalanceConfig, load_run_config, with_changes

PERIOD_S = 0.001
REST = 80


def _motion_history(n: int) -> np.ndarray:
    """(n, 3, 2): at rest for REST ticks, then heave 2 mm at 3 Hz and pitch 0.5 deg at 5 Hz."""
    out = np.zeros((n, 3, 2))
    for k in range(REST, n):
        t = (k - REST) * PERIOD_S
        for axis, (amp, f) in enumerate(((2e-3, 3.0), (math.radians(0.5), 5.0))):
            w = 2 * math.pi * f
            out[k, :, axis] = amp * np.array(
                [math.sin(w * t), w * math.cos(w * t), -w * w * math.sin(w * t)]
            )
    return out


def _wrenches(**balance: object) -> np.ndarray:
    config = with_changes(load_run_config(), gust={"amplitude_m_s": 0.0}, balance=balance)
    kernel = LoopBuilder(config).load_source()
    kernel.reset()
    history = _motion_history(400)
    out = np.zeros((len(history), 6))
    for k, motion in enumerate(history):
        out[k] = kernel.step(k * PERIOD_S, motion)[0]
    return out


def _calibration() -> list[float]:
    """A well-conditioned calibration with the cross-talk of a real six-component balance."""
    rng = np.random.default_rng(7)
    scale = np.diag([2.0, 2.0, 5.0, 0.3, 0.4, 0.3])  # N or N m per reading unit
    return list((scale @ (np.eye(6) + 0.05 * rng.standard_normal((6, 6)))).ravel())


def test_a_calibrated_balance_with_an_offset_tared_at_rest_reads_the_wrench_to_1e_9():
    plain = _wrenches()
    device = _wrenches(
        calibration=_calibration(), force_bias_n=0.7, moment_bias_nm=-0.05, tare_ticks=REST
    )
    scale = np.max(np.abs(plain), axis=0) + 1e-12
    np.testing.assert_allclose(device[REST:], plain[REST:], rtol=0, atol=1e-9 * scale.max())
    # the tare is what removes the offset: without it, the bias stays in the wrench
    untared = _wrenches(calibration=_calibration(), force_bias_n=0.7, moment_bias_nm=-0.05)
    assert np.max(np.abs(untared[REST:, 2] - plain[REST:, 2])) == pytest.approx(0.7, rel=1e-9)


def test_the_inertial_tare_removes_the_fixtures_inertial_load():
    fixture = {"fixture_mass_kg": 0.8, "fixture_x_m": 0.05, "fixture_iyy_kg_m2": 0.002}
    plain = _wrenches()
    tared = _wrenches(**fixture)
    np.testing.assert_allclose(tared, plain, rtol=0, atol=1e-12)
    loaded = _wrenches(**fixture, fixture_tare=False)
    history = _motion_history(400)
    heave_acc, pitch_acc = history[:, 2, 0], history[:, 2, 1]
    a = heave_acc - 0.05 * pitch_acc  # the fixture's centre, 5 cm aft of the reference point
    np.testing.assert_allclose(loaded[:, 2] - plain[:, 2], -0.8 * a, rtol=0, atol=1e-12)
    expected_my = 0.8 * 0.05 * a - 0.002 * pitch_acc
    np.testing.assert_allclose(loaded[:, 4] - plain[:, 4], expected_my, rtol=0, atol=1e-12)
    assert np.max(np.abs(loaded[:, 2] - plain[:, 2])) > 0.1  # a load worth taring (N)


def test_with_noise_the_inertial_tare_leaves_the_noise_alone():
    noisy = {"force_noise_std_n": 0.02, "moment_noise_std_nm": 0.002, "seed": 3}
    plain = _wrenches(**noisy)
    tared = _wrenches(**noisy, fixture_mass_kg=0.8, fixture_x_m=0.05)
    np.testing.assert_allclose(tared, plain, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("heave_acc", "pitch_acc", "fz", "my"),
    [
        (2.0, 0.0, -1.0, 0.1 * 1.0),
        (0.0, 3.0, 0.5 * 0.1 * 3.0, -0.5 * 0.1 * 0.1 * 3.0 - 0.01 * 3.0),
    ],
)
def test_the_fixtures_load_is_newtons_by_hand(heave_acc, pitch_acc, fz, my):
    """m = 0.5 kg at x = 0.1 m aft, I = 0.01 kg m^2: heave 2 m/s^2 pushes 1 N down on the
    balance and pitches it by x times that; a nose-up pitch acceleration drops the aft centre."""
    config = BalanceConfig(fixture_mass_kg=0.5, fixture_x_m=0.1, fixture_iyy_kg_m2=0.01)
    load = fixture_load(config, heave_acc, pitch_acc)
    assert load[2] == pytest.approx(fz, rel=1e-12)
    assert load[4] == pytest.approx(my, rel=1e-12)
    assert not np.delete(load, [2, 4]).any()


def test_a_bad_calibration_is_refused():
    with pytest.raises(ConfigError, match="36"):
        BalanceConfig(calibration=(1.0, 2.0))
    with pytest.raises(ConfigError, match="invertible"):
        BalanceConfig(calibration=tuple([0.0] * 36))


def test_a_tare_alone_removes_the_offset():
    plain = _wrenches()
    tared = _wrenches(force_bias_n=0.7, moment_bias_nm=-0.05, tare_ticks=REST)
    np.testing.assert_allclose(tared[REST:], plain[REST:], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("mass", "x", "iyy"), [(1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.8, -0.03, 0.002)]
)
def test_the_device_carries_any_fixture_and_the_inertial_tare_removes_it(mass, x, iyy):
    fixture = {"fixture_mass_kg": mass, "fixture_x_m": x, "fixture_iyy_kg_m2": iyy}
    plain = _wrenches()
    np.testing.assert_allclose(_wrenches(**fixture), plain, rtol=0, atol=1e-12)
    loaded = _wrenches(**fixture, fixture_tare=False)
    history = _motion_history(400)
    a = history[:, 2, 0] - x * history[:, 2, 1]
    np.testing.assert_allclose(loaded[:, 2] - plain[:, 2], -mass * a, rtol=0, atol=1e-12)
    my = mass * x * a - iyy * history[:, 2, 1]
    np.testing.assert_allclose(loaded[:, 4] - plain[:, 4], my, rtol=0, atol=1e-12)


def test_the_tare_is_the_mean_of_its_first_readings():
    from sim_core.loop.balance import BalanceProcessing

    processing = BalanceProcessing(BalanceConfig(tare_ticks=2))
    first = processing.step(np.full(6, 1.0), 0.0, 0.0).copy()
    processing.step(np.full(6, 3.0), 0.0, 0.0)
    after = processing.step(np.full(6, 5.0), 0.0, 0.0)
    assert not first.any()  # a reading against the zero so far: itself
    np.testing.assert_array_equal(after, np.full(6, 5.0 - 2.0))  # zero: the mean of 1 and 3
