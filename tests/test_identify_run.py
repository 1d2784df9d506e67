"""Platform identification from a run's own record (sim_core.studies.identify_run), the bag path
(``platform identify --bag``) and the study of random rigs (sim_core.studies.rig_study).

References: the drawn rigs' configured delay, natural frequency and damping (the truth the
simulated platform runs); the reference bag's recorded config (its platform: 1 ms, full
feedforward, so no servo lag).

Tolerances, from what a gust record holds: the output-error fit's standard errors on these
records are 20-120 us for the delay and 0.1-1 % for the natural frequency (the residual is the
platform's measurement noise, 1 um and 10 urad), and the fit is biased by about 0.05 ms and
0.3 % (the multisine path shows the same: the drive's linear ramp between commands). So the delay
is asserted within a quarter of a loop period (0.25 ms; the loop uses it rounded to whole periods,
half a period is what it needs) and the -3 dB bandwidth and the damping within 3 %, tighter than
the issue's 1 ms and 10 %.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ros_nodes.cli.main import main
from sim_core.errors import RecordError
from sim_core.loop.assumed_platform import AssumedAxis, load_assumed_platform
from sim_core.loop.platform_config import PlatformConfig
from sim_core.loop.simulated_platform import Platform
from sim_core.run_config import load_run_config
from sim_core.studies.identify import Record
from sim_core.studies.identify_run import identify_run, record_from_run
from sim_core.studies.multisine import ExcitationConfig
from sim_core.studies.rig_study import draw_rigs, rig_study
from sim_core.studies.simulation import simulate_hybrid

DT = 0.001
BAGS = Path(__file__).resolve().parent.parent / "bags"


def _short(config, duration_s: float = 1.0):  # type: ignore[no-untyped-def]
    return dataclasses.replace(config, loop=dataclasses.replace(config.loop, duration_s=duration_s))


@pytest.fixture(scope="module")
def config():  # type: ignore[no-untyped-def]
    return _short(load_run_config())


def _rigs() -> list[PlatformConfig]:
    """Two servo-hydraulic rigs of the study's draw and one electric hexapod with unequal axes."""
    hexapod = PlatformConfig.preset("electric_hexapod")
    unequal = dataclasses.replace(
        hexapod,
        heave_servo=dataclasses.replace(
            hexapod.heave_servo, delay_s=0.004, natural_frequency_hz=24.0, damping_ratio=0.6
        ),
        pitch_servo=dataclasses.replace(
            hexapod.pitch_servo, delay_s=0.008, natural_frequency_hz=15.0, damping_ratio=0.85
        ),
    )
    return [*draw_rigs(2, seed=7), unequal]


@pytest.mark.parametrize("index", range(3))
def test_a_gust_run_identifies_its_rig(index: int, config) -> None:  # type: ignore[no-untyped-def]
    """A feedback gust run (compensator told the nominal preset) holds enough to identify the
    rig it ran on: delay within 0.25 ms, bandwidth and damping within 3 % (module docstring)."""
    rig = _rigs()[index]
    run = simulate_hybrid(dataclasses.replace(config, platform=rig))
    model, fits = identify_run(record_from_run(run.columns, DT), rig.limits())
    for servo, axis, fit in zip(rig.servos(), model.axes(), fits, strict=True):
        true = AssumedAxis.from_servo(servo)
        where = f"{fit.axis} of {servo}"
        assert abs(axis.delay_s - servo.delay_s) < 0.25e-3, where
        assert axis.natural_frequency_hz is not None, where
        assert axis.bandwidth_3db_hz() == pytest.approx(true.bandwidth_3db_hz(), rel=0.03), where
        assert axis.damping_ratio == pytest.approx(servo.damping_ratio, rel=0.03), where
        assert axis.gain == pytest.approx(1.0, abs=0.01), where
        assert fit.band_hz[1] >= 10.0, where


