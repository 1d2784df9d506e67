"""The four cuts of the model family against independent calculations and each other."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.aero.gusts import GustConfig, GustField
from sim_core.model.assembly import (
    ACCELERATIONS,
    GUST_TAIL,
    GUST_WING,
    MEASURED_ACC,
    MOTION,
    RATES,
    ROOT_LOADS,
    TIP,
    WRENCH,
    build_parts,
    clamped_wing,
    free_flight,
    numerical_substructure,
    platform_wing,
)
from sim_core.model.statespace import connect, discretize, simulate
from sim_core.run_config import load_run_config
from sim_core.structure.beam_config import beam_config_from_mapping

SPAN, CHORD, MU = 0.75, 0.2, 0.8


def stiff_uniform_wing(elastic_axis: float = 0.35, stiffness_scale: float = 1e6):
    return beam_config_from_mapping(
        {
            "name": "stiff",
            "chord_m": CHORD,
            "elastic_axis_chord": elastic_axis,
            "mass_axis_chord": elastic_axis,
            "element_size_m": 0.025,
            "segments": [
                {
                    "length_m": SPAN,
                    "ei_flap_nm2": 15.0 * stiffness_scale,
                    "ei_lag_nm2": 3000.0 * stiffness_scale,
                    "gj_nm2": 10.0 * stiffness_scale,
                    "mass_per_length_kg_m": MU,
                    "torsional_inertia_kg_m": 3e-4,
                }
            ],
        }
    )


@pytest.fixture(scope="module")
def thesis_parts():
    return build_parts(load_run_config())


def test_platform_wing_and_substructure_through_an_ideal_platform_are_free_flight(thesis_parts):
    parts = thesis_parts
    wing, sub = platform_wing(parts), numerical_substructure(parts)
    kinematics = (*MOTION, *RATES, *ACCELERATIONS)
    connections = [(f"0.{k}", f"1.{k}") for k in kinematics]
    connections += [(f"1.{w}", f"0.{w}") for w in ROOT_LOADS]
    connections += [(f"1.{a}", f"1.{b}") for a, b in zip(MEASURED_ACC, ACCELERATIONS, strict=True)]
    outputs = [f"1.{k}" for k in kinematics] + [f"0.{w}" for w in (*WRENCH, *TIP)]
    hybrid = connect(
        [wing, sub], connections, [f"0.{GUST_WING}", f"1.{GUST_WING}", f"1.{GUST_TAIL}"], outputs
    )
    reference = free_flight(parts)
    dt = 1e-3
    times = np.arange(1500) * dt
    gust = GustField(
        GustConfig(kind="one_minus_cosine", amplitude_m_s=0.5, gradient_m=1.5, start_s=0.05), 20.0
    )
    w_wing, w_tail = gust.sample(times), gust.sample(times, parts.tail.gust_offset_m)
    y_ref = simulate(discretize(reference, dt, "foh"), np.column_stack([w_wing, w_tail]))
    y_hyb = simulate(discretize(hybrid, dt, "foh"), np.column_stack([w_wing, w_wing, w_tail]))
    scale = np.max(np.abs(y_ref), axis=0)
    significant = scale > 1e-9 * np.max(scale)
    error = np.max(np.abs(y_hyb - y_ref), axis=0)[significant] / scale[significant]
    assert np.all(error < 1e-8), dict(zip(np.array(outputs)[significant], error, strict=True))


def _stiff_config(density: float = 1.225, elastic_axis: float = 0.35):
    base = load_run_config()
    return dataclasses.replace(
        base,
        wing=stiff_uniform_wing(elastic_axis),
        aero=dataclasses.replace(
            base.aero, lift_slope="two_pi", n_strips=30, density_kg_m3=density
        ),
        structure=dataclasses.replace(base.structure, n_modes=4),
    )


def test_clamped_stiff_wing_steady_gust_loads_are_quasi_steady_strip_theory():
    # A sharp-edged up-gust w on a rigid clamped wing: once the Kuessner lag has settled the lift
    # is q c L 2 pi (w / V), acting at the quarter chord, 0.1 c ahead of the elastic axis.
    config = _stiff_config()
    speed, w = config.flight.speed_m_s, 0.5
    model = discretize(clamped_wing(build_parts(config)), 1e-3, "foh")
    out = simulate(model, np.full((3000, 1), w))[-1]
    lift = 0.5 * 1.225 * speed**2 * CHORD * SPAN * 2 * math.pi * w / speed
    names = list(model.output_names)
    assert out[names.index("force_z_n")] == pytest.approx(lift, rel=2e-3)
    assert out[names.index("moment_x_nm")] == pytest.approx(lift * SPAN / 2, rel=2e-3)
    assert out[names.index("moment_y_nm")] == pytest.approx(lift * 0.1 * CHORD, rel=2e-3)


def test_platform_wing_inertial_loads_in_vacuum():
    # Nearly no air: under a sustained root acceleration the balance carries the d'Alembert loads
    # of the whole wing, F_z = -m a_z, M_x = -m y_cm a_z, M_y = -I_theta theta'' (static gain
    # D - C A^-1 B: the modes have settled into their quasi-static deflection).
    config = _stiff_config(density=1e-9)
    model = platform_wing(build_parts(config))
    inputs = list(model.input_names)
    u = np.zeros(len(inputs))
    u[inputs.index("heave_acc_m_s2")] = 2.0
    u[inputs.index("pitch_acc_rad_s2")] = 3.0
    y = (model.d - model.c @ np.linalg.solve(model.a, model.b)) @ u
    names = list(model.output_names)
    mass = MU * SPAN
    assert y[names.index("force_z_n")] == pytest.approx(-mass * 2.0, rel=1e-6)
    assert y[names.index("moment_x_nm")] == pytest.approx(-mass * SPAN / 2 * 2.0, rel=1e-6)
    assert y[names.index("moment_y_nm")] == pytest.approx(-3e-4 * SPAN * 3.0, rel=1e-6)


def test_clamped_peak_root_bending_moment_exceeds_free_flight(thesis_parts):
    # Thesis chapter 1: a clamped model does not see the free-flight boundary condition and
    # overestimates the gust loads.
    dt = 1e-3
    times = np.arange(2000) * dt
    gust = GustField(
        GustConfig(kind="one_minus_cosine", amplitude_m_s=0.3, gradient_m=1.0, start_s=0.1), 20.0
    )
    w_wing = gust.sample(times)
    w_tail = gust.sample(times, thesis_parts.tail.gust_offset_m)
    clamped = discretize(clamped_wing(thesis_parts), dt, "foh")
    free = discretize(free_flight(thesis_parts), dt, "foh")
    mx_clamped = simulate(clamped, w_wing[:, None])[:, clamped.output_names.index("moment_x_nm")]
    mx_free = simulate(free, np.column_stack([w_wing, w_tail]))[
        :, free.output_names.index("moment_x_nm")
    ]
    ratio = np.max(np.abs(mx_clamped)) / np.max(np.abs(mx_free))
    assert ratio == pytest.approx(_rigid_plunge_bending_ratio(thesis_parts, gust), rel=0.2), ratio


def _rigid_plunge_bending_ratio(parts, gust: GustField) -> float:
    """Clamped over free-flight peak root bending moment of a rigid wing, by hand.

    Quasi-steady lift L = q S a (w - zdot) / V on a half aircraft of mass m in plunge only
    (m zddot = L); the clamped wing feels L_c = q S a w / V. With lift and wing mass both centred
    at mid-span, the free wing's root moment is (s/2) (L - m_w zddot) = (s/2) L (1 - m_w / m)
    (inertia relief). The model adds the Kuessner lift build-up, the wing's flexibility, pitch
    and the tail (measured 2.70 against this estimate's 3.0).
    """
    config = parts.config
    speed, rho = config.flight.speed_m_s, config.aero.density_kg_m3
    area = config.wing.span_m * config.wing.chord_m
    gain = 0.5 * rho * speed**2 * area * config.aero.lift_slope_per_rad() / speed
    m_wing = float(parts.wing_rigid_mass[0, 0])
    m = m_wing + parts.rest.mass_kg
    dt = 1e-4
    times = np.arange(round(1.0 / dt)) * dt
    w = gust.sample(times)
    zdot, free_peak = 0.0, 0.0
    for w_k in w:  # explicit Euler, dt = 0.1 ms against a plunge time constant of 0.1 s
        lift = gain * (w_k - zdot)
        free_peak = max(free_peak, abs(lift))
        zdot += dt * lift / m
    return float(gain * np.max(np.abs(w)) / (free_peak * (1 - m_wing / m)))


def test_uniform_wing_divergence_speed_matches_strip_theory():
    # Torsional divergence of a uniform clamped wing in strip theory:
    # q_D = (pi/2)^2 GJ / (e c a0 L^2), e the distance of the aerodynamic centre ahead of the
    # elastic axis (Bisplinghoff, Ashley and Halfman, sec. 8-2; Hodges and Pierce eq 3.53).
    from sim_core.studies.flutter import flutter_analysis, parse_speeds

    base = _stiff_config()
    wing = stiff_uniform_wing(stiffness_scale=1.0)
    config = dataclasses.replace(
        base, wing=wing, structure=dataclasses.replace(base.structure, n_modes=6)
    )
    result = flutter_analysis(config, parse_speeds("40:60:2"))
    q_d = (math.pi / 2) ** 2 * 10.0 / (0.1 * CHORD * CHORD * 2 * math.pi * SPAN**2)
    assert result.divergence_speed_m_s == pytest.approx(math.sqrt(2 * q_d / 1.225), rel=2e-3)
