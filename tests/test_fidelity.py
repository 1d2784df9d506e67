"""The run's own fidelity (sim_core.run.fidelity) against the truth it cannot see.

The estimate is built from what a rig measures only; these tests hold it against the true error
of the run, the normalised peak error of the root moment against the free flight of the wing in
the tunnel, which the offline loop computes independently from its free-flight reference
(sim_core.studies.simulation.simulate_freeflight). The cases are those a lab has: a delay the
compensator is not told, a wing unlike its model, unequal axes. Bounds: the issue's acceptance
(within a factor 1.5, or 1.5 points, of the true error; flagged beyond the 5 % tolerance).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.loop.platform_config import PlatformConfig
from sim_core.model.assembly import build_parts, platform_wing
from sim_core.model.statespace import discretize
from sim_core.run.fidelity import FidelityConfig, FidelityEstimator, FidelityPorts
from sim_core.run_config import RunConfig, load_run_config, with_changes
from sim_core.studies.compensation_table import wing_as_built
from sim_core.studies.simulation import simulate_hybrid

DT = 1e-3


def _run(config: RunConfig, specimen: RunConfig | None = None) -> tuple[float, dict]:
    """The true root-moment error and the run's fidelity section."""
    tunnel = build_parts(specimen) if specimen is not None else None
    result = simulate_hybrid(config, build_parts(config), tunnel_parts=tunnel)
    true = result.summary["vs_freeflight_moment_x_nm"]["normalized_peak_error"]
    return true, result.summary["fidelity"]


def _unknown_delay(delay_s: float) -> RunConfig:
    """The default rig with ``delay_s`` on both axes, the compensator told it exactly but for a
    delay of 1 ms (its own model of the servo)."""
    base = load_run_config()
    rig = base.platform.with_servos(heave={"delay_s": delay_s}, pitch={"delay_s": delay_s})
    told = AssumedPlatform.from_platform(rig, "told 1 ms").scaled(delay=0.001 / delay_s)
    config = dataclasses.replace(base, platform=rig)
    return with_changes(config, compensation={"assumed_platform": told})


def _wing(bending: float = 1.0, mass: float = 1.0, lift_slope: str | None = None):
    def specimen(config: RunConfig) -> RunConfig:
        wing = wing_as_built(config.wing, bending=bending, torsion=bending, mass=mass)
        out = dataclasses.replace(config, wing=wing)
        return with_changes(out, aero={"lift_slope": lift_slope}) if lift_slope else out

    return specimen


