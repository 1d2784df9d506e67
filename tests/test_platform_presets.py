"""Platform presets, presets in run configs, and the time-varying delay and jitter of the
simulated platform (sim_core.loop.simulated_platform).

References are closed forms: the steady response of a position servo to a sine at its natural
frequency (amplitude ratio 1 / (2 zeta), phase -90 deg, plus -360 f tau of the delay) and, for the
varying delay, an ideal axis fed a ramp, whose output is the ramp at the delayed time exactly.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.config.schema import load_yaml
from sim_core.errors import ConfigError
from sim_core.loop.platform_config import (
    PRESETS,
    PlatformConfig,
    ServoAxisConfig,
    platform_config_from_mapping,
)
from sim_core.loop.simulated_platform import Platform
from sim_core.run_config import DATA_DIR, DEFAULT_RUN_CONFIG, run_config_from_mapping

DT = 0.001
SLOPE = 0.02
"""m/s: a ramp that stays inside the 0.1 m stroke for 5 s."""


def test_presets_are_the_documented_rigs() -> None:
    assert set(PRESETS) >= {"default", "ideal", "electric_hexapod", "servo_hydraulic"}
    assert PlatformConfig.preset("default") == PlatformConfig()
    assert PlatformConfig.preset("ideal") == PlatformConfig.ideal()
    for name, delay_s, f_n in (("electric_hexapod", 0.005, 20.0), ("servo_hydraulic", 0.012, 12.0)):
        config = PlatformConfig.preset(name)
        for servo in config.servos():
            assert servo.delay_s == delay_s, name
            assert servo.natural_frequency_hz == f_n, name
            assert (servo.velocity_feedforward, servo.acceleration_feedforward) == (0.0, 0.0)
            assert servo.position_noise_std > 0.0  # the default measurement noise is kept
        # saturations at least twice what the default gust needs (0.13 m/s, 1.9 m/s^2 heave,
        # 0.11 rad/s, 5.6 rad/s^2 pitch: hybrid-tunnel simulate freeflight)
        heave, pitch = config.limits()
        assert heave.max_velocity >= 0.26 and heave.max_acceleration >= 3.8, name
        assert pitch.max_velocity >= 0.22 and pitch.max_acceleration >= 11.2, name


def test_unknown_preset_is_refused_with_the_choices() -> None:
    with pytest.raises(ConfigError, match=r"platform\.preset = 'hydraulic': expected one of"):
        platform_config_from_mapping({"preset": "hydraulic"})


@pytest.mark.parametrize(("name", "zeta"), [("electric_hexapod", 0.7), ("servo_hydraulic", 0.9)])
def test_preset_servo_at_its_natural_frequency(name: str, zeta: float) -> None:
    """Steady sine at f_n through the preset's heave axis (noise off): amplitude ratio
    1 / (2 zeta), phase -90 deg - 360 f_n delay_s."""
    config = PlatformConfig.preset(name)
    quiet = dataclasses.replace(
        config.heave_servo,
        position_noise_std=0.0,
        velocity_noise_std=0.0,
        acceleration_noise_std=0.0,
        position_quantum=0.0,
    )
    config = dataclasses.replace(config, heave_servo=quiet)
    f_n = quiet.natural_frequency_hz
    amplitude = 2e-4  # 3.2 m/s^2 at 20 Hz: inside the acceleration limit
    w = 2 * math.pi * f_n
    n = round(3.0 / DT)
    platform = Platform(config, DT)
    measured = np.zeros(n)
    for k in range(n):
        t_due = (k + 1) * DT  # a setpoint of tick k is due at t_(k+1)
        pos = amplitude * math.sin(w * t_due)
        vel = amplitude * w * math.cos(w * t_due)
        acc = -amplitude * w * w * math.sin(w * t_due)
        command = np.array([[pos, 0.0], [vel, 0.0], [acc, 0.0]])
        measured[k] = platform.step(k * DT, command)[0][0, 0]
    t = (np.arange(n) + 1) * DT
    last = slice(n - round(1.0 / DT), n)  # the last second: 20 or 12 whole periods
    basis = np.column_stack([np.sin(w * t[last]), np.cos(w * t[last])])
    (a_sin, a_cos), *_ = np.linalg.lstsq(basis, measured[last], rcond=None)
    ratio = math.hypot(a_sin, a_cos) / amplitude
    phase_deg = math.degrees(math.atan2(a_cos, a_sin))
    assert ratio == pytest.approx(1 / (2 * zeta), rel=2e-3), f"{name}: amplitude ratio"
    expected_deg = -90.0 - 360.0 * f_n * quiet.delay_s
    wrapped = (phase_deg - expected_deg + 180.0) % 360.0 - 180.0
    assert abs(wrapped) < 0.5, f"{name}: phase {phase_deg:.2f} deg, expected {expected_deg:.2f}"


def test_run_config_preset_with_field_overrides() -> None:
    data = load_yaml(DEFAULT_RUN_CONFIG)
    data = dict(data, platform={"preset": "servo_hydraulic", "heave_servo": {"delay_s": 0.015}})
    config = run_config_from_mapping(data, DATA_DIR)
    preset = PlatformConfig.preset("servo_hydraulic")
    assert config.platform.heave_servo.delay_s == 0.015
    assert config.platform.heave_servo.natural_frequency_hz == 12.0  # the preset's, kept
    assert config.platform.pitch_servo == preset.pitch_servo
    assert config.platform.heave_limits == preset.heave_limits
    bad = dict(data, platform={"preset": "ideal", "heave_servo": {"dealy_s": 0.0}})
    with pytest.raises(ConfigError, match=r"platform\.heave_servo: unknown key 'dealy_s'"):
        run_config_from_mapping(bad, DATA_DIR)


def _ideal_axis(**changes: float) -> PlatformConfig:
    servo = dataclasses.replace(ServoAxisConfig.ideal(), **changes)
    return PlatformConfig(heave_servo=servo, pitch_servo=ServoAxisConfig.ideal(), seed=3)


def _ramp_through(config: PlatformConfig, n: int) -> np.ndarray:
    """Heave command c_k = SLOPE k DT; the measured heave of every tick over SLOPE (s)."""
    platform = Platform(config, DT)
    out = np.zeros(n)
    for k in range(n):
        command = np.array([[SLOPE * k * DT, 0.0], [SLOPE, 0.0], [0.0, 0.0]])
        out[k] = platform.step(k * DT, command)[0][0, 0]
    return out / SLOPE


def test_sinusoidal_delay_variation_follows_its_closed_form() -> None:
    """An ideal axis fed a ramp measures the ramp at the delayed time: c_k - d_k, with
    d_k = delay + variation sin(2 pi k DT / period) (linear interpolation is exact on a ramp)."""
    config = _ideal_axis(delay_s=0.004, delay_variation_s=0.0025, delay_variation_period_s=0.5)
    n = 1500
    measured = _ramp_through(config, n)
    k = np.arange(n)
    delay = 0.004 + 0.0025 * np.sin(2 * np.pi * k * DT / 0.5)
    np.testing.assert_allclose(measured[20:], (k * DT - delay)[20:], rtol=0, atol=1e-12 / SLOPE)


def test_jitter_is_bounded_seeded_and_its_own_stream() -> None:
    config = _ideal_axis(delay_s=0.002, delay_jitter_s=0.003)
    n = 4000
    measured = _ramp_through(config, n)
    delay = np.arange(n) * DT - measured
    assert delay[10:].min() >= 0.002 - 1e-10 and delay[10:].max() <= 0.005 + 1e-10
    assert np.std(delay[10:]) == pytest.approx(0.003 / math.sqrt(12), rel=0.05)  # uniform
    np.testing.assert_array_equal(measured, _ramp_through(config, n))  # bit-reproducible
    other = dataclasses.replace(config, seed=4)
    assert not np.array_equal(measured, _ramp_through(other, n))


def test_jitter_leaves_the_measurement_noise_unchanged() -> None:
    """The delay draws come from their own generator: the noise sequence of a platform does not
    change when jitter is switched on (a constant command makes the delay invisible)."""
    noisy = dataclasses.replace(ServoAxisConfig.ideal(), position_noise_std=1e-6, delay_s=0.002)
    plain = PlatformConfig(heave_servo=noisy, pitch_servo=noisy, seed=5)
    jittery = dataclasses.replace(
        plain, heave_servo=dataclasses.replace(noisy, delay_jitter_s=0.004)
    )
    streams = []
    command = np.array([[0.01, 0.01], [0.0, 0.0], [0.0, 0.0]])
    for config in (plain, jittery):
        platform = Platform(config, DT)
        streams.append([platform.step(0.0, command)[0][0].copy() for _ in range(100)])
    np.testing.assert_array_equal(np.array(streams[0])[10:], np.array(streams[1])[10:])


def test_variation_larger_than_the_delay_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"delay_variation_s = 0.003: expected <= delay_s"):
        ServoAxisConfig(delay_s=0.002, delay_variation_s=0.003)
