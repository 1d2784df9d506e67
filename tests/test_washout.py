"""Heave washout (sim_core.model.washout): the filter against closed forms, the load correction
against
a free mass with plunge damping, and the long gust run it exists for."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import scipy.linalg

from sim_core.errors import ConfigError
from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.compensation.prediction import PredictiveModel
from sim_core.model.assembly import (
    ACCELERATIONS,
    GUST_TAIL,
    GUST_WING,
    MEASURED_ACC,
    MOTION,
    RATES,
    ROOT_LOADS,
    build_parts,
    free_flight,
)
from sim_core.model.statespace import StateSpace, connect
from sim_core.model.washout import (
    HEAVE_KINEMATICS,
    HeaveWashout,
    offset_filter,
    wash_out,
    wash_out_heave,
    wash_out_heave_outputs,
)
from sim_core.run_config import load_run_config, with_changes
from sim_core.studies import loop_stability
from sim_core.studies.loop_stability import stability_vs_delay
from sim_core.studies.simulation import PLATFORM_HEAVE, simulate_freeflight, simulate_hybrid

TAU = 2.0
MASS = 1.5  # kg, toy substructure
DAMPING = 3.0  # N s/m, toy wing's plunge damping (F_z = -c zdot)
INPUTS = (*ROOT_LOADS, *MEASURED_ACC, GUST_WING, GUST_TAIL)
OUTPUTS = (*MOTION, *RATES, *ACCELERATIONS)


def test_step_washes_out_as_the_continuous_high_pass() -> None:
    """s^2/(s + w)^2 of a unit step: (1 - w t) exp(-w t); the ZOH filter is exact for a step."""
    dt = 1e-3
    t = np.arange(20_000) * dt
    washed = wash_out(np.ones_like(t), TAU, dt)
    np.testing.assert_allclose(washed, (1 - t / TAU) * np.exp(-t / TAU), atol=1e-9)


def test_steady_climb_peaks_at_v_tau_over_e_and_returns() -> None:
    """A ramp v t washes out to v t exp(-t/tau): peak v tau / e at t = tau, then back to zero."""
    dt, speed = 1e-3, 1.5e-3
    t = np.arange(round(10 * TAU / dt)) * dt
    washed = wash_out(speed * t, TAU, dt)
    # The held input lags the ramp by half a period: allow that.
    np.testing.assert_allclose(washed, speed * t * np.exp(-t / TAU), atol=speed * dt)
    assert math.isclose(np.max(washed), speed * TAU / math.e, rel_tol=1e-3)


def test_bad_time_constant_is_refused() -> None:
    with pytest.raises(ConfigError, match="heave_washout_s"):
        HeaveWashout(-1.0, np.zeros((2, 3)))
    with pytest.raises(ConfigError, match="tau"):
        wash_out(np.zeros(3), 0.0, 1e-3)


def _free_mass() -> StateSpace:
    """m zddot = F_z: the smallest substructure with the real one's signal names."""
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.zeros((2, 6))
    b[1, 0] = 1.0 / MASS
    c = np.zeros((6, 2))
    c[0, 0] = c[2, 1] = 1.0
    d = np.zeros((6, 6))
    d[4, 0] = 1.0 / MASS
    return StateSpace(a, b, c, d, INPUTS, OUTPUTS, ("z", "zdot"))


def _damper() -> StateSpace:
    """The toy wing: F_z = -c zdot of the platform, no states."""
    d = np.zeros((2, 1))
    d[0, 0] = -DAMPING
    return StateSpace(
        np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((2, 0)), d, ("v",), ("f", "m"), ()
    )


def _closed_loop(gain: np.ndarray) -> StateSpace:
    washed = wash_out_heave(_free_mass(), HeaveWashout(TAU, gain))
    return connect(
        [washed, _damper()],
        [("0.force_z_n", "1.f"), ("0.moment_y_nm", "1.m"), ("1.v", "0.heave_rate_m_s")],
        [f"0.{GUST_WING}"],
        ["0.heave_m", "0.heave_rate_m_s"],
    )


