"""V-g analysis of wings: branches followed by eigenvector correlation, a literature flutter case
(the Goland wing), the thesis wing's in-plane mode, the divergence root."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.run_config import load_run_config, with_changes
from sim_core.structure.beam_config import beam_config_from_mapping
from sim_core.studies.flutter import flutter_analysis, parse_speeds, track


def test_track_follows_each_mode_through_a_frequency_crossing():
    # Two uncoupled oscillators whose frequencies cross at u = 1 (omega 1 + u and 3 - u) with
    # damping ratios 0.01 and 0.2: followed branches keep their damping; sorting by frequency at
    # each speed would swap them at the crossing.
    def a_of(u: float) -> np.ndarray:
        a = np.zeros((4, 4))
        for k, (omega, zeta) in enumerate(((1.0 + u, 0.01), (3.0 - u, 0.2))):
            i = 2 * k
            a[i, i + 1] = 1.0
            a[i + 1, i] = -(omega**2)
            a[i + 1, i + 1] = -2 * zeta * omega
        return a

    speeds = np.linspace(0.0, 2.0, 21)
    lam, _ = track([a_of(u) for u in speeds])
    upper = lam[:, lam[0].imag > 0]
    zeta = -upper.real / np.abs(upper)
    for j in range(2):
        assert np.ptp(zeta[:, j]) < 1e-9, f"branch {j}: damping ratio varies {zeta[:, j]}"
    assert sorted(np.round(zeta[0], 6)) == [0.01, 0.2]


def _goland_config(**structure: object):
    # Goland wing (Goland 1945; data as in Patil, Hodges and Cesnik, J. Aircraft 38(1), 2001):
    # semi-span 6.096 m, chord 1.8288 m, elastic axis 33 % and mass centre 43 % of chord,
    # 35.71 kg/m, 8.64 kg m about the elastic axis, EI 9.77e6 N m^2, GJ 0.987e6 N m^2.
    wing = beam_config_from_mapping(
        {
            "name": "goland",
            "chord_m": 1.8288,
            "elastic_axis_chord": 0.33,
            "mass_axis_chord": 0.43,
            "element_size_m": 6.096 / 20,
            "segments": [
                {
                    "length_m": 6.096,
                    "ei_flap_nm2": 9.77e6,
                    "ei_lag_nm2": 9.77e8,
                    "gj_nm2": 0.987e6,
                    "mass_per_length_kg_m": 35.71,
                    "torsional_inertia_kg_m": 8.64 - 35.71 * (0.1 * 1.8288) ** 2,
                }
            ],
        }
    )
    base = dataclasses.replace(load_run_config(), wing=wing)
    return with_changes(
        base,
        aero={"lift_slope": "two_pi", "n_strips": 20, "density_kg_m3": 1.225},
        structure={"n_modes": 6, "damping_ratio": 0.0, **structure},
    )


@pytest.fixture(scope="module")
def goland():
    return flutter_analysis(_goland_config(), parse_speeds("120:270:10"))


def test_goland_wing_flutter_speed_and_frequency(goland):
    # Strip theory with Theodorsen aerodynamics, sea level, no structural damping: flutter at
    # 137 m/s and 70.7 rad/s (Goland; Patil et al. 2001 Table 2: 135.6 m/s, 70.2 rad/s).
    assert goland.flutter_speed_m_s == pytest.approx(137.0, rel=0.03), (
        f"Goland flutter {goland.flutter_speed_m_s} m/s, literature 137 m/s (+-3 %)"
    )
    omega = 2 * math.pi * goland.flutter_frequency_hz
    assert omega == pytest.approx(70.7, rel=0.04), (
        f"Goland flutter frequency {omega:.2f} rad/s, literature 70.7 rad/s (+-4 %)"
    )
    # the branch that crossed is the first torsion mode (97 rad/s in vacuo), not the undamped
    # in-plane mode beside it (Re(lambda) = 0 at every speed with zero structural damping)
    assert goland.flutter_branch is not None and goland.flutter_branch.startswith("mode 2 ")


def test_goland_wing_damping_sign_and_divergence_root(goland):
    speeds = goland.speeds_m_s
    crossed = next(b for b in goland.branches if b.label == goland.flutter_branch)
    below, above = speeds < goland.flutter_speed_m_s, speeds > goland.flutter_speed_m_s
    # g = -Re/|lambda| is positive (decaying) below flutter and negative above it
    assert np.all(crossed.damping_ratio[below] > 0) and np.all(crossed.damping_ratio[above] < 0)
    for branch in goland.branches:
        assert np.all(branch.damping_ratio[below] > -1e-9), f"{branch.label} unstable below V_F"
    # Torsional divergence of the uniform wing in strip theory (Hodges and Pierce eq 3.53):
    # q_D = (pi/2)^2 GJ / (e c a L^2), e = (0.33 - 0.25) c; 252 m/s.
    q_d = (math.pi / 2) ** 2 * 0.987e6 / (0.08 * 1.8288**2 * 2 * math.pi * 6.096**2)
    u_d = math.sqrt(2 * q_d / 1.225)
    assert goland.divergence_speed_m_s == pytest.approx(u_d, rel=5e-3)
    root = goland.divergence_root
    assert root is not None
    assert np.all(root.eigenvalues.imag == 0)
    assert np.all(np.sign(root.eigenvalues.real) == np.where(speeds < u_d, -1, 1))


def test_thesis_wing_branches_are_its_modes_and_the_in_plane_mode_keeps_its_damping():
    # The lag (in-plane) mode carries no aerodynamic load in strip theory: its branch keeps the
    # structural damping ratio and the in-vacuo frequency at every speed (thesis Table 4.21:
    # 63.6 Hz), however other branches cross it in frequency. Sorting eigenvalues by frequency
    # at each speed would hand its column to another mode where they cross.
    config = load_run_config()
    result = flutter_analysis(config, parse_speeds("5:110:3"))
    labels = [b.label for b in result.branches]
    assert [label.split(" (")[0] for label in labels] == [f"mode {k}" for k in range(1, 6)]
    lag = [b for b in result.branches if "(lag," in b.label]
    assert len(lag) == 1, labels
    zeta = config.structure.damping_ratio
    np.testing.assert_allclose(lag[0].damping_ratio, zeta, atol=1e-9)
    assert lag[0].frequencies_hz == pytest.approx(63.6, rel=2e-3)