def _sine_record(frequency_hz: float, amplitude: float, axes=(0, 1), sweep_to_hz=None) -> Record:  # type: ignore[no-untyped-def]
    """servo_hydraulic driven 2 s by a faded sine on the given axes (pitch at a tenth), or a sweep
    from ``frequency_hz`` to ``sweep_to_hz``."""
    platform = Platform(PlatformConfig.preset("servo_hydraulic"), DT)
    n = 2000
    t = (np.arange(n) + 1) * DT
    top = frequency_hz if sweep_to_hz is None else sweep_to_hz
    phase = 2 * np.pi * (frequency_hz * t + (top - frequency_hz) * t**2 / (2 * t[-1]))
    shape = np.sin(np.pi * t / t[-1]) ** 2 * np.sin(phase)
    command = np.zeros((n, 3, 2))
    for axis in axes:
        command[:, 0, axis] = amplitude * (1.0 if axis == 0 else 0.1) * shape
        command[:, 1, axis] = np.gradient(command[:, 0, axis], DT)
        command[:, 2, axis] = np.gradient(command[:, 1, axis], DT)
    measured = np.zeros((n + 1, 3, 2))
    for k in range(n):
        measured[k + 1] = platform.step(k * DT, command[k])[0]
    return Record(command, measured, np.arange(n + 1, dtype=np.int64) * 1_000_000, DT)


def test_an_axis_that_does_not_move_is_refused_by_name() -> None:
    """Heave swept 0.5-25 Hz is identified; pitch never moves: refused, naming pitch."""
    record = _sine_record(0.5, 0.0003, axes=(0,), sweep_to_hz=25.0)
    with pytest.raises(RecordError, match=r"^pitch: the command does not move"):
        identify_run(record, PlatformConfig.preset("servo_hydraulic").limits())


def test_a_narrow_band_record_is_refused() -> None:
    """A 2 Hz sine has no energy near the 12 Hz servo: refused, naming the axis and the band."""
    record = _sine_record(2.0, 0.01)
    with pytest.raises(RecordError, match=r"^heave: the command has energy only up to 3 Hz"):
        identify_run(record, PlatformConfig.preset("servo_hydraulic").limits())


def test_a_record_that_cannot_tell_the_delay_from_the_servo_is_refused() -> None:
    """Without the band floor, a 5 Hz sine fits a delay half a period off as well (the servo
    takes up the difference): the likelihood-ratio check refuses it."""
    record = _sine_record(5.0, 0.01)
    with pytest.raises(RecordError, match=r"explains the record as well"):
        identify_run(record, PlatformConfig.preset("servo_hydraulic").limits(), min_band_hz=0.0)


def test_identify_from_the_reference_bag(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """``platform identify --bag bags/feedback``: the recorded run's platform (its config: 1 ms,
    full feedforward) is found, a pure delay of 1 ms, written as the platform model file."""
    from msgs_py.bag.arrays import read_bag_arrays, recorded_config

    recorded, _ = recorded_config(read_bag_arrays(BAGS / "feedback"))
    out = tmp_path / "id"
    code = main(["platform", "identify", "--bag", str(BAGS / "feedback"), "--out", str(out)])
    assert code == 0
    model = load_assumed_platform(out / "platform_model.yaml")
    for servo, axis in zip(recorded.platform.servos(), model.axes(), strict=True):
        assert servo.velocity_feedforward == servo.acceleration_feedforward == 1.0
        assert axis.natural_frequency_hz is None
        assert abs(axis.delay_s - servo.delay_s) < 0.05e-3
    for name in ("bode.png", "identify.json", "frequency_response.csv"):
        assert (out / name).stat().st_size > 0, name
    assert "heave: delay 1.00 ms, no servo lag" in capsys.readouterr().out


def test_identify_from_a_bag_refuses_a_narrow_band_with_exit_code_5(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """The same bag with the band floor above what its command holds: exit 5, one line naming
    the axis, no model file."""
    out = tmp_path / "id"
    argv = ["platform", "identify", "--bag", str(BAGS / "feedback"), "--out", str(out)]
    code = main([*argv, "--min-band-hz", "200", "--no-plots"])
    assert code == 5
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "heave: the command has energy only up to" in err, err
    assert not (out / "platform_model.yaml").exists()


def test_random_rigs_are_corrected_by_identification(config) -> None:  # type: ignore[no-untyped-def]
    """Three rigs around servo_hydraulic (+-30 %), 1 s of the default gust: told the preset, at
    least one run is off by more than 5 %; told the rig identified from a 10 s multisine, every
    run is within 5 % of its free flight (the issue's goal)."""
    excitation = ExcitationConfig(f_min_hz=1.0, n_periods=2, n_lines=25)
    results = rig_study(config, 3, seed=0, excitation=excitation)
    before = [r.nominal["error"] for r in results]
    after = [r.corrected["error"] for r in results]
    assert max(before) > 0.05, before
    assert max(after) <= 0.05, after
    assert all(r.corrected["fault"] is None for r in results)