def _response(model: StateSpace, v0: float, times: np.ndarray) -> np.ndarray:
    x0 = np.zeros(model.n_states)
    x0[1] = v0  # the mass's velocity
    return np.array([model.c @ scipy.linalg.expm(model.a * t) @ x0 for t in times])


def test_load_correction_gives_the_model_its_free_flight_motion() -> None:
    """A mass with plunge damping pushed off at v0: free flight is z = v0 m/c (1 - e^(-ct/m)).
    On the platform the damper feels the washed-out velocity; with the damper's static gain the
    model must still move as in free flight, and the platform as its washout."""
    v0, dt = 0.01, 1e-3
    times = np.arange(0, 12.0, dt)
    free = v0 * MASS / DAMPING * (1 - np.exp(-DAMPING * times / MASS))
    expected = wash_out(free, TAU, dt)
    gain = np.array([[0.0, -DAMPING, 0.0], [0.0, 0.0, 0.0]])
    platform = _response(_closed_loop(gain), v0, times[::50])[:, 0]
    # The discrete reference holds the heave over a period: allow that lag.
    np.testing.assert_allclose(platform, expected[::50], atol=v0 * dt)
    uncorrected = _response(_closed_loop(np.zeros((2, 3))), v0, times[::50])[:, 0]
    assert np.max(np.abs(uncorrected - expected[::50])) > 100 * v0 * dt


@pytest.fixture(scope="module")
def config():
    return load_run_config()


@pytest.mark.parametrize("tau", [1.0, 10.0])
def test_washout_keeps_the_hybrid_loop_stable(config, tau, monkeypatch) -> None:
    washed = with_changes(config, model={"heave_washout_s": tau})
    report = stability_vs_delay(washed, max_extra_delay_steps=1)
    assert report["stable_as_configured"], report["spectral_radius"]
    # Without the load correction the wing's missing plunge damping destabilises the loop.
    monkeypatch.setattr(
        loop_stability, "heave_washout", lambda parts: HeaveWashout(tau, np.zeros((2, 3)))
    )
    report = stability_vs_delay(washed, max_extra_delay_steps=1)
    assert not report["stable_as_configured"], report["spectral_radius"]


def test_long_gust_run_stays_inside_the_stroke_with_washout(config) -> None:
    """Without washout the default gust run's heave wanders under the platform's measurement
    noise and faults at the stroke end near 70 s; with tau = 10 s it must end near the neutral."""
    # The bare loop's washout (the model node's); the model-side prediction washes out its own
    # heave (sim_core.loop.compensation.prediction) and is not what this bound was derived for.
    long = with_changes(
        config,
        model={"heave_washout_s": 10.0},
        loop={"duration_s": 40.0},
        compensation={"enabled": False},
    )
    result = simulate_hybrid(long)
    assert result.summary["fault"] is None
    heave = result.columns["heave_m"]
    stroke = long.platform.heave_limits.stroke_max
    assert np.max(np.abs(heave)) < stroke  # the requirement: inside the stroke
    # Without washout the wander reaches the stroke end near 70 s: a drift rate v of about
    # stroke / 70 s. Through s^2 / (s + 1/tau)^2 a steady drift v peaks at v tau / e (5.3 mm) and
    # returns to zero; a wandering drift (its rate varies along the run) is allowed twice that
    # once the gust's transient (the first 5 s) is over (measured: 5.8 mm, end 0.8 mm).
    drift_m_s = stroke / 70.0
    bound = 2 * drift_m_s * 10.0 / math.e
    after_gust = heave[round(5.0 / long.loop.period_s) :]
    assert np.max(np.abs(after_gust)) < bound and abs(heave[-1]) < bound, (
        np.max(np.abs(after_gust)),
        heave[-1],
        bound,
    )
    reference = simulate_freeflight(long)
    assert PLATFORM_HEAVE in reference.columns
    assert math.isclose(
        reference.summary["platform_envelope"]["heave_m"]["max_abs"],
        float(np.max(np.abs(reference.columns[PLATFORM_HEAVE]))),
    )


