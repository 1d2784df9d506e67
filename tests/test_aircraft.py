"""The rest of the aircraft and its tail, against a hand calculation of the rigid aircraft.

The hand model is the textbook short-period approximation at constant airspeed (Etkin and Reid,
*Dynamics of Flight*, ch. 6): a rigid half aircraft in heave and pitch, quasi-steady lift
L = q S a alpha on the wing (at its quarter chord) and the tail (with the downwash
eps = (d eps / d alpha) alpha and the tail's pitch-rate angle l_t q / V), masses and positions
of Table 3.8 summed here from the config, not by the code. The model under test is the free
flight of a very stiff uniform wing on the thesis aircraft, with unsteady strip theory (Wagner
lag, apparent mass) and a lagged downwash: the hand model is its quasi-steady limit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.model.assembly import build_parts, free_flight
from sim_core.run_config import load_run_config, with_changes
from tests.test_assembly import CHORD, MU, SPAN, stiff_uniform_wing

SPEED = 20.0
RHO = 1.225


X_CG_MM = 150.0
"""The batteries moved forward (``aircraft.x_cg_mm``) for a clearly oscillatory short period."""


def _config():
    base = dataclasses.replace(load_run_config(), wing=stiff_uniform_wing())
    return with_changes(
        base,
        aero={"lift_slope": "two_pi", "n_strips": 20, "density_kg_m3": RHO},
        structure={"n_modes": 2},
        flight={"speed_m_s": SPEED},
        aircraft={"x_cg_mm": X_CG_MM},
    )


def _components(config) -> list[tuple[float, float]]:
    """(mass, x from the nose) of Table 3.8's components, the adjustable ones shifted together so
    that the complete aircraft (with the table's 2.0 kg wing at its station) has its CG at
    ``x_cg_mm`` (section 3.3.2)."""
    air = config.aircraft
    total = sum(c.mass_kg for c in air.components) + air.wing_table_mass_kg
    moment = sum(c.mass_kg * c.x_m for c in air.components) + air.wing_table_mass_kg * air.wing_x_m
    movable = sum(c.mass_kg for c in air.components if c.adjustable)
    shift = (X_CG_MM / 1000 * total - moment) / movable
    return [(c.mass_kg, c.x_m + (shift if c.adjustable else 0.0)) for c in air.components]


def _hand_model(config) -> tuple[np.ndarray, float]:
    """(short-period eigenvalues, static margin in chords) of the rigid half aircraft by hand."""
    air = config.aircraft
    x_ref = air.wing_x_m  # the wing root's elastic axis (35 % chord)
    rest = [(0.5 * mass, x) for mass, x in _components(config)]  # half aircraft
    wing_mass = MU * SPAN
    masses = [*rest, (wing_mass, x_ref)]  # the uniform wing's mass axis is its elastic axis
    m = sum(mi for mi, _ in masses)
    x_cg = sum(mi * xi for mi, xi in masses) / m - x_ref  # aft of the reference
    i_cg = sum(mi * (xi - x_ref - x_cg) ** 2 for mi, xi in masses) + 3e-4 * SPAN
    q = 0.5 * RHO * SPEED**2
    a_w, s_w, x_w = 2 * math.pi, SPAN * CHORD, -0.1 * CHORD  # quarter chord ahead of the EA
    tail = air.tail
    a_t, s_t, l_t = tail.lift_slope_per_rad, 0.5 * tail.area_m2, tail.ac_x_m - x_ref
    de = tail.downwash_gradient
    # generalised forces on (z, theta) from (z, theta, zdot, thetadot), alpha = theta - zdot / V
    wing = q * s_w * a_w * np.array([0.0, 1.0, -1.0 / SPEED, -x_w / SPEED])
    tail_lift = q * s_t * a_t * np.array([0.0, 1 - de, -(1 - de) / SPEED, l_t / SPEED])
    forces = np.vstack([wing + tail_lift, -x_w * wing - l_t * tail_lift])
    mass = np.array([[m, -m * x_cg], [-m * x_cg, i_cg + m * x_cg**2]])
    a = np.zeros((4, 4))
    a[0:2, 2:4] = np.eye(2)
    a[2:4] = np.linalg.solve(mass, forces)
    lam = np.linalg.eigvals(a)
    short = lam[lam.imag > 1e-6]
    # neutral point: where the lift's moment derivative vanishes (wing at x_w, tail at l_t)
    lift_w, lift_t = s_w * a_w, s_t * a_t * (1 - de)
    x_np = (lift_w * x_w + lift_t * l_t) / (lift_w + lift_t)
    return short, (x_np - x_cg) / CHORD


def test_short_period_and_static_margin_of_the_stiff_wing_aircraft():
    config = _config()
    (short,), margin = _hand_model(config)
    assert margin > 0.5, f"static margin {margin:.3f} c by hand with the CG at {X_CG_MM} mm"
    lam = np.linalg.eigvals(free_flight(build_parts(config)).a)
    osc = lam[(lam.imag > 1e-6) & (np.abs(lam) < 5 * abs(short))]
    model = osc[np.argmin(np.abs(osc - short))]
    # quasi-steady against unsteady aerodynamics: at the short period's reduced frequency
    # k = omega b / V (about 0.1) Theodorsen's C(0.1) = 0.832 - 0.172i, and the apparent mass and
    # the downwash lag add their share (measured: 4 % on |lambda|, 8 % on Re); doubling the
    # rest's pitch inertia or the tail's lift moves them by 20 % and more
    assert abs(model) == pytest.approx(abs(short), rel=0.06), (
        f"short period |lambda| {abs(model):.2f} 1/s, by hand {abs(short):.2f} 1/s"
    )
    assert model.real == pytest.approx(short.real, rel=0.12), (
        f"short period Re {model.real:.2f} 1/s, by hand {short.real:.2f} 1/s"
    )


def test_rest_of_aircraft_by_hand_from_table_3_8():
    # half of the components (the wing excluded), about the wing root: mass, CG, pitch inertia of
    # point masses about their CG
    from sim_core.model.aircraft import rest_of_aircraft

    config = _config()
    half = [(0.5 * mass, x) for mass, x in _components(config)]
    mass = sum(m for m, _ in half)
    x_cg = sum(m * x for m, x in half) / mass
    inertia = sum(m * (x - x_cg) ** 2 for m, x in half)
    rest = rest_of_aircraft(config.aircraft)
    assert rest.mass_kg == pytest.approx(mass, rel=1e-12)
    assert rest.cg_aft_of_reference_m == pytest.approx(x_cg - config.aircraft.wing_x_m, rel=1e-12)
    assert rest.pitch_inertia_about_cg_kg_m2 == pytest.approx(inertia, rel=1e-12)


def test_tail_lift_by_hand():
    # L_t = q (S_t / 2) a_t (theta + ...): per unit pitch, lift and its moment -l_t L_t
    from sim_core.model.aircraft import tail_model

    air = _config().aircraft
    tail = tail_model(air, SPEED, RHO, wing_ac_x_m=air.wing_x_m - 0.02, wing_le_x_m=0.18)
    l_t = air.tail.ac_x_m - air.wing_x_m
    gain = 0.5 * RHO * SPEED**2 * 0.5 * air.tail.area_m2 * air.tail.lift_slope_per_rad
    np.testing.assert_allclose(tail.stiffness[:, 1], [gain, -l_t * gain], rtol=1e-12)
    np.testing.assert_allclose(tail.damping[:, 1], [gain * l_t / SPEED, -gain * l_t**2 / SPEED])
    # the downwash lags the wing's angle of attack by tau = (x_t - x_ac,w) / V and settles at
    # (d eps / d alpha) theta
    tau = (air.tail.ac_x_m - (air.wing_x_m - 0.02)) / SPEED
    assert tail.lag_rate == pytest.approx(-1 / tau, rel=1e-12)
    steady = -tail.lag_q[1] / tail.lag_rate
    assert steady == pytest.approx(air.tail.downwash_gradient, rel=1e-12)
    # gusts: the tail feels w_t / V, the downwash follows the wing's gust angle w_w / V, and the
    # tail's gust is referenced from the wing's leading edge (0.18 m here)
    np.testing.assert_allclose(tail.gust_tail, [gain / SPEED, -l_t * gain / SPEED], rtol=1e-12)
    assert tail.lag_gust_wing == pytest.approx(air.tail.downwash_gradient / (tau * SPEED))
    np.testing.assert_allclose(tail.lag_q, [0.0, air.tail.downwash_gradient / tau], rtol=1e-12)
    np.testing.assert_allclose(tail.lag_qdot, [-air.tail.downwash_gradient / tau / SPEED, 0.0])
    assert tail.gust_offset_m == pytest.approx(air.tail.ac_x_m - 0.18, rel=1e-12)
    assert tail.tail_arm_m == pytest.approx(l_t, rel=1e-12)


def test_complete_aircraft_cg_and_the_checks_of_the_aircraft_config():
    import dataclasses as dc

    from sim_core.errors import ConfigError
    from sim_core.model.aircraft import rest_of_aircraft, tail_model

    table = load_run_config().aircraft
    # Table 3.8 as it is (x_cg_mm null): 287.75 mm (sim_core/data/default_run.yaml, thesis 3.3.2)
    assert rest_of_aircraft(table).x_cg_complete_m == pytest.approx(0.28775, abs=1e-5)
    placed = _config().aircraft  # batteries moved: the complete aircraft's CG is x_cg_mm
    assert rest_of_aircraft(placed).x_cg_complete_m == pytest.approx(X_CG_MM / 1000, rel=1e-12)
    fixed = tuple(dc.replace(c, adjustable=False) for c in table.components)
    with pytest.raises(ConfigError, match="x_cg_mm: set, but no component is marked adjustable"):
        dc.replace(table, components=fixed, x_cg_mm=271.0)
    weightless = tuple(dc.replace(c, mass_kg=0.0) for c in table.components)
    with pytest.raises(ConfigError, match="total mass is zero"):
        rest_of_aircraft(dc.replace(table, components=weightless))
    with pytest.raises(ConfigError, match=r"speed_m_s = 0\.0: expected a number > 0"):
        tail_model(table, 0.0, RHO, wing_ac_x_m=0.23, wing_le_x_m=0.18)
    tail_model(table, 0.5, RHO, wing_ac_x_m=0.23, wing_le_x_m=0.18)  # any speed above 0
    with pytest.raises(ConfigError, match=r"tail\.ac_x_m: expected the tail aft"):
        tail_model(table, SPEED, RHO, wing_ac_x_m=table.tail.ac_x_m, wing_le_x_m=0.18)
