"""Beam finite elements against closed-form solutions of uniform cantilevers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.structure.beam_config import beam_config_from_mapping
from sim_core.structure.fem import RX, RY, RZ, UX, UZ, build_beam, static_response
from sim_core.structure.modal import mass_properties, modal_analysis
from tests.conftest import uniform_beam

L, EI, EI_LAG, GJ, MU, I_THETA = 1.0, 100.0, 2000.0, 50.0, 2.0, 1e-3


@pytest.fixture(scope="module")
def model():
    return build_beam(beam_config_from_mapping(uniform_beam()))


def test_tip_force_deflection_is_pl3_over_3ei(model):
    tip = model.n_nodes - 1
    w = static_response(model, tip, np.array([0, 0, 1.0, 0, 0, 0]))[tip]
    expected = L**3 / (3 * EI)
    assert w[UZ] == pytest.approx(expected, rel=1e-9), f"tip u_z {w[UZ]} m vs PL^3/3EI {expected} m"
    slope = L**2 / (2 * EI)  # PL^2/2EI, with theta_x = du_z/dy
    assert w[RX] == pytest.approx(slope, rel=1e-9), f"tip slope {w[RX]} vs {slope}"


def test_tip_moment_bending_in_both_planes(model):
    tip = model.n_nodes - 1
    flap = static_response(model, tip, np.array([0, 0, 0, 1.0, 0, 0]))[tip]
    assert flap[UZ] == pytest.approx(L**2 / (2 * EI), rel=1e-9)
    assert flap[RX] == pytest.approx(L / EI, rel=1e-9)
    lag = static_response(model, tip, np.array([0, 0, 0, 0, 0, 1.0]))[tip]
    # Right-hand rule about +Z moves a +Y beam's tip towards -X.
    assert lag[UX] == pytest.approx(-(L**2) / (2 * EI_LAG), rel=1e-9)
    assert lag[RZ] == pytest.approx(L / EI_LAG, rel=1e-9)


def test_torsion_tip_twist_is_tl_over_gj(model):
    tip = model.n_nodes - 1
    twist = static_response(model, tip, np.array([0, 0, 0, 0, 1.0, 0]))[tip][RY]
    assert twist == pytest.approx(L / GJ, rel=1e-9), f"tip twist {twist} rad vs TL/GJ {L / GJ}"


def test_uniform_cantilever_bending_frequencies(model):
    modes = modal_analysis(model, 6)
    flap = modes.frequencies_hz[np.array(modes.kinds) == "flap"]
    lag = modes.frequencies_hz[np.array(modes.kinds) == "lag"]
    # beta_n L of a clamped-free beam: 1.875104, 4.694091 (Blevins, Formulas for natural frequency)
    for beta_l, f in zip((1.875104, 4.694091), flap, strict=False):
        expected = beta_l**2 * math.sqrt(EI / (MU * L**4)) / (2 * math.pi)
        assert f == pytest.approx(expected, rel=1e-4), f"flap mode {f} Hz vs {expected} Hz"
    expected_lag = 1.875104**2 * math.sqrt(EI_LAG / (MU * L**4)) / (2 * math.pi)
    assert lag[0] == pytest.approx(expected_lag, rel=1e-4)


def test_uniform_torsion_frequency():
    beam = uniform_beam(gj=5.0, torsional_inertia=1e-2)
    modes = modal_analysis(build_beam(beam_config_from_mapping(beam)), 4)
    torsion = modes.frequencies_hz[list(modes.kinds).index("torsion")]
    expected = (math.pi / (2 * L)) * math.sqrt(5.0 / 1e-2) / (2 * math.pi)
    assert torsion == pytest.approx(expected, rel=1e-3), f"torsion {torsion} Hz vs {expected} Hz"


def test_mass_offset_moves_the_centre_of_mass_aft():
    beam = uniform_beam(elastic_axis=0.3, mass_axis=0.45, chord_m=0.2)
    props = mass_properties(build_beam(beam_config_from_mapping(beam)))
    assert props.mass_kg == pytest.approx(MU * L, rel=1e-12)
    assert props.centre_of_mass_m[0] == pytest.approx(0.15 * 0.2, rel=1e-9), "x_cm = (x_m - x_ea)"
    assert props.centre_of_mass_m[1] == pytest.approx(L / 2, rel=1e-9)
    # I_xx about the CM of a slender rod: mu L^3 / 12 (rotary inertia per length is zero here)
    assert props.inertia_about_cm_kg_m2[0, 0] == pytest.approx(MU * L**3 / 12, rel=1e-9)


def test_mass_offset_couples_bending_and_torsion():
    coupled = modal_analysis(
        build_beam(beam_config_from_mapping(uniform_beam(mass_axis=0.5, gj=5.0))), 3
    )
    fractions = coupled.energy_fractions  # flap, lag, torsion, axial
    assert np.any((fractions[:, 0] > 0.01) & (fractions[:, 2] > 0.01)), "no flap-torsion coupling"
