"""Compensation stages against closed forms: a pure delay and a second-order servo driven by sines,
the adaptive estimate of a known delay, and the model-side prediction's identity."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.config.schema import to_mapping
from sim_core.errors import ConfigError
from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.loop.compensation.adaptive import AdaptiveEstimator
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


def _adapt(true_delay_s: float, start_delay_s: float, seconds: float, freeze_at_s: float = -1):
    """The estimator watching a pure-delay platform under a 1-3 Hz multisine."""
    plant = Platform(_platform(true_delay_s), DT)
    estimator = AdaptiveEstimator(DT, (start_delay_s, start_delay_s), adaptation_rate=0.995)
    command = np.zeros((3, 2))
    measured = np.zeros((3, 2))
    history = []
    for k in range(round(seconds / DT)):
        t = (k + 1) * DT
        x = v = 0.0
        for f_hz, amp in ((1.0, 0.01), (1.7, 0.006), (2.9, 0.004)):
            w = 2 * math.pi * f_hz
            x += amp * math.sin(w * t)
            v += amp * w * math.cos(w * t)
        previous = command.copy()
        command[0], command[1] = (x, 0.02 * x), (v, 0.02 * v)
        estimator.freeze(freeze_at_s >= 0 and k * DT >= freeze_at_s)
        estimator.step(k * DT, (previous, measured))
        measured[:] = plant.step(k * DT, command)[0]
        history.append(estimator.delay_s.copy())
    return estimator, np.array(history)


def test_adaptive_estimate_converges_from_a_30_percent_wrong_start() -> None:
    """12 ms of pure delay, estimate started at 8.4 ms: within 0.5 ms after 1.5 s, both axes.
    (The measured state of t_k answers the command sent for t_k, one tick earlier.)"""
    estimator, history = _adapt(0.012, 0.7 * 0.012, 3.0)
    settled = history[1500:]
    assert np.max(np.abs(settled - 0.012)) <= 5e-4, (
        f"delay estimates {settled.min() * 1e3:.2f}..{settled.max() * 1e3:.2f} ms after 1.5 s, "
        "expected 12 +- 0.5 ms"
    )
    assert np.allclose(estimator.gain, 1.0, atol=0.01)


def test_adaptive_estimate_is_frozen_on_request() -> None:
    _, history = _adapt(0.012, 0.7 * 0.012, 1.0, freeze_at_s=0.2)
    assert np.all(history[250:] == history[201])
    assert abs(history[201, 0] - 0.0084) > 1e-5  # it had started to move


def test_prediction_with_the_exact_wing_reproduces_free_flight_behind_12_ms() -> None:
    """The backbone identity with delay: a pure 12 ms delay, the model told it, the tunnel's
    wing equal to the model's: the measured root moment, heave and pitch are the free flight's
    (the bare loop's moment error is several hundred per cent)."""
    config = load_run_config()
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


def _adaptive_loop_history(faults: dict[str, float], duration_s: float) -> tuple[list, np.ndarray]:
    """The offline loop with the adaptive scheme on the default platform: per tick the
    envelope guard's mode after the tick and the estimates (delay heave, pitch, gain heave,
    pitch)."""
    from sim_core.model.assembly import build_parts
    from sim_core.run_config import with_changes
    from sim_core.studies.hybrid_loop import HybridLoop

    config = with_changes(
        load_run_config(),
        loop={"duration_s": duration_s},
        compensation={"delay": "adaptive"},
        faults=faults,
    )
    loop = HybridLoop(config, build_parts(config))
    estimator = loop.setpoints.compensator.estimator
    assert estimator is not None
    modes, history = [], []
    for k in range(config.n_steps):
        loop.tick(k * DT)
        modes.append((loop.guard.mode.value, bool(loop.guard.fault)))
        history.append([*estimator.delay_s, *estimator.gain])
    return modes, np.array(history)


@pytest.mark.parametrize(
    "faults",
    [{"stop_at_s": 0.3}, {"target_heave_at_s": 0.3, "target_heave_m": 0.15}],
    ids=["stop", "fault"],
)
def test_offline_loop_freezes_the_adaptive_estimate_on_a_stop_or_a_fault(faults) -> None:
    """While the guard tracks the estimates move (the gust's motion from 0.2 s); from the tick
    the guard stops tracking (a stop request, or an envelope fault) they hold exactly."""
    modes, history = _adaptive_loop_history(faults, 0.45)
    stopped = next(k for k, (mode, fault) in enumerate(modes) if mode != "track" or fault)
    assert 0.3 <= stopped * DT <= 0.32, stopped
    tracking = history[round(0.2 / DT) : stopped]
    assert np.ptp(tracking[:, 0]) > 1e-5, "the heave delay estimate did not move while tracking"
    assert np.all(history[stopped:] == history[stopped - 1]), "estimates moved after the stop"


def test_adaptive_estimates_are_named_per_axis() -> None:
    estimator = AdaptiveEstimator(DT, (0.02, 0.03))
    estimator.gain[:] = (0.9, 1.1)
    assert estimator.values() == pytest.approx(
        {
            "estimated_delay_heave_s": 0.02,
            "estimated_gain_heave": 0.9,
            "estimated_delay_pitch_s": 0.03,
            "estimated_gain_pitch": 1.1,
        }
    )


def test_adaptive_powers_of_a_decayed_motion_are_zero_not_subnormal() -> None:
    """After the gust the command decays towards 0; its running mean squares follow it into the
    subnormal range (below 2.2e-308), where every later tick's arithmetic is about 100 times
    slower. A motion of 1e-158 m (square 1e-316, subnormal) leaves them 0 or normal."""
    import sys

    estimator = AdaptiveEstimator(DT, (0.01, 0.01))
    command, measured = np.zeros((3, 2)), np.zeros((3, 2))
    for k in range(200):
        level = 1e-158
        command[0], command[1] = (level, level), (level, level)
        measured[0] = level
        estimator.step(k * DT, (command, measured))
        for power in (*estimator.motion_power[0], *estimator.motion_power[1]):
            assert power == 0.0 or power >= sys.float_info.min, (k, estimator.motion_power)
