"""The specimen's stall (sim_core.aero.stall, sim_core.model.stall_stepper) against thin-aerofoil
and lifting-strip references: the effective angle of a pitched strip is its pitch, the strips'
lift per radian adds up to the wing's lift curve, a wing pitched far beyond its stall carries the
plateau lift, and below the stall the specimen is the linear model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.aero.stall import StallLaw
from sim_core.aero.strip import Strip, strip_model
from sim_core.errors import ConfigError, ModelError
from sim_core.model.assembly import build_parts, free_flight, platform_wing
from sim_core.model.stall_stepper import cut_stepper, run_stepper
from sim_core.run_config import load_run_config, with_changes
from sim_core.studies.simulation import freeflight_reference

RHO, U = 1.225, 20.0


@pytest.fixture(scope="module")
def config():
    return load_run_config()


@pytest.mark.parametrize("elastic_axis", [-0.4, 0.0, 0.3])
def test_the_effective_angle_of_a_strip_held_at_a_pitch_is_that_pitch(elastic_axis):
    """Lags settled (x' = 0), the circulatory lift is the quasi-steady thin-aerofoil lift: the
    effective angle is the geometric one, whatever the elastic axis."""
    strip = Strip(semichord_m=0.06, span_m=0.1, elastic_axis=elastic_axis, lift_slope_per_rad=5.0)
    aero = strip_model([strip], U, RHO)
    theta = 0.03
    q, zero = np.array([0.0, theta]), np.zeros(2)
    states = np.linalg.solve(aero.state_matrix, -aero.state_input_q @ q)  # x' = 0
    alpha = aero.effective_angle(q, zero, states, np.zeros(1))
    assert alpha == pytest.approx([theta], rel=1e-12)
    # and the lift it answers is thin-aerofoil theory's, 1/2 rho U^2 (2 b) dy c_la theta
    lift = aero.loads(q, zero, zero, states, np.zeros(1))[0]
    assert aero.lift_per_rad[0] * alpha[0] == pytest.approx(lift, rel=1e-12)
    assert lift == pytest.approx(0.5 * RHO * U**2 * 0.12 * 0.1 * 5.0 * theta, rel=1e-12)


def test_a_sharp_edged_gust_builds_the_effective_angle_as_kuessner():
    """A strip at rest in a sharp-edged gust w_g: alpha_e (t) = psi(s) w_g / U, Kuessner's
    function of the distance s = U t / b travelled in semichords (R.T. Jones' fit)."""
    strip = Strip(semichord_m=0.05, span_m=0.1)
    aero = strip_model([strip], U, RHO)
    w_g, dt = 0.4, 1e-5
    states = np.zeros(aero.n_states)
    zero = np.zeros(2)
    for _ in range(round(0.01 / dt)):  # 0.01 s, s = 4 semichords; exact exponential steps
        rate = aero.state_matrix.diagonal()
        forced = aero.state_input_gust[:, 0] * w_g
        states = states * np.exp(rate * dt) + forced / rate * np.expm1(rate * dt)
    s = U * 0.01 / 0.05
    psi = 1.0 - 0.5 * math.exp(-0.13 * s) - 0.5 * math.exp(-s)
    alpha = aero.effective_angle(zero, zero, states, np.array([w_g]))
    assert alpha[0] == pytest.approx(psi * w_g / U, rel=1e-9)


def test_the_strips_lift_per_radian_adds_up_to_the_wings_lift_curve(config):
    parts = build_parts(config)
    wing = config.wing
    expected = 0.5 * config.aero.density_kg_m3 * config.flight.speed_m_s**2
    expected *= wing.chord_m * wing.span_m * config.aero.lift_slope_per_rad()
    assert parts.aero.lift_per_rad.sum() == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("cut", [platform_wing, free_flight], ids=["platform_wing", "free_flight"])
def test_the_stall_ports_leave_the_linear_cut_as_it_is(config, cut):
    parts = build_parts(config)
    linear, ported = cut(parts), cut(parts, stall_ports=True)
    m, p = len(linear.input_names), len(linear.output_names)
    assert ported.input_names[:m] == linear.input_names
    assert ported.output_names[:p] == linear.output_names
    np.testing.assert_array_equal(ported.a, linear.a)
    np.testing.assert_array_equal(ported.b[:, :m], linear.b)
    np.testing.assert_array_equal(ported.c[:p], linear.c)
    np.testing.assert_array_equal(ported.d[:p, :m], linear.d)


def test_the_steady_lift_of_the_effective_angles_is_the_root_force(config):
    """At steady pitch the root's vertical force is the strips' circulatory lift, sum L'_i
    alpha_i: the effective-angle rows and the wrench rows are one model."""
    parts = build_parts(config)
    wing = platform_wing(parts, stall_ports=True)
    gain = wing.c @ np.linalg.solve(-wing.a, wing.b) + wing.d
    u = np.zeros(len(wing.input_names))
    u[wing.input_index(["pitch_rad"])[0]] = 0.01
    y = gain @ u
    alphas = [i for i, name in enumerate(wing.output_names) if name.startswith("alpha_e")]
    force = y[wing.output_index(["force_z_n"])[0]]
    assert parts.aero.lift_per_rad @ y[alphas] == pytest.approx(force, rel=1e-9)
    # 1 N more lift on every strip: the root carries it, plus the circulatory lift of the
    # angles the twist it causes adds (an aeroelastic wing: more than the 1 N per strip)
    lifts = [i for i, name in enumerate(wing.input_names) if name.startswith("stall_lift")]
    u[:] = 0.0
    u[lifts] = 1.0
    y = gain @ u
    force = y[wing.output_index(["force_z_n"])[0]]
    assert force == pytest.approx(len(lifts) + parts.aero.lift_per_rad @ y[alphas], rel=1e-9)
    assert force > len(lifts)


def _pitched(parts, degrees: float, seconds: float = 3.0) -> tuple[np.ndarray, object]:
    """The platform-mounted wing ramped to ``degrees`` of pitch over 1 s, then held."""
    dt = parts.config.loop.period_s
    t = np.arange(int(seconds / dt)) * dt
    theta = math.radians(degrees) * np.clip(t, 0.0, 1.0)
    u = np.zeros((t.size, 7))
    u[:, 1] = theta
    u[:, 3] = np.where(t < 1.0, math.radians(degrees), 0.0)
    stepper = cut_stepper(parts, platform_wing, dt)
    return run_stepper(stepper, u), stepper


@pytest.mark.parametrize("stall_deg", [6.0, 8.0, 12.0])
def test_a_wing_pitched_far_beyond_its_stall_carries_the_plateau_lift(config, stall_deg):
    """Every strip beyond its stall, lift on the plateau: the root force is
    1/2 rho U^2 S c_la alpha_s whatever the wing's twist (structural damping 0.5: settled)."""
    damped = with_changes(config, structure={"damping_ratio": 0.5})
    law = StallLaw(math.radians(stall_deg))
    parts = dataclasses.replace(build_parts(damped), stall=law)
    out, stepper = _pitched(parts, 2.5 * stall_deg)
    force = out[-1, stepper.model.output_index(["force_z_n"])[0]]
    plateau = 0.5 * RHO * config.flight.speed_m_s**2 * config.wing.chord_m * config.wing.span_m
    plateau *= config.aero.lift_slope_per_rad() * math.radians(stall_deg)
    assert force == pytest.approx(plateau, rel=1e-6)
    linear = build_parts(damped).aero.lift_per_rad.sum() * math.radians(2.5 * stall_deg)
    assert force < 0.5 * linear  # the linear wing would carry more than twice as much


def test_below_its_stall_the_specimen_flies_as_the_linear_model(config):
    """The default gust reaches about 0.7 deg: a stall at 30 deg is never met, and the free
    flight stepped with it closed is the linear one (to round-off)."""
    linear = freeflight_reference(config)
    stalled = freeflight_reference(with_changes(config, specimen={"stall_angle_deg": 30.0}))
    assert stalled.summary["stalled_s"] == 0.0
    assert 0.3 < stalled.summary["peak_angle_of_attack_deg"] < 2.0
    for name in ("heave_m", "pitch_rad", "moment_x_nm", "tip_uz_m"):
        peak = np.max(np.abs(linear.columns[name]))
        np.testing.assert_allclose(
            stalled.columns[name], linear.columns[name], rtol=0, atol=1e-10 * peak
        )


def test_a_trimmed_wing_that_stalls_in_the_gust_loses_root_moment(config):
    """Trimmed 0.5 deg under a stall at 8 deg, the gust takes strips beyond it: the lift and the
    root moment peak lower than the linear wing's, the heave far lower."""
    specimen = {"stall_angle_deg": 8.0, "trim_angle_deg": 7.5}
    linear = freeflight_reference(config)
    stalled = freeflight_reference(with_changes(config, specimen=specimen))
    assert stalled.summary["stalled_s"] > 0.01
    assert stalled.summary["peak_angle_of_attack_deg"] > 8.0
    for name, at_most in (("peak_root_bending_moment_nm", 0.99), ("peak_heave_m", 0.8)):
        assert stalled.summary[name] < at_most * linear.summary[name], name
    # a trim of its own without a stall changes nothing: the perturbations are linear
    trimmed_only = with_changes(config, specimen={**specimen, "stall_angle_deg": 40.0})
    assert freeflight_reference(trimmed_only).summary["stalled_s"] == 0.0


@pytest.mark.parametrize(
    ("alpha", "slope", "expected"),
    [(0.1, 0.0, 0.1), (0.3, 0.0, 0.2), (-0.3, 0.0, -0.2), (0.3, 0.5, 0.25), (-0.4, 0.25, -0.25)],
)
def test_the_lift_curve_is_linear_to_the_stall_then_follows_its_post_stall_slope(
    alpha, slope, expected
):
    law = StallLaw(angle_rad=0.2, post_stall_slope=slope)
    assert float(law.lift_curve(np.array(alpha))) == pytest.approx(expected, rel=1e-12)


def test_no_lift_change_at_the_trim_and_below_the_stall():
    law = StallLaw(angle_rad=0.14, trim_angle_rad=0.1)
    lift_per_rad = np.array([3.0, 5.0])
    np.testing.assert_array_equal(law.lift_change(np.array([0.0, 0.03]), lift_per_rad), 0.0)
    # 0.06 above the trim is 0.02 beyond the stall, lost on the plateau; 0.3 below the trim
    # is 0.06 beyond the negative stall
    changed = law.lift_change(np.array([0.06, -0.3]), lift_per_rad)
    assert changed == pytest.approx([-3.0 * 0.02, 5.0 * 0.06], rel=1e-12)


def test_bad_stall_settings_are_refused_naming_the_fields(config):
    with pytest.raises(ConfigError, match=r"trim_angle_deg = 9.*stall_angle_deg = 8"):
        with_changes(config, specimen={"stall_angle_deg": 8.0, "trim_angle_deg": 9.0})
    with pytest.raises(ConfigError, match="stall_angle_deg"):
        with_changes(config, specimen={"stall_angle_deg": 0.0})
    with pytest.raises(ModelError, match="post_stall_slope"):
        StallLaw(0.1, post_stall_slope=1.0)


def _stalling_wing(config, trim_deg: float = 7.5):
    law = StallLaw(math.radians(8.0), trim_angle_rad=math.radians(trim_deg))
    return dataclasses.replace(build_parts(config), stall=law)


def _gust_inputs(config, parts) -> np.ndarray:
    from sim_core.studies.simulation import _gusts, _times

    return np.column_stack(_gusts(config, parts, _times(config)))


def test_a_stepper_reset_repeats_its_run_bit_for_bit(config):
    """Lockstep runs are identical run to run: a reset leaves nothing of the last run (its lift
    changes warm-start the next step's iteration)."""
    parts = _stalling_wing(config)
    stepper = cut_stepper(parts, free_flight, config.loop.period_s)
    inputs = _gust_inputs(config, parts)
    first = run_stepper(stepper, inputs)
    fresh = run_stepper(cut_stepper(parts, free_flight, config.loop.period_s), inputs)
    again = run_stepper(stepper, inputs)
    np.testing.assert_array_equal(again, first)
    np.testing.assert_array_equal(fresh, first)
    # what it holds after a step is the step's: the effective angles it output
    alphas = [i for i, n in enumerate(stepper.model.output_names) if n.startswith("alpha_e")]
    np.testing.assert_allclose(stepper.alpha, again[-1, alphas], rtol=0, atol=1e-13)
    stepper.reset()
    assert not stepper.alpha.any() and not stepper.lift.any()


def test_without_a_stall_the_cut_stepper_is_the_linear_cut_with_a_first_order_hold(config):
    from sim_core.model.statespace import discretize, simulate_lifted

    parts = build_parts(config)
    inputs = _gust_inputs(config, parts)
    stepped = run_stepper(cut_stepper(parts, free_flight, config.loop.period_s), inputs)
    lifted = simulate_lifted(discretize(free_flight(parts), config.loop.period_s, "foh"), inputs)
    np.testing.assert_allclose(stepped, lifted, rtol=0, atol=1e-12 * np.max(np.abs(lifted)))


def test_an_iteration_that_cannot_converge_stops_the_run_instead_of_stepping_on(config):
    """A lift a million times the wing's makes the fixed point no contraction: the step says
    the state diverged (False), and a run of it is refused naming the step."""
    from sim_core.model.stall_stepper import StallStepper
    from sim_core.model.statespace import discretize

    parts = _stalling_wing(config, trim_deg=7.9)
    model = discretize(free_flight(parts, stall_ports=True), config.loop.period_s, "foh")
    assert parts.stall is not None
    stepper = StallStepper(model, parts.stall, 1e6 * parts.aero.lift_per_rad)
    with pytest.raises(ModelError, match=r"non-finite at step \d+: the model diverged"):
        run_stepper(stepper, _gust_inputs(config, parts))


def test_a_cut_without_its_stall_ports_is_refused(config):
    from sim_core.model.stall_stepper import StallStepper
    from sim_core.model.statespace import discretize

    parts = _stalling_wing(config)
    linear = discretize(platform_wing(parts), config.loop.period_s, "foh")
    with pytest.raises(ModelError, match="expected 15 stall_lift inputs last and 15 alpha_e"):
        StallStepper(linear, StallLaw(0.1), parts.aero.lift_per_rad)
    ported = discretize(platform_wing(parts, stall_ports=True), config.loop.period_s, "foh")
    without_angles = dataclasses.replace(
        ported, c=ported.c[:8], d=ported.d[:8], output_names=ported.output_names[:8]
    )
    with pytest.raises(ModelError, match="alpha_e outputs"):
        StallStepper(without_angles, StallLaw(0.1), parts.aero.lift_per_rad)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"angle_rad": 0.0}, r"stall angle = 0.0: expected a number > 0 \(rad\)"),
        ({"angle_rad": float("nan")}, "stall angle = nan"),
        (
            {"angle_rad": 0.1, "trim_angle_rad": -0.1},
            r"trim angle -5.7\d* deg: expected less than the stall angle 5.7\d* deg in "
            r"magnitude \(a wing trimmed beyond its stall does not fly\)",
        ),
        ({"angle_rad": 0.1, "post_stall_slope": -0.1}, "post_stall_slope = -0.1"),
    ],
)
def test_a_stall_law_out_of_its_range_is_refused_saying_what_was_expected(kwargs, message):
    with pytest.raises(ModelError, match=message):
        StallLaw(**kwargs)