CASES = {
    "unknown delay 5 ms (told 1 ms)": (lambda: _unknown_delay(0.005), None),
    "unknown delay 11 ms (told 1 ms)": (lambda: _unknown_delay(0.011), None),
    "wing 15 % softer, servo_hydraulic": (
        lambda: dataclasses.replace(
            load_run_config(), platform=PlatformConfig.preset("servo_hydraulic")
        ),
        _wing(bending=0.85),
    ),
    "lift slope 2 pi, servo_hydraulic": (
        lambda: dataclasses.replace(
            load_run_config(), platform=PlatformConfig.preset("servo_hydraulic")
        ),
        _wing(lift_slope="two_pi"),
    ),
    "wing 10 % heavier, electric_hexapod": (
        lambda: dataclasses.replace(
            load_run_config(), platform=PlatformConfig.preset("electric_hexapod")
        ),
        _wing(mass=1.10),
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_estimate_is_within_a_factor_1_5_of_the_true_error_and_flags_it(case: str) -> None:
    make, specimen = CASES[case]
    config = make()
    true, fidelity = _run(config, specimen(config) if specimen else None)
    estimate = fidelity["estimated_error"]["moment_x_nm"]
    close = abs(estimate - true) <= 0.015 or true / 1.5 <= estimate <= 1.5 * true
    assert close, f"{case}: estimated {100 * estimate:.2f} %, true {100 * true:.2f} %"
    tolerance = FidelityConfig().tolerance
    if true > tolerance:
        assert not fidelity["within_tolerance"], f"{case}: true {100 * true:.2f} % not flagged"
    if true < 0.03:
        assert fidelity["within_tolerance"], f"{case}: true {100 * true:.2f} % flagged"


def test_unequal_axes_each_on_their_own_delay() -> None:
    """Heave 6 ms / 25 Hz, pitch 15 ms / 10 Hz, identified exactly: each axis targeted through
    its own delay, the result within the issue's 3 % (root moment) and 4 % (heave, pitch) of the
    free flight. One horizon for both axes (the larger) moved heave 9 ms early: 37 %."""
    base = load_run_config()
    platform = PlatformConfig.preset("servo_hydraulic").with_servos(
        heave={"delay_s": 0.006, "natural_frequency_hz": 25.0},
        pitch={"delay_s": 0.015, "natural_frequency_hz": 10.0},
    )
    config = dataclasses.replace(base, platform=platform)
    assert LoopBuilder(config).delay_periods() == (6, 15)
    result = simulate_hybrid(config, build_parts(config))
    s = result.summary
    errors = {
        n: s[f"vs_freeflight_{n}"]["normalized_peak_error"]
        for n in ("moment_x_nm", "heave_m", "pitch_rad")
    }
    assert errors["moment_x_nm"] <= 0.03, errors
    assert errors["heave_m"] <= 0.04 and errors["pitch_rad"] <= 0.04, errors


def _wing_only_estimator(fidelity: FidelityConfig) -> FidelityEstimator:
    """An estimator of the default wing alone (no aircraft correction), one period of lead."""
    config = load_run_config()
    parts = build_parts(config)
    wing = discretize(platform_wing(parts), DT, method="foh")
    kinematics = ("heave_m", "pitch_rad", "heave_rate_m_s", "pitch_rate_rad_s")
    kinematics += ("heave_acc_m_s2", "pitch_acc_rad_s2")
    ports = FidelityPorts(
        wing_motion=tuple(wing.input_index(kinematics)),
        wing_moment=wing.output_index(("moment_x_nm",))[0],
    )
    return FidelityEstimator(fidelity, wing, None, ports, lead_periods=(1, 1), horizon_periods=1)


def test_frequency_evaluation_index_of_a_delayed_scaled_sine() -> None:
    """Measured m(t) = A w(t - tau) for a wanted w = sin(2 pi f t): the index gives A and tau
    (the fit of m on w and w' is exact to first order in omega tau; 2 Hz, 4 ms: omega tau = 0.05,
    so within 0.2 ms and 0.5 %)."""
    estimator = _wing_only_estimator(FidelityConfig())
    amplitude, tau, w = 0.9, 0.004, 2 * math.pi * 2.0
    target = np.zeros((3, 2))
    measured = np.zeros((3, 2))
    wrench = np.zeros(6)
    for k in range(4000):
        t = k * DT
        # the target sent at t_(k-1) aims at t_k: the wanted motion at t
        s = t + DT
        target[:, 0] = (math.sin(w * s), w * math.cos(w * s), -w * w * math.sin(w * s))
        target[:, 1] = 0.5 * target[:, 0]
        d = t - tau
        measured[:, 0] = amplitude * np.array(
            (math.sin(w * d), w * math.cos(w * d), -w * w * math.sin(w * d))
        )
        measured[:, 1] = 0.5 * measured[:, 0]
        estimator.step(t, (target, measured, wrench, None))
    assert estimator.amplitude() == pytest.approx([amplitude, amplitude], rel=5e-3)
    assert estimator.delay_s() == pytest.approx([tau, tau], abs=2e-4)


def test_a_run_whose_root_moment_never_moved_past_the_floor_is_not_judged() -> None:
    """Before the gust (or in a run too short to reach it) the free flight is at rest: the
    normalised error would be round-off over round-off (a 0.05 s ROS run printed 3e17 %). Until
    the root moment has moved by ``moment_floor_nm`` the estimate is 0, so such a run is neither
    flagged nor faulted; once it has moved, the estimate judges it."""
    estimator = _wing_only_estimator(FidelityConfig(tolerance=0.05, moment_floor_nm=0.05))
    rng = np.random.default_rng(0)
    target = np.zeros((3, 2))
    wrench = np.zeros(6)
    for k in range(200):  # the platform's noise only: the measured motion off a target at rest
        measured = rng.normal(0.0, 1e-6, (3, 2))
        wrench[3] = 1e-15 * rng.normal()
        estimator.step(k * DT, (target, measured, wrench, None))
    values = estimator.values()
    assert values["fidelity_root_moment"] == 0.0, values
    assert values["fidelity_verdict"] == "within tolerance" and estimator.trip is None, values
    # a root moment beyond the floor with the same motion error: judged (the error's moment is
    # the wing's response to the noise, tiny against 1 N m)
    for k in range(200, 400):
        measured = rng.normal(0.0, 1e-6, (3, 2))
        wrench[3] = 1.0
        estimator.step(k * DT, (target, measured, wrench, None))
    assert 0.0 < estimator.root_moment < 0.05, estimator.values()


def test_with_the_models_own_wing_the_estimate_is_the_true_error() -> None:
    """README, "Why it can be trusted": with the specimen equal to its model the prediction's
    load correction is zero, the hybrid aircraft flies the model's free flight exactly, and the
    run's error is its tracking error seen through the wing: the estimate is the true error
    (here a servo 25 % slower than the compensator is told: a 26 % error), to 1 % of it."""
    from sim_core.config.specimen import SpecimenConfig

    nominal = PlatformConfig.preset("servo_hydraulic")
    slow = nominal.with_servos(
        **{
            axis: {"natural_frequency_hz": 0.75 * servo.natural_frequency_hz}
            for axis, servo in zip(("heave", "pitch"), nominal.servos(), strict=True)
        }
    )
    config = dataclasses.replace(load_run_config(), platform=slow, specimen=SpecimenConfig())
    told = AssumedPlatform.from_platform(nominal, "nominal")
    true, fidelity = _run(with_changes(config, compensation={"assumed_platform": told}))
    assert true > 0.1, true  # a large error: the normalisation matters
    assert fidelity["estimated_error"]["moment_x_nm"] == pytest.approx(true, rel=0.01)
