"""The assumed platform model (sim_core.loop.assumed_platform): validation, file round trip, closed
forms of its frequency response."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.errors import ConfigError
from sim_core.loop.assumed_platform import (
    AssumedAxis,
    AssumedPlatform,
    assumed_platform_from_value,
    load_assumed_platform,
    write_assumed_platform,
)
from sim_core.loop.platform_config import PlatformConfig, ServoAxisConfig


def test_frequency_response_at_the_natural_frequency() -> None:
    """At f = f_n a second-order servo has |G| = gain / (2 zeta) and phase -90 deg; the delay adds
    -360 f tau deg."""
    axis = AssumedAxis(delay_s=0.012, natural_frequency_hz=12.0, damping_ratio=0.9, gain=0.95)
    g = complex(axis.frequency_response(12.0))
    assert abs(g) == pytest.approx(0.95 / 1.8, rel=1e-12)
    phase_deg = math.degrees(np.angle(g * np.exp(2j * np.pi * 12.0 * 0.012)))
    assert phase_deg == pytest.approx(-90.0, abs=1e-9)


def test_no_servo_is_a_pure_delay() -> None:
    axis = AssumedAxis(delay_s=0.005)
    g = axis.frequency_response(np.array([1.0, 10.0]))
    np.testing.assert_allclose(np.abs(g), 1.0, rtol=1e-14)
    np.testing.assert_allclose(np.angle(g), -2 * np.pi * np.array([1.0, 10.0]) * 0.005)


def test_file_round_trip_and_inline_mapping(tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = AssumedPlatform(
        heave=AssumedAxis(0.012, 12.0, 0.9, 1.0),
        pitch=AssumedAxis(0.011, 13.5, 0.8, 0.98),
        source="test",
    )
    path = write_assumed_platform(tmp_path / "platform_model.yaml", model)
    assert load_assumed_platform(path) == model
    assert assumed_platform_from_value("platform_model.yaml", tmp_path) == model
    inline = {"heave": {"delay_s": 0.012, "natural_frequency_hz": 12.0}, "source": "inline"}
    parsed = assumed_platform_from_value(inline)
    assert parsed.heave.natural_frequency_hz == 12.0
    assert parsed.heave.damping_ratio == 0.7  # default
    assert parsed.pitch.natural_frequency_hz is None


@pytest.mark.parametrize(
    ("mapping", "needle"),
    [
        ({"heave": {"delay": 0.01}}, "heave: unknown key 'delay'"),
        ({"heave": {"delay_s": -0.001}}, "heave.delay_s = -0.001"),
        ({"pitch": {"natural_frequency_hz": -3.0}}, "pitch.natural_frequency_hz = -3.0"),
        ({"pitch": {"natural_frequency_hz": float("inf")}}, "natural_frequency_hz = inf"),
        ({"heave": {"gain": 0.0}}, "heave.gain = 0.0"),
        ({"roll": {}}, "unknown key 'roll'"),
    ],
)
def test_bad_models_are_refused_naming_the_field(mapping: dict, needle: str) -> None:
    with pytest.raises(ConfigError, match=None) as info:
        assumed_platform_from_value(mapping)
    assert needle in str(info.value)


def test_missing_file_is_one_line(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match="no such file"):
        assumed_platform_from_value("nope.yaml", tmp_path)


def test_model_of_a_simulated_platform() -> None:
    """A position servo is described by its own numbers; the default drive (full feedforward) and
    the ideal platform have no servo lag."""
    servo = ServoAxisConfig(
        natural_frequency_hz=12.0,
        damping_ratio=0.9,
        velocity_feedforward=0.0,
        acceleration_feedforward=0.0,
        delay_s=0.012,
    )
    model = AssumedPlatform.from_platform(PlatformConfig(heave_servo=servo, pitch_servo=servo))
    assert model.heave == AssumedAxis(0.012, 12.0, 0.9, 1.0)
    default = AssumedPlatform.from_platform(PlatformConfig())
    assert default.heave.natural_frequency_hz is None
    assert default.heave.delay_s == 0.001
    assert AssumedPlatform.from_platform(PlatformConfig.ideal()).pitch == AssumedAxis()
    wrong = model.scaled(delay=1.3, natural_frequency=0.7)
    assert wrong.heave.delay_s == pytest.approx(0.0156)
    assert wrong.heave.natural_frequency_hz == pytest.approx(8.4)
    assert "delay x 1.3" in wrong.source


def test_bandwidth_and_equivalent_delay() -> None:
    """At zeta = 1/sqrt(2) the -3 dB bandwidth is f_n; in general |G(f_3dB)| = gain / sqrt(2)
    (checked on the response itself); the equivalent delay is the low-frequency phase slope."""
    butterworth = AssumedAxis(delay_s=0.005, natural_frequency_hz=20.0, damping_ratio=2**-0.5)
    assert butterworth.bandwidth_3db_hz() == pytest.approx(20.0, rel=1e-12)
    axis = AssumedAxis(delay_s=0.012, natural_frequency_hz=12.0, damping_ratio=0.9, gain=0.9)
    f3 = axis.bandwidth_3db_hz()
    assert f3 is not None
    assert abs(complex(axis.frequency_response(f3))) == pytest.approx(0.9 / math.sqrt(2), rel=1e-9)
    f = 0.01  # Hz: phase = -2 pi f t_eq to first order
    phase = float(np.angle(axis.frequency_response(f)))
    assert -phase / (2 * math.pi * f) == pytest.approx(axis.equivalent_delay_s(), rel=1e-6)
    assert AssumedAxis(delay_s=0.003).bandwidth_3db_hz() is None
    assert AssumedAxis(delay_s=0.003).equivalent_delay_s() == 0.003
