"""Compensation stages against closed forms: a pure delay and a second-order servo driven by sines,
and the model-side prediction's identity."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.config.schema import to_mapping
from sim_core.errors import ConfigError
from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.loop.compensation.command import CommandCompensator
from sim_core.loop.compensation.config import CompensationConfig
from sim_core.loop.platform_config import PlatformConfig, ServoAxisConfig
from sim_core.loop.simulated_platform import Platform
from sim_core.run_config import load_run_config, run_config_from_mapping
from sim_core.studies.simulation import simulate_hybrid

DT = 0.001
FREQUENCIES_HZ = (0.5, 1.0, 2.0, 5.0, 10.0)
AMPLITUDE_M = 0.004
"""Heave amplitude: 16 m/s^2 at 10 Hz, inside the 20 m/s^2 limit of the platform."""


def _platform(delay_s: float, servo: str = "ideal", f_hz: float = 12.0, zeta: float = 0.9):
    """A noise-free platform: a pure delay (``ideal``) or a position servo (``second_order``)."""
    axis = ServoAxisConfig.ideal()
    axis = dataclasses.replace(axis, delay_s=delay_s)
    if servo == "second_order":
        axis = dataclasses.replace(
            axis,
            model="second_order",
            natural_frequency_hz=f_hz,
            damping_ratio=zeta,
            velocity_feedforward=0.0,
            acceleration_feedforward=0.0,
        )
    return PlatformConfig(heave_servo=axis, pitch_servo=axis)


def _gain_and_phase(
    platform: PlatformConfig, compensation: CompensationConfig, f_hz: float
) -> tuple[float, float]:
    """Measured / wanted amplitude and phase (deg) of a unit sine through stage and platform.

    The setpoint of tick k is the state wanted at t_(k+1); the steady state over the last two
    seconds is fitted with sin and cos (least squares)."""
    assumed = compensation.assumed(platform)
    stage = CommandCompensator(compensation, assumed, platform.limits())
    plant = Platform(platform, DT)
    w = 2 * math.pi * f_hz
    n = 4000
    wanted = np.zeros(n)
    measured = np.zeros(n)
    setpoint = np.zeros((3, 2))
    for k in range(n):
        t = (k + 1) * DT
        setpoint[:, 0] = AMPLITUDE_M * np.array(
            (math.sin(w * t), w * math.cos(w * t), -w * w * math.sin(w * t))
        )
        setpoint[:, 1] = setpoint[:, 0] * 0.01
        command, _ = stage.step(k * DT, setpoint)
        wanted[k] = AMPLITUDE_M * math.sin(w * t)
        measured[k] = plant.step(k * DT, command)[0][0, 0]
    t = (np.arange(n) + 1) * DT
    basis = np.column_stack([np.sin(w * t), np.cos(w * t)])[n // 2 :]
    (a, b), *_ = np.linalg.lstsq(basis, measured[n // 2 :], rcond=None)
    return math.hypot(a, b) / AMPLITUDE_M, math.degrees(math.atan2(b, a))


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_extrapolation_compensates_a_pure_delay_within_its_claim(f_hz: float) -> None:
    """5 ms: omega tau <= 0.31 up to 10 Hz, inside the claimed omega tau <= 0.5."""
    compensation = CompensationConfig(delay="extrapolation", servo_inverse=False)
    gain, phase = _gain_and_phase(_platform(0.005), compensation, f_hz)
    assert abs(gain - 1) <= 0.01, f"{f_hz} Hz: amplitude ratio {gain:.4f}, expected 1 +- 1 %"
    assert abs(phase) <= 2.0, f"{f_hz} Hz: phase {phase:.2f} deg, expected 0 +- 2 deg"


def test_extrapolation_error_is_the_quadratic_one_outside_its_claim() -> None:
    """12 ms at 10 Hz (omega tau = 0.75): |1 + i x - x^2 / 2| = sqrt(1 + x^4 / 4), 4.0 % high."""
    compensation = CompensationConfig(delay="extrapolation", servo_inverse=False)
    gain, phase = _gain_and_phase(_platform(0.012), compensation, 10.0)
    x = 2 * math.pi * 10.0 * 0.012
    expected_phase = math.degrees(math.atan2(x, 1 - x * x / 2) - x)
    assert gain == pytest.approx(math.sqrt(1 + x**4 / 4), rel=2e-3)
    assert phase == pytest.approx(expected_phase, abs=0.3)


def test_uncompensated_delay_lags_by_omega_tau() -> None:
    gain, phase = _gain_and_phase(_platform(0.005), CompensationConfig.off(), 10.0)
    assert gain == pytest.approx(1.0, abs=1e-3)
    assert phase == pytest.approx(-360 * 10.0 * 0.005, abs=0.2)  # -18 deg


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_servo_inverse_cancels_a_position_servo(f_hz: float) -> None:
    """A 12 Hz position servo (zeta 0.9): its inverse is exact (1/G(s) of a position servo is a
    quadratic in s, which the setpoint's position, velocity and acceleration carry), so the
    transfer is one."""
    compensation = CompensationConfig(delay="none", servo_inverse=True)
    gain, phase = _gain_and_phase(_platform(0.0, "second_order"), compensation, f_hz)
    assert abs(gain - 1) <= 0.01, f"{f_hz} Hz: amplitude ratio {gain:.4f}, expected 1 +- 1 %"
    assert abs(phase) <= 2.0, f"{f_hz} Hz: phase {phase:.2f} deg, expected 0 +- 2 deg"


def test_bare_servo_lags_as_its_transfer_function() -> None:
    """Without compensation, 5 Hz through the 12 Hz servo: the closed form of G(i omega)."""
    gain, phase = _gain_and_phase(_platform(0.0, "second_order"), CompensationConfig.off(), 5.0)
    r = 5.0 / 12.0
    expected = 1 / complex(1 - r * r, 2 * 0.9 * r)
    assert gain == pytest.approx(abs(expected), rel=5e-3)
    # the linear ramp of the drive lags by half a period more than the continuous servo
    assert phase == pytest.approx(math.degrees(np.angle(expected)), abs=1.0)


def test_prediction_with_the_exact_wing_reproduces_free_flight_behind_12_ms() -> None:
    """The backbone identity with delay: a pure 12 ms delay, the model told it, the tunnel's
    wing equal to the model's: the measured root moment, heave and pitch are the free flight's
    (the bare loop's moment error is several hundred per cent)."""
    from sim_core.config.specimen import SpecimenConfig

    config = dataclasses.replace(load_run_config(), specimen=SpecimenConfig())  # the model's wing
    platform = _platform(0.012).noise_free()
    result = simulate_hybrid(dataclasses.replace(config, platform=platform))
    for name in ("moment_x_nm", "heave_m", "pitch_rad"):
        error = result.summary[f"vs_freeflight_{name}"]["normalized_peak_error"]
        assert error <= 1e-3, f"{name}: normalised peak error {error:.3g}, expected <= 1e-3"


def test_compensation_section_reads_a_platform_model_file(tmp_path) -> None:
    model = tmp_path / "rig.yaml"
    model.write_text(
        "heave: {delay_s: 0.012, natural_frequency_hz: 11.5, damping_ratio: 0.85, gain: 0.98}\n"
        "pitch: {delay_s: 0.011, natural_frequency_hz: 12.5, damping_ratio: 0.9, gain: 1.0}\n"
        "source: platform identify\n"
    )
    data = to_mapping(load_run_config())
    data["wing"] = "thesis_wing.yaml"
    data["compensation"] = {"assumed_platform": "rig.yaml"}
    config = run_config_from_mapping(data, tmp_path)
    assumed = config.compensation.assumed(config.platform)
    assert assumed.heave.natural_frequency_hz == 11.5 and assumed.pitch.delay_s == 0.011
    assert assumed.source == "platform identify"
    data["compensation"] = {"assumed_platform": "missing.yaml"}
    with pytest.raises(ConfigError, match=r"compensation\.assumed_platform"):
        run_config_from_mapping(data, tmp_path)


def test_default_assumed_platform_is_the_platform_config() -> None:
    config = load_run_config()
    assumed = config.compensation.assumed(config.platform)
    assert assumed == AssumedPlatform.from_platform(config.platform, "platform config")
    assert assumed.heave.delay_s == config.platform.heave_servo.delay_s


@pytest.mark.parametrize("f_hz", (0.5, 2.0, 5.0, 10.0))
def test_feedforward_profile_played_ahead_matches_in_time_and_amplitude(f_hz: float) -> None:
    """A sine profile played profile_lead_s ahead through the command stage and a 12 ms, 12 Hz
    position servo: the measured motion is the profile (amplitude 1 %, phase 2 deg)."""
    from sim_core.hybrid.builder import LoopBuilder

    platform = _platform(0.012, "second_order").noise_free()
    config = dataclasses.replace(load_run_config(), platform=platform)
    lead, lead_pitch = LoopBuilder(config).profile_lead_s()
    assert lead == pytest.approx(0.013)  # the 12 ms delay and the tick's 1 ms
    assert lead_pitch == pytest.approx(0.013)
    compensation = CompensationConfig(delay="none", servo_inverse=True)
    stage = CommandCompensator(compensation, compensation.assumed(platform), platform.limits())
    plant = Platform(platform, DT)
    w = 2 * math.pi * f_hz
    n = 4000
    measured = np.zeros(n)
    target = np.zeros((3, 2))
    for k in range(n):
        s = k * DT + lead  # the player's sample time for tick k
        target[:, 0] = AMPLITUDE_M * np.array(
            (math.sin(w * s), w * math.cos(w * s), -w * w * math.sin(w * s))
        )
        command, _ = stage.step(k * DT, target)
        measured[k] = plant.step(k * DT, command)[0][0, 0]  # at t_(k+1)
    t = (np.arange(n) + 1) * DT
    basis = np.column_stack([np.sin(w * t), np.cos(w * t)])[n // 2 :]
    (a, b), *_ = np.linalg.lstsq(basis, measured[n // 2 :], rcond=None)
    gain, phase = math.hypot(a, b) / AMPLITUDE_M, math.degrees(math.atan2(b, a))
    assert abs(gain - 1) <= 0.01, f"{f_hz} Hz: amplitude ratio {gain:.4f}"
    assert abs(phase) <= 2.0, f"{f_hz} Hz: phase {phase:.2f} deg"


def test_the_removed_adaptive_scheme_is_refused_by_name() -> None:
    """``delay: adaptive`` (measured to lose, removed) is refused with the schemes there are."""
    from sim_core.errors import ConfigError
    from sim_core.run_config import with_changes

    with pytest.raises(ConfigError, match="'model_prediction', 'extrapolation', 'none'"):
        with_changes(load_run_config(), compensation={"delay": "adaptive"})
