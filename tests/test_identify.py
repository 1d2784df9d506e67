"""Platform identification (sim_core.studies.identify, sim_core.studies.multisine).

References: the presets' configured delay and natural frequency (the truth the simulated platform
runs), and for the fit alone a frequency response written out in closed form,
``g wn^2 / (wn^2 - w^2 + 2 j zeta wn w) exp(-j w tau)``, with known noise.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from sim_core.errors import RecordError
from sim_core.loop.platform_config import PlatformConfig
from sim_core.loop.simulated_platform import Platform
from sim_core.studies.identify import (
    Record,
    check_fits,
    fit_axis,
    identify,
    record_offline,
)
from sim_core.studies.multisine import ExcitationConfig, design_excitation

DT = 0.001


@pytest.fixture(scope="module")
def excitation():  # type: ignore[no-untyped-def]
    limits = PlatformConfig().limits()  # the presets keep the default strokes and jerk limits
    return {
        name: design_excitation(ExcitationConfig(), PlatformConfig.preset(name).limits(), DT)
        for name in ("default", "ideal", "electric_hexapod", "servo_hydraulic")
    } | {"limits": limits}


@pytest.mark.parametrize("name", ["default", "ideal", "electric_hexapod", "servo_hydraulic"])
def test_identify_recovers_each_preset(name: str, excitation) -> None:  # type: ignore[no-untyped-def]
    """Delay within 0.5 ms and bandwidth within 5 % under the default measurement noise; the
    drives without servo lag (ideal; default, with full feedforward) are found without one."""
    config = PlatformConfig.preset(name)
    exc = excitation[name]
    record = record_offline(Platform(config, DT), exc)
    model, fits = identify(record, exc, config.limits())
    check_fits(fits)
    for servo, axis in zip(config.servos(), model.axes(), strict=True):
        assert abs(axis.delay_s - servo.delay_s) < 0.5e-3, (
            f"{name}: delay {axis.delay_s * 1e3:.3f} ms, true {servo.delay_s * 1e3:.3f} ms"
        )
        assert axis.gain == pytest.approx(1.0, abs=0.01), f"{name}: gain"
        if name in ("default", "ideal"):
            assert axis.natural_frequency_hz is None, f"{name}: no servo lag expected"
        else:
            assert axis.natural_frequency_hz is not None
            assert axis.natural_frequency_hz == pytest.approx(
                servo.natural_frequency_hz, rel=0.05
            ), f"{name}: f_n {axis.natural_frequency_hz:.3f} Hz"
            assert axis.damping_ratio == pytest.approx(servo.damping_ratio, rel=0.1), name


def test_fit_against_a_closed_form_response() -> None:
    """A second-order servo with delay 7.5 ms, 9 Hz, zeta 0.45, gain 0.93, written out, with 0.5 %
    complex noise: the fit finds it (delay within 0.1 ms, f_n within 1 %, gain within 1 %)."""
    f = np.geomspace(0.5, 40.0, 40)
    w, wn, tau, zeta, gain = 2 * np.pi * f, 2 * np.pi * 9.0, 0.0075, 0.45, 0.93
    h = gain * wn**2 / (wn**2 - w**2 + 2j * zeta * wn * w) * np.exp(-1j * w * tau)
    rng = np.random.default_rng(11)
    sigma = 0.005 * np.abs(h)
    noisy = h + sigma / np.sqrt(2) * (
        rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    )
    fit = fit_axis("heave", f, noisy, sigma)
    assert fit.model.delay_s == pytest.approx(tau, abs=1e-4)
    assert fit.model.natural_frequency_hz == pytest.approx(9.0, rel=0.01)
    assert fit.model.damping_ratio == pytest.approx(zeta, rel=0.03)
    assert fit.model.gain == pytest.approx(gain, rel=0.01)


def test_excitation_stays_inside_the_reduced_envelope(excitation) -> None:  # type: ignore[no-untyped-def]
    """Every sample: position, velocity and acceleration within the fraction of the envelope; the
    velocity is the derivative of the position (central differences, to 1 % of its peak)."""
    exc = excitation["servo_hydraulic"]
    fraction = exc.config.envelope_fraction
    for axis, limits in enumerate(PlatformConfig.preset("servo_hydraulic").limits()):
        position, velocity, acceleration = exc.command[:, :, axis].T
        assert np.max(np.abs(position)) <= fraction * limits.stroke_max * (1 + 1e-9)
        assert np.max(np.abs(velocity)) <= fraction * limits.max_velocity * (1 + 1e-9)
        assert np.max(np.abs(acceleration)) <= fraction * limits.max_acceleration * (1 + 1e-9)
        derivative = (position[2:] - position[:-2]) / (2 * DT)
        assert np.max(np.abs(derivative - velocity[1:-1])) < 0.01 * np.max(np.abs(velocity))
        assert abs(position[-1]) < 1e-12  # back at rest


def _record(name: str, exc, **platform_changes):  # type: ignore[no-untyped-def]
    config = dataclasses.replace(PlatformConfig.preset(name), **platform_changes)
    return record_offline(Platform(config, DT), exc)


def test_short_record_is_refused(excitation) -> None:  # type: ignore[no-untyped-def]
    exc = excitation["electric_hexapod"]
    full = _record("electric_hexapod", exc)
    cut = dataclasses.replace(
        full, measured=full.measured[:-3000], stamps_ns=full.stamps_ns[:-3000]
    )
    with pytest.raises(RecordError, match="it stopped early"):
        identify(cut, exc, excitation["limits"])


def test_disturbed_records_are_refused(excitation) -> None:  # type: ignore[no-untyped-def]
    exc = excitation["electric_hexapod"]
    full = _record("electric_hexapod", exc)
    stamps = full.stamps_ns.copy()
    stamps[5000:] += 3_000_000  # three ticks missing
    with pytest.raises(RecordError, match="off the loop grid"):
        identify(dataclasses.replace(full, stamps_ns=stamps), exc, excitation["limits"])
    lost = full.stamps_ns.copy()
    lost[8000:8010] = -1  # realtime: states the identifier never received
    with pytest.raises(RecordError, match=r"10 of \d+ measured states not received"):
        identify(dataclasses.replace(full, stamps_ns=lost), exc, excitation["limits"])
    measured = full.measured.copy()
    measured[7000, 0, 1] = np.nan
    with pytest.raises(RecordError, match="non-finite measured value at tick 7000"):
        identify(dataclasses.replace(full, measured=measured), exc, excitation["limits"])


def test_jittered_delay_is_identified_as_its_mean(excitation) -> None:  # type: ignore[no-untyped-def]
    """Uniform jitter in [0, 2 ms] on a 5 ms delay: the identified delay is the mean, 6 ms (within
    0.5 ms), the bandwidth still within 5 %."""
    exc = excitation["electric_hexapod"]
    preset = PlatformConfig.preset("electric_hexapod")
    jittery = {
        name: dataclasses.replace(getattr(preset, name), delay_jitter_s=0.002)
        for name in ("heave_servo", "pitch_servo")
    }
    model, _ = identify(_record("electric_hexapod", exc, **jittery), exc, excitation["limits"])
    for axis in model.axes():
        assert abs(axis.delay_s - 0.006) < 0.5e-3, f"delay {axis.delay_s * 1e3:.3f} ms"
        assert axis.natural_frequency_hz == pytest.approx(20.0, rel=0.05)


def test_saturating_platform_is_refused(excitation) -> None:  # type: ignore[no-untyped-def]
    exc = excitation["electric_hexapod"]
    tight = dataclasses.replace(
        PlatformConfig.preset("electric_hexapod").heave_limits, max_acceleration=0.5
    )
    record = _record("electric_hexapod", exc, heave_limits=tight)
    with pytest.raises(RecordError, match="saturated in"):
        identify(record, exc, excitation["limits"])


def test_no_response_is_refused(excitation) -> None:  # type: ignore[no-untyped-def]
    """A platform that does not move (measured: noise only)."""
    exc = excitation["electric_hexapod"]
    rng = np.random.default_rng(2)
    measured = np.zeros((exc.n_ticks + 1, 3, 2))
    measured[:, 0] = 1e-6 * rng.standard_normal((exc.n_ticks + 1, 2))
    stamps = np.arange(exc.n_ticks + 1, dtype=np.int64) * 1_000_000
    record = Record(exc.command, measured, stamps, DT)
    with pytest.raises(RecordError, match="heave: no response above the noise"):
        identify(record, exc, excitation["limits"])


def test_a_rig_the_model_cannot_describe_is_refused(excitation) -> None:  # type: ignore[no-untyped-def]
    """Two lightly damped 8 Hz modes in series (fourth order): the residual of the second-order
    fit exceeds 5 % and check_fits refuses it."""
    exc = excitation["electric_hexapod"]
    wn = 2 * np.pi * 8.0
    second = ([wn**2], [1.0, 2 * 0.15 * wn, wn**2])
    num = np.polymul(second[0], second[0])
    den = np.polymul(second[1], second[1])
    b, a, _ = signal.cont2discrete((num, den), DT, method="bilinear")
    measured = np.zeros((exc.n_ticks + 1, 3, 2))
    for axis in range(2):
        measured[1:, 0, axis] = signal.lfilter(np.ravel(b), a, exc.command[:, 0, axis])
    stamps = np.arange(exc.n_ticks + 1, dtype=np.int64) * 1_000_000
    _, fits = identify(Record(exc.command, measured, stamps, DT), exc, excitation["limits"])
    assert fits[0].fit_error > 0.05
    with pytest.raises(RecordError, match="does not fit the measured response"):
        check_fits(fits)


def _servo_response(f_hz: np.ndarray, fn_hz: float, tau_s: float = 0.005, zeta: float = 0.7):
    """A delay + second-order servo written out, with 0.1 % complex noise (seeded)."""
    w, wn = 2 * np.pi * f_hz, 2 * np.pi * fn_hz
    h = wn**2 / (wn**2 - w**2 + 2j * zeta * wn * w) * np.exp(-1j * w * tau_s)
    rng = np.random.default_rng(1)
    sigma = 0.001 * np.abs(h)
    noise = rng.standard_normal(f_hz.size) + 1j * rng.standard_normal(f_hz.size)
    return h + sigma / np.sqrt(2) * noise, sigma


def test_a_servo_just_below_2_5_times_the_highest_line_is_reported() -> None:
    """Lines 0.5-40 Hz, servo at 88 Hz (2.2 times 40 Hz, below docs/platform_identify.md's 2.5):
    reported with its natural frequency (within 2 %)."""
    f = np.geomspace(0.5, 40.0, 40)
    h, sigma = _servo_response(f, 88.0)
    fit = fit_axis("heave", f, h, sigma)
    assert fit.model.natural_frequency_hz is not None, "servo lag reported as none"
    assert fit.model.natural_frequency_hz == pytest.approx(88.0, rel=0.02)


def test_a_servo_just_beyond_2_5_times_the_highest_line_is_a_pure_delay() -> None:
    """Servo at 112 Hz (2.8 times 40 Hz): reported without servo lag, its phase taken into the
    delay; below the servo's natural frequency its phase is -2 zeta omega / omega_n to first
    order, a delay of 2 zeta / omega_n = 1.99 ms added to the 5 ms (within 0.1 ms)."""
    f = np.geomspace(0.5, 40.0, 40)
    h, sigma = _servo_response(f, 112.0)
    fit = fit_axis("heave", f, h, sigma)
    assert fit.model.natural_frequency_hz is None, fit.model
    assert fit.model.delay_s == pytest.approx(0.005 + 2 * 0.7 / (2 * np.pi * 112.0), abs=1e-4)


def _noisy_record(exc, snr: tuple[float, float]) -> Record:  # type: ignore[no-untyped-def]
    """A platform that is a pure one-tick delay (H = 1 at every line), its measured position with
    white noise of the level that gives each axis the median line SNR ``snr``.

    Independent of the module: one period of n samples of the commanded position has the line
    amplitude |C_i| (its DFT); white noise of standard deviation s has at each DFT bin a complex
    variance n s^2, so a period's H_i = M_i / C_i scatters by sqrt(n) s / |C_i|, the mean over p
    periods by sqrt(n) s / (|C_i| sqrt p). The median |H_i| / sigma_i is ``snr`` for
    s = median |C_i| sqrt(p) / (sqrt(n) snr)."""
    rng = np.random.default_rng(0)
    measured = np.zeros((exc.n_ticks + 1, 3, 2))
    measured[1:] = exc.command
    for segment, target in zip(exc.segments, snr, strict=True):
        n, p, a = segment.samples_per_period, segment.n_periods, segment.analysed_start
        lines = np.abs(np.fft.rfft(exc.command[a : a + n, 0, segment.axis])[segment.line_bins])
        s = np.median(lines) * np.sqrt(p) / (np.sqrt(n) * target)
        measured[:, 0, segment.axis] += s * rng.standard_normal(exc.n_ticks + 1)
    stamps = np.arange(exc.n_ticks + 1, dtype=np.int64) * 1_000_000
    return Record(exc.command, measured, stamps, DT)


@pytest.mark.parametrize(
    ("snr", "refused"), [((5.0, 14.0), "heave"), ((14.0, 5.0), "pitch"), ((14.0, 14.0), None)]
)
def test_a_response_near_the_noise_is_refused_below_a_snr_of_10(excitation, snr, refused) -> None:  # type: ignore[no-untyped-def]
    """The refusal rule (median |H| / sigma >= 10, docs/platform_identify.md) near its threshold:
    a median line SNR of 5 is refused, one of 14 accepted. With four periods the estimated sigma
    of each line has 6 degrees of freedom, so the median estimate scatters by some 30 %: 5 and 14
    are the nearest either side that this scatter leaves on their side."""
    exc = excitation["ideal"]
    record = _noisy_record(exc, snr)
    if refused is None:
        _, fits = identify(record, exc, excitation["limits"])
        assert all(fit.snr >= 10 for fit in fits), [fit.snr for fit in fits]
    else:
        with pytest.raises(RecordError, match=f"{refused}: no response above the noise"):
            identify(record, exc, excitation["limits"])
