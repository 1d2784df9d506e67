"""Unsteady strip theory: quasi-steady limits, Theodorsen in the frequency domain, indicial
responses in the time domain, assembly on several strips, sign conventions and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from sim_core.aero.strip import Strip, couple_structure, harmonic_load_matrix, strip_model
from sim_core.aero.theodorsen import theodorsen, theodorsen_jones
from sim_core.errors import ConfigError, ModelError

RHO = 1.225
U = 20.0
STRIP = Strip(semichord_m=0.1, span_m=0.05, elastic_axis=-0.3)


def steady_loads(strip: Strip, q: np.ndarray, qdot: np.ndarray, gust: float = 0.0) -> np.ndarray:
    """Loads with the lag states settled (x' = 0) for constant q, q' and w_g."""
    model = strip_model([strip], U, RHO)
    rhs = (
        model.state_input_q @ q
        + model.state_input_qdot @ qdot
        + model.state_input_gust[:, 0] * gust
    )
    x = -np.linalg.solve(model.state_matrix, rhs)
    return model.loads(q, qdot, np.zeros(2), x, np.array([gust]))


@pytest.mark.parametrize("slope", [2 * math.pi, 4.4])
def test_quasi_steady_pitch(slope: float) -> None:
    strip = Strip(semichord_m=0.1, span_m=0.05, elastic_axis=-0.3, lift_slope_per_rad=slope)
    theta = 0.02
    lift, moment = steady_loads(strip, np.array([0.0, theta]), np.zeros(2))
    expected = 0.5 * RHO * U**2 * (2 * 0.1) * slope * theta * 0.05  # q S c_la alpha
    assert lift == pytest.approx(expected, rel=1e-12), "L = rho U^2 b c_la theta dy"
    # lift at the quarter chord, b (1/2 + a) = 0.02 m ahead of the elastic axis: nose up
    assert moment == pytest.approx(0.02 * expected, rel=1e-12)


def test_quasi_steady_heave_rate_and_gust() -> None:
    zdot = 0.3  # climbing: relative wind from above, angle of attack -zdot/U
    lift, _ = steady_loads(STRIP, np.zeros(2), np.array([zdot, 0.0]))
    assert lift == pytest.approx(-2 * math.pi * RHO * U * 0.1 * zdot * 0.05, rel=1e-12)
    w_g = 0.5  # up-gust: angle of attack +w_g/U
    lift, moment = steady_loads(STRIP, np.zeros(2), np.zeros(2), gust=w_g)
    assert lift == pytest.approx(2 * math.pi * RHO * U * 0.1 * w_g * 0.05, rel=1e-12)
    assert moment == pytest.approx(0.1 * 0.2 * lift, rel=1e-12)


def theodorsen_section(
    b: float, a: float, *, rho: float, speed: float, omega: float, c_k: complex, dy: float
) -> np.ndarray:
    """Independent Theodorsen loads (Hodges and Pierce ch. 5), h positive down.

    Returns the 2x2 complex matrix from (h, alpha) amplitudes to (L up, M_EA nose up) per dy.
    """
    s = 1j * omega
    # L = pi rho b^2 (h'' + U a' - b a a'') + 2 pi rho U b C [h' + U alpha + b (1/2 - a) alpha']
    circ = 2 * math.pi * rho * speed * b * c_k
    lift = np.array(
        [
            math.pi * rho * b**2 * s**2 + circ * s,
            math.pi * rho * b**2 * (speed * s - b * a * s**2) + circ * (speed + b * (0.5 - a) * s),
        ]
    )
    # M_1/4 = -pi rho b^3 [h''/2 + U alpha' + b (1/8 - a/2) alpha'']; M_EA = M_1/4 + b(1/2 + a) L
    m_quarter = (
        -math.pi * rho * b**3 * np.array([0.5 * s**2, speed * s + b * (0.125 - 0.5 * a) * s**2])
    )
    moment = m_quarter + b * (0.5 + a) * lift
    return np.vstack([lift, moment]) * dy


@pytest.mark.parametrize("omega", [0.5, 5.0, 40.0, 300.0])
def test_state_space_equals_theodorsen_with_jones_c(omega: float) -> None:
    b, a = STRIP.semichord_m, STRIP.elastic_axis
    k = omega * b / U
    c_jones = 1 - 0.165 / (1 - 0.0455j / k) - 0.335 / (1 - 0.3j / k)
    reference = theodorsen_section(
        b, a, rho=RHO, speed=U, omega=omega, c_k=c_jones, dy=STRIP.span_m
    )
    reference[:, 0] *= -1  # h = -z: the project's heave column is minus Theodorsen's
    motion, _ = strip_model([STRIP], U, RHO).transfer(omega)
    np.testing.assert_allclose(motion, reference, rtol=1e-10, atol=1e-12)
    jones = harmonic_load_matrix([STRIP], U, RHO, omega, theodorsen_jones)
    np.testing.assert_allclose(jones, reference, rtol=1e-10, atol=1e-12)


def test_harmonic_loads_with_exact_theodorsen() -> None:
    omega = 30.0
    c_exact = complex(theodorsen(omega * STRIP.semichord_m / U))
    reference = theodorsen_section(0.1, -0.3, rho=RHO, speed=U, omega=omega, c_k=c_exact, dy=0.05)
    reference[:, 0] *= -1
    np.testing.assert_allclose(harmonic_load_matrix([STRIP], U, RHO, omega), reference, rtol=1e-12)


def test_gust_transfer_is_kuessner_transform() -> None:
    # Q_g(i omega) = c_la rho U b dy [1, e_b] * (s Laplace(psi))(i k) per unit gust amplitude.
    omega = 12.0
    k = omega * 0.1 / U
    kuessner_transform = 1 - 0.5 / (1 - 0.13j / k) - 0.5 / (1 - 1j / k)
    _, gust = strip_model([STRIP], U, RHO).transfer(omega)
    lift = 2 * math.pi * RHO * U * 0.1 * 0.05 * kuessner_transform
    np.testing.assert_allclose(gust[:, 0], [lift, 0.02 * lift], rtol=1e-12)


def simulate_constant_input(model, q, gust, times):
    """Exact response of the lag states from rest to constant q and w_g (q' = q'' = 0)."""
    n = model.n_states
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = model.state_matrix
    aug[:n, n] = model.state_input_q @ q + model.state_input_gust @ gust
    return [
        model.loads(q, np.zeros_like(q), np.zeros_like(q), expm(aug * t)[:n, n], gust)
        for t in times
    ]


def test_pitch_step_follows_wagner_and_gust_step_follows_kuessner() -> None:
    model = strip_model([STRIP], U, RHO)
    s = np.array([0.0, 1.0, 5.0, 20.0, 100.0])
    times = s * STRIP.semichord_m / U
    theta, w_g = 0.01, 0.4
    gain = 2 * math.pi * RHO * U * 0.1 * 0.05
    wagner = 1 - 0.165 * np.exp(-0.0455 * s) - 0.335 * np.exp(-0.3 * s)
    kuessner = 1 - 0.5 * np.exp(-0.13 * s) - 0.5 * np.exp(-s)
    pitch = simulate_constant_input(model, np.array([0.0, theta]), np.zeros(1), times)
    np.testing.assert_allclose([f[0] for f in pitch], gain * U * theta * wagner, rtol=1e-9)
    gust = simulate_constant_input(model, np.zeros(2), np.array([w_g]), times)
    np.testing.assert_allclose([f[0] for f in gust], gain * w_g * kuessner, rtol=1e-9, atol=1e-14)


def test_several_strips_are_block_diagonal() -> None:
    other = Strip(semichord_m=0.07, span_m=0.1, elastic_axis=0.1, lift_slope_per_rad=5.0)
    both = strip_model([STRIP, other], U, RHO)
    one, two = strip_model([STRIP], U, RHO), strip_model([other], U, RHO)
    assert both.n_strips == 2 and both.n_states == 8 and len(both.state_names) == 8
    for name in ("mass", "damping", "stiffness", "lag_output", "gust_feedthrough", "state_matrix"):
        full = getattr(both, name)
        r1, c1 = getattr(one, name).shape
        np.testing.assert_array_equal(full[:r1, :c1], getattr(one, name), err_msg=name)
        np.testing.assert_array_equal(full[r1:, c1:], getattr(two, name), err_msg=name)
        assert not np.any(full[:r1, c1:]) and not np.any(full[r1:, :c1]), name


def test_apparent_mass_is_symmetric_negative_definite() -> None:
    mass = strip_model([STRIP], U, RHO).mass
    np.testing.assert_allclose(mass, mass.T)
    assert np.all(np.linalg.eigvalsh(mass) < 0)
    assert mass[0, 0] == pytest.approx(-math.pi * RHO * 0.1**2 * 0.05)


def test_couple_structure_shapes_and_errors() -> None:
    model = strip_model([STRIP], U, RHO)
    mass, stiffness = np.diag([1.0, 0.01]), np.diag([100.0, 5.0])
    a, b = couple_structure(mass, np.zeros((2, 2)), stiffness, model, np.eye(2))
    assert a.shape == (8, 8) and b.shape == (8, 1)
    with pytest.raises(ModelError, match="expected T"):
        couple_structure(mass, np.zeros((2, 2)), stiffness, model, np.eye(3))


@pytest.mark.parametrize(
    ("speed", "density", "field"),
    [(-5.0, RHO, "speed_m_s"), (0.0, RHO, "speed_m_s"), (U, 0.0, "density_kg_m3")],
)
def test_bad_flow_raises(speed: float, density: float, field: str) -> None:
    with pytest.raises(ConfigError, match=rf"{field} = .*expected a finite number > 0"):
        strip_model([STRIP], speed, density)


def test_bad_strip_raises() -> None:
    with pytest.raises(ConfigError, match=r"semichord_m = -0\.1"):
        Strip(semichord_m=-0.1, span_m=0.05)
    with pytest.raises(ConfigError, match=r"elastic_axis = 1\.5"):
        Strip(semichord_m=0.1, span_m=0.05, elastic_axis=1.5)
    with pytest.raises(ConfigError, match="at least one"):
        strip_model([], U, RHO)