def test_long_feedback_run_without_washout_is_warned_about(config) -> None:
    from sim_core.run.preflight import LONG_RUN_S, drift_warning

    assert drift_warning(config) is None  # the default 2 s run
    warning = drift_warning(config, 10 * LONG_RUN_S)
    assert warning is not None and "model.heave_washout_s" in warning
    assert drift_warning(with_changes(config, model={"heave_washout_s": 10.0}), 600.0) is None


def _frequency_response(model: StateSpace, s: complex, z: complex | None = None) -> np.ndarray:
    """Frequency response ``C (x I - A)^-1 B + D`` at ``x = s`` (continuous) or ``z`` (discrete)."""
    x = np.linalg.solve((s if z is None else z) * np.eye(model.n_states) - model.a, model.b)
    return model.c @ x + model.d


def _washed_free_flight(parts: Any, tau: float, s: complex) -> np.ndarray:
    """The prediction's aircraft (free flight, root-load inputs) with its heave, heave-rate and
    heave-acceleration outputs times the washout's high-pass ``1 - N(s)/D(s)`` (offset_filter)."""
    aircraft = free_flight(parts, root_load_inputs=True)
    response = _frequency_response(aircraft, s)
    if tau > 0:
        (n1, n0), (d2, d1, d0) = offset_filter(tau)
        response[aircraft.output_index(HEAVE_KINEMATICS)] *= 1 - (n1 * s + n0) / (
            d2 * s**2 + d1 * s + d0
        )
    return response


def test_heave_outputs_washed_out_as_the_washout_filter() -> None:
    """The washout of the model-side prediction's aircraft is the washout filter in series with
    its heave outputs (tau = 10 s; 1-100 Hz, where the free flight's neutral heave pole does not
    swamp the comparison)."""
    tau = 10.0
    parts = build_parts(with_changes(load_run_config(), model={"heave_washout_s": tau}))
    washed = wash_out_heave_outputs(free_flight(parts, root_load_inputs=True), tau)
    for f_hz in np.logspace(0, 2, 12):
        s = 2j * np.pi * f_hz
        expected = _washed_free_flight(parts, tau, s)
        scale = np.max(np.abs(expected), axis=1, keepdims=True)
        assert np.max(np.abs(_frequency_response(washed, s) - expected) / scale) < 1e-12, f_hz


@pytest.mark.parametrize("tau", [0.0, 10.0])
def test_prediction_targets_follow_the_washed_free_flight(tau: float) -> None:
    """The prediction's discrete aircraft (FOH at 1 ms) responds as the washed continuous free
    flight within the FOH's error (< 1e-3 below 2 Hz); washed and bare differ there by > 1 %."""
    config = with_changes(load_run_config(), model={"heave_washout_s": tau})
    parts = build_parts(config)
    gust = LoopBuilder(config, parts).gust()
    model = PredictiveModel(
        parts, gust, config.loop.period_s, (3, 3), heave_washout_s=tau
    ).aircraft_model
    assert model.n_states == free_flight(parts).n_states + (2 if tau > 0 else 0)
    period_s = config.loop.period_s
    for f_hz in (0.2, 0.5, 1.0, 2.0):
        s = 2j * np.pi * f_hz
        expected = _washed_free_flight(parts, tau, s)
        other = _washed_free_flight(parts, 10.0 - tau, s)
        scale = np.max(np.abs(expected), axis=1, keepdims=True)
        error = np.abs(_frequency_response(model, s, np.exp(s * period_s)) - expected) / scale
        assert np.max(error) < 1e-3, f_hz
        assert np.max(np.abs(other - expected) / scale) > 1e-2, f_hz
