"""A platform delay that is not a whole number of loop periods (2.5 ms at 1 kHz).

The simulated platform reads the command between the two samples around the delay (linear
interpolation), so below its limits, where it is linear, its response to any command under
``n + f`` periods is ``(1 - f)`` of its response under ``n`` plus ``f`` of its response under
``n + 1``: the reference is two runs of the whole-period delay line, an independent path (the
ring buffer). The linearised loop's platform model (the margin studies') must give the same
response as the simulated platform.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_core.loop.platform_config import PlatformConfig, delay_periods
from sim_core.loop.simulated_platform import Platform
from sim_core.studies.loop_stability import platform_model

PERIOD_S = 1e-3


def _rig(heave_delay_s: float, pitch_delay_s: float) -> PlatformConfig:
    return (
        PlatformConfig.preset("servo_hydraulic")
        .noise_free()
        .with_servos(heave={"delay_s": heave_delay_s}, pitch={"delay_s": pitch_delay_s})
    )


def _commands(n: int = 600) -> np.ndarray:
    """A smooth chirp within the envelope: (n, 3, 2) positions, velocities, accelerations."""
    t = np.arange(n) * PERIOD_S
    w = 2 * np.pi * (2.0 + 20.0 * t)  # 2 Hz rising
    phase = 2 * np.pi * (2.0 * t + 10.0 * t**2)
    out = np.zeros((n, 3, 2))
    for axis, amplitude in enumerate((0.004, 0.01)):
        out[:, 0, axis] = amplitude * np.sin(phase)
        out[:, 1, axis] = amplitude * w * np.cos(phase)
        out[:, 2, axis] = -amplitude * w**2 * np.sin(phase)
    return out


def _respond(config: PlatformConfig, commands: np.ndarray) -> np.ndarray:
    platform = Platform(config, PERIOD_S)
    out = np.zeros_like(commands)
    for k, command in enumerate(commands):
        measured, _ = platform.step(k * PERIOD_S, command)
        out[k] = measured
        assert not platform.saturated.any(), f"saturated at tick {k}: not the linear range"
    return out


@pytest.mark.parametrize(("heave_s", "pitch_s"), [(0.0025, 0.0117), (0.0004, 0.0061)])
def test_a_fractional_delay_responds_between_the_whole_periods_around_it(heave_s, pitch_s):
    commands = _commands()
    result = _respond(_rig(heave_s, pitch_s), commands)
    for axis, delay_s in enumerate((heave_s, pitch_s)):
        whole, fraction = delay_periods(delay_s, PERIOD_S)
        assert 0.0 < fraction < 1.0
        early = _respond(_rig(whole * PERIOD_S, whole * PERIOD_S), commands)[:, :, axis]
        late = _respond(_rig((whole + 1) * PERIOD_S, (whole + 1) * PERIOD_S), commands)[:, :, axis]
        expected = (1.0 - fraction) * early + fraction * late
        scale = np.abs(expected).max(axis=0)
        np.testing.assert_allclose(result[:, :, axis], expected, rtol=0, atol=1e-9 * scale.max())
        # and it is neither of them: the fraction is not rounded away
        assert np.abs(result[:, 0, axis] - early[:, 0]).max() > 1e-3 * scale[0]
        assert np.abs(result[:, 0, axis] - late[:, 0]).max() > 1e-3 * scale[0]


def test_the_linear_platform_model_is_the_simulated_platform_for_a_fractional_delay():
    config = _rig(0.0025, 0.0117)
    commands = _commands()
    simulated = _respond(config, commands)
    model = platform_model(config, PERIOD_S)
    # both sides (3, 2) row-major: positions, rates, accelerations of heave and pitch
    assert model.input_names == model.output_names == (
        "heave_m", "pitch_rad", "heave_rate_m_s", "pitch_rate_rad_s", "heave_acc_m_s2",
        "pitch_acc_rad_s2",
    )  # fmt: skip
    x = np.zeros(model.a.shape[0])
    linear = np.zeros_like(simulated)
    for k, command in enumerate(commands):
        u = command.reshape(-1)
        x = model.a @ x + model.b @ u
        linear[k] = (model.c @ x + model.d @ u).reshape(3, 2)
    scale = np.abs(simulated).max(axis=0)
    np.testing.assert_allclose(linear, simulated, rtol=0, atol=1e-9 * scale.max())


def test_a_delay_within_rounding_of_whole_periods_is_whole():
    assert delay_periods(0.003, 1e-3) == (3, 0.0)  # 0.003 / 0.001 is 2.9999999999999996
    assert delay_periods(0.0, 1e-3) == (0, 0.0)
    whole, fraction = delay_periods(0.0025, 1e-3)
    assert whole == 2 and fraction == pytest.approx(0.5)
