r"""One assembly, four cuts: clamped wing, platform-mounted wing, numerical substructure,
free flight.

Parts (built once by :func:`build_parts`): the clamped beam's first ``n_modes`` modes
:math:`\Phi` (mass-normalised, frequencies :math:`\Omega`, modal damping :math:`\zeta`), the root
rigid-body motions :math:`R = [r_z, r_\theta]` (heave along Z, pitch about Y through the root node),
strips on the beam (:mod:`sim_core.aero.strip`) with their DOFs :math:`q_s = T u`, and the rest of
the half aircraft (:mod:`sim_core.model.aircraft`).

The wing moves as :math:`u = R q_r + \Phi \eta` (Craig-Bampton with a statically determinate root:
the constraint modes are the rigid-body motions), :math:`\xi = (q_r, \eta)`,
:math:`\Xi = [R, \Phi]`:

.. math::

    \bar M \ddot\xi + \bar C \dot\xi + \bar K \xi = \bar E x + \bar G w_{g,w} + \begin{bmatrix}
    f_r \\ 0 \end{bmatrix}, \qquad \dot x = A_x x + B_q T\Xi\xi + B_{\dot q} T\Xi\dot\xi
    + B_w w_{g,w},

:math:`\bar M = \Xi^T M \Xi - \Xi^T T^T M_a T \Xi`, :math:`\bar C = \mathrm{diag}(0, 2\zeta\Omega)
- \Xi^T T^T C_a T \Xi`, :math:`\bar K = \mathrm{diag}(0, \Omega^2) - \Xi^T T^T K_a T\Xi`, with
:math:`f_r` the support reaction on the wing. The balance wrench (load of the wing on the balance,
about the root node, balance axes) is the resultant of aerodynamic and d'Alembert loads,
:math:`W = R_6^T (T^T F_a - M \Xi \ddot\xi)`, where :math:`R_6` are the six rigid-body motions
about the root; its (F_z, M_y) part equals :math:`-f_r`.

* clamped wing: :math:`q_r = 0`; input the gust; outputs W and the tip deflection and twist;
* platform-mounted wing: inputs :math:`q_r, \dot q_r, \ddot q_r` and the gust; same outputs;
* numerical substructure: the rest of the aircraft with its tail,
  :math:`(M_f + M_c)\ddot q_r = Q_t + W_{z,\theta} + M_c \ddot q_{r,meas}`, where
  :math:`M_c = R^T M R` (the wing's rigid-body mass) if inertia compensation is on, else 0;
* free flight: the wing with :math:`q_r` free, the rest of the aircraft and its tail added to the
  root block. Coupling the second and third through an ideal platform is exactly the fourth.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sim_core.aero.stall import ALPHA_PREFIX, LIFT_PREFIX, StallLaw
from sim_core.aero.strip import Strip, StripAeroModel, strip_model
from sim_core.errors import ConfigError, ModelError
from sim_core.model.aircraft import RigidBody, TailModel, rest_of_aircraft, tail_model
from sim_core.model.statespace import StateSpace
from sim_core.structure.beam_config import BeamConfig
from sim_core.structure.fem import N_DOF_PER_NODE, RX, RY, UZ, BeamModel, build_beam, hermite
from sim_core.structure.modal import Modes, modal_analysis, rigid_body_vectors

if TYPE_CHECKING:  # the run config sits above the parts it assembles
    from sim_core.run_config import RunConfig

FloatArray = NDArray[np.float64]

MOTION = ("heave_m", "pitch_rad")
RATES = ("heave_rate_m_s", "pitch_rate_rad_s")
ACCELERATIONS = ("heave_acc_m_s2", "pitch_acc_rad_s2")
WRENCH = ("force_x_n", "force_y_n", "force_z_n", "moment_x_nm", "moment_y_nm", "moment_z_nm")
TIP = ("tip_uz_m", "tip_twist_rad")
GUST_WING = "gust_wing_m_s"
GUST_TAIL = "gust_tail_m_s"
MEASURED_ACC = ("heave_acc_meas_m_s2", "pitch_acc_meas_rad_s2")
ROOT_LOADS = ("force_z_n", "moment_y_nm")
WING_INPUTS = (*MOTION, *RATES, *ACCELERATIONS, GUST_WING)
"""The platform-mounted wing's inputs (:func:`platform_wing`; its stall ports come after)."""


@dataclass(frozen=True)
class Parts:
    """Everything the four cuts are made of, at one airspeed."""

    config: RunConfig
    beam: BeamModel
    modes: Modes
    basis: FloatArray
    """(n_full, 2 + n_modes) = [r_z, r_theta, Phi]."""
    rigid6: FloatArray
    strip_dofs: FloatArray
    """T, (2 n_strips, n_full)."""
    strip_gust_x_m: FloatArray
    aero: StripAeroModel
    rest: RigidBody
    tail: TailModel
    stall: StallLaw | None = None
    """The strips' stall (a specimen's, :mod:`sim_core.aero.stall`); None: linear lift."""

    @property
    def n_modes(self) -> int:
        return self.modes.n_modes

    @property
    def wing_rigid_mass(self) -> FloatArray:
        r = self.basis[:, :2]
        return r.T @ self.beam.mass @ r


def _strips(beam: BeamModel, config: RunConfig) -> tuple[list[Strip], FloatArray]:
    """Equal-width strips along the span and T mapping full DOFs to strip (z, theta)."""
    n = config.aero.n_strips
    span = beam.config.span_m
    edges = np.linspace(0.0, span, n + 1)
    slope = config.aero.lift_slope_per_rad()
    t = np.zeros((2 * n, beam.stiffness.shape[0]))
    strips = []
    for i in range(n):
        y = 0.5 * (edges[i] + edges[i + 1])
        e = int(np.clip(np.searchsorted(beam.node_y_m, y, side="right") - 1, 0, beam.n_nodes - 2))
        length = float(beam.node_y_m[e + 1] - beam.node_y_m[e])
        xi = (y - beam.node_y_m[e]) / length
        n_w, _ = hermite(xi, length)
        base = N_DOF_PER_NODE * e
        for k, dof in enumerate((base + UZ, base + RX, base + 6 + UZ, base + 6 + RX)):
            t[2 * i, dof] = n_w[k]
        t[2 * i + 1, base + RY] = 1.0 - xi
        t[2 * i + 1, base + 6 + RY] = xi
        segment = int(beam.element_segment[e])
        ea_m, _ = beam.config.axis_offsets_m(segment)
        b = 0.5 * beam.config.chord_m
        strips.append(
            Strip(
                semichord_m=b,
                span_m=float(edges[i + 1] - edges[i]),
                elastic_axis=(ea_m - b) / b,
                lift_slope_per_rad=slope,
            )
        )
    return strips, t


@functools.lru_cache(maxsize=8)
def _structure(wing: BeamConfig, n_modes: int) -> tuple[BeamModel, Modes]:
    """The beam and its modes, built once per wing (configs are frozen and hashable)."""
    beam = build_beam(wing)
    return beam, modal_analysis(beam, n_modes)


def build_parts(config: RunConfig, speed_m_s: float | None = None) -> Parts:
    """Build the parts at ``speed_m_s`` (default: the config's flight speed)."""
    speed = config.flight.speed_m_s if speed_m_s is None else speed_m_s
    if not speed > 0:
        raise ConfigError(f"speed_m_s = {speed!r}: expected a number > 0 (m/s)")
    beam, modes = _structure(config.wing, config.structure.n_modes)
    phi = np.zeros((beam.stiffness.shape[0], modes.n_modes))
    phi[beam.free] = modes.shapes_free
    rigid6 = rigid_body_vectors(beam)
    basis = np.hstack([rigid6[:, [2, 4]], phi])  # heave (translation Z), pitch (rotation Y)
    strips, t = _strips(beam, config)
    aero = strip_model(strips, speed, config.aero.density_kg_m3)
    chord = config.wing.chord_m
    ea_root, _ = config.wing.axis_offsets_m(0)
    wing_le = config.aircraft.wing_x_m - ea_root
    tail = tail_model(
        config.aircraft,
        speed,
        config.aero.density_kg_m3,
        wing_ac_x_m=wing_le + 0.25 * chord,
        wing_le_x_m=wing_le,
    )
    return Parts(
        config=config,
        beam=beam,
        modes=modes,
        basis=basis,
        rigid6=rigid6,
        strip_dofs=t,
        strip_gust_x_m=np.zeros(len(strips)),
        aero=aero,
        rest=rest_of_aircraft(config.aircraft),
        tail=tail,
    )


@dataclass(frozen=True)
class _Wing:
    """Second-order wing matrices in xi = (q_r, eta) and the lag-state equations."""

    m: FloatArray
    c: FloatArray
    k: FloatArray
    e: FloatArray
    g: FloatArray
    ax: FloatArray
    bq: FloatArray
    bqd: FloatArray
    bw: FloatArray
    w_xi_dd: FloatArray
    w_xi_d: FloatArray
    w_xi: FloatArray
    w_x: FloatArray
    w_g: FloatArray
    tip: FloatArray
    alpha_xi: FloatArray
    """Effective angles of attack of the strips (n_strips rows) per xi, xi', lag state, gust."""
    alpha_xi_d: FloatArray
    alpha_x: FloatArray
    alpha_g: FloatArray
    lift_xi: FloatArray
    """Generalised forces (xi rows) and wrench (6 rows) of the strips' lift changes."""
    lift_w: FloatArray


def _wing(parts: Parts) -> _Wing:
    beam, aero, t = parts.beam, parts.aero, parts.strip_dofs
    basis = parts.basis
    n = parts.n_modes
    omega = 2 * np.pi * parts.modes.frequencies_hz
    zeta = parts.config.structure.damping_ratio
    t_xi = t @ basis
    ones = np.ones(aero.n_strips)
    m_s = basis.T @ beam.mass @ basis
    k_s = np.zeros((2 + n, 2 + n))
    k_s[2:, 2:] = np.diag(omega**2)
    c_s = np.zeros_like(k_s)
    c_s[2:, 2:] = np.diag(2 * zeta * omega)
    r6t = parts.rigid6.T @ t.T  # wrench rows of the strip loads
    tip_node = beam.n_nodes - 1
    tip = np.zeros((2, 2 + n))
    tip[0, 2:] = basis[N_DOF_PER_NODE * tip_node + UZ, 2:]
    tip[1, 2:] = basis[N_DOF_PER_NODE * tip_node + RY, 2:]
    per_speed = 1.0 / aero.speed_m_s if aero.speed_m_s > 0 else 0.0  # still air: no angle
    return _Wing(
        m=m_s - t_xi.T @ aero.mass @ t_xi,
        c=c_s - t_xi.T @ aero.damping @ t_xi,
        k=k_s - t_xi.T @ aero.stiffness @ t_xi,
        e=t_xi.T @ aero.lag_output,
        g=t_xi.T @ aero.gust_feedthrough @ ones,
        ax=aero.state_matrix,
        bq=aero.state_input_q @ t_xi,
        bqd=aero.state_input_qdot @ t_xi,
        bw=aero.state_input_gust @ ones,
        w_xi_dd=r6t @ aero.mass @ t_xi - parts.rigid6.T @ beam.mass @ basis,
        w_xi_d=r6t @ aero.damping @ t_xi,
        w_xi=r6t @ aero.stiffness @ t_xi,
        w_x=r6t @ aero.lag_output,
        w_g=r6t @ aero.gust_feedthrough @ ones,
        tip=tip,
        alpha_xi=aero.effective_downwash_q @ t_xi * per_speed,
        alpha_xi_d=aero.effective_downwash_qdot @ t_xi * per_speed,
        alpha_x=aero.effective_downwash_lag * per_speed,
        alpha_g=aero.effective_downwash_gust @ ones * per_speed,
        lift_xi=t_xi.T @ aero.lift_input,
        lift_w=r6t @ aero.lift_input,
    )


def _names(prefix: str, count: int) -> tuple[str, ...]:
    return tuple(f"{prefix}{i + 1}" for i in range(count))


def stall_names(parts: Parts) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The stall ports of a cut (:mod:`sim_core.aero.stall`): lift-change inputs, effective-angle
    outputs, one per strip."""
    n = parts.aero.n_strips
    return _names(LIFT_PREFIX, n), _names(ALPHA_PREFIX, n)


def platform_wing(parts: Parts, *, stall_ports: bool = False) -> StateSpace:
    """Cut 2: root heave/pitch (and rates, accelerations) and the gust in; wrench and tip out.
    With ``stall_ports`` the strips' lift changes join the inputs and their effective angles of
    attack the outputs (:class:`sim_core.aero.stall.StallStepper`)."""
    w = _wing(parts)
    n, nx = parts.n_modes, w.ax.shape[0]
    r, e = slice(0, 2), slice(2, 2 + n)
    m_inv = np.linalg.inv(w.m[e, e])
    # eta'' = H_eta eta + H_etad eta' + H_x x + H_q q + H_qd q' + H_qdd q'' + H_g w
    h = {
        "eta": -m_inv @ w.k[e, e],
        "etad": -m_inv @ w.c[e, e],
        "x": m_inv @ w.e[e],
        "q": -m_inv @ w.k[e, r],
        "qd": -m_inv @ w.c[e, r],
        "qdd": -m_inv @ w.m[e, r],
        "g": m_inv @ w.g[e],
    }
    size = 2 * n + nx
    a = np.zeros((size, size))
    b = np.zeros((size, 7))
    ie, ied, ix = slice(0, n), slice(n, 2 * n), slice(2 * n, size)
    a[ie, ied] = np.eye(n)
    a[ied, ie], a[ied, ied], a[ied, ix] = h["eta"], h["etad"], h["x"]
    b[ied, 0:2], b[ied, 2:4], b[ied, 4:6], b[ied, 6] = h["q"], h["qd"], h["qdd"], h["g"]
    a[ix, ie], a[ix, ied], a[ix, ix] = w.bq[:, e], w.bqd[:, e], w.ax
    b[ix, 0:2], b[ix, 2:4], b[ix, 6] = w.bq[:, r], w.bqd[:, r], w.bw
    # Outputs: W = Wdd xi'' + Wd xi' + Wq xi + Wx x + Wg w, with eta'' substituted.
    c = np.zeros((8, size))
    d = np.zeros((8, 7))
    wdd_e = w.w_xi_dd[:, e]
    c[:6, ie] = w.w_xi[:, e] + wdd_e @ h["eta"]
    c[:6, ied] = w.w_xi_d[:, e] + wdd_e @ h["etad"]
    c[:6, ix] = w.w_x + wdd_e @ h["x"]
    d[:6, 0:2] = w.w_xi[:, r] + wdd_e @ h["q"]
    d[:6, 2:4] = w.w_xi_d[:, r] + wdd_e @ h["qd"]
    d[:6, 4:6] = w.w_xi_dd[:, r] + wdd_e @ h["qdd"]
    d[:6, 6] = w.w_g + wdd_e @ h["g"]
    c[6:, ie] = w.tip[:, e]
    inputs: tuple[str, ...] = WING_INPUTS
    outputs: tuple[str, ...] = (*WRENCH, *TIP)
    if stall_ports:
        lifts, alphas = stall_names(parts)
        inputs, outputs = (*inputs, *lifts), (*outputs, *alphas)
        h_lift = m_inv @ w.lift_xi[e]
        b = np.hstack([b, np.zeros((size, len(lifts)))])
        b[ied, 7:] = h_lift
        d = np.hstack([d, np.zeros((8, len(lifts)))])
        d[:6, 7:] = w.lift_w + wdd_e @ h_lift
        c_alpha = np.zeros((len(alphas), size))
        c_alpha[:, ie], c_alpha[:, ied], c_alpha[:, ix] = (
            w.alpha_xi[:, e],
            w.alpha_xi_d[:, e],
            w.alpha_x,
        )
        d_alpha = np.zeros((len(alphas), b.shape[1]))
        d_alpha[:, 0:2], d_alpha[:, 2:4], d_alpha[:, 6] = (
            w.alpha_xi[:, r],
            w.alpha_xi_d[:, r],
            w.alpha_g,
        )
        c, d = np.vstack([c, c_alpha]), np.vstack([d, d_alpha])
    return StateSpace(
        a,
        b,
        c,
        d,
        input_names=inputs,
        output_names=outputs,
        state_names=(*_names("eta", n), *_names("eta_rate", n), *parts.aero.state_names),
        metadata=_meta(parts, "platform_wing"),
    )


def clamped_wing(parts: Parts) -> StateSpace:
    """Cut 1: the root fixed; gust in, wrench (root loads) and tip out."""
    model = platform_wing(parts).select(inputs=[GUST_WING])
    return dataclasses.replace(model, metadata=_meta(parts, "clamped_wing"))


def instantaneous_wing_mass(parts: Parts) -> FloatArray:
    """The part of the wing's root reaction that follows the root acceleration instantly: the
    rigid-body mass less the retained modes' share (the residual mass), plus the apparent mass,
    i.e. minus the platform-mounted wing's feedthrough from (heave, pitch) acceleration to
    (F_z, M_y). This is the inertia a delayed loop cannot carry through the balance."""
    wing = platform_wing(parts)
    rows = wing.output_index(ROOT_LOADS)
    cols = wing.input_index(ACCELERATIONS)
    return -wing.d[np.ix_(rows, cols)]


def numerical_substructure(parts: Parts, *, inertia_compensation: bool | None = None) -> StateSpace:
    """Cut 3: the rest of the aircraft and its tail, driven by the measured root loads."""
    comp = (
        parts.config.model.inertia_compensation
        if inertia_compensation is None
        else inertia_compensation
    )
    tail = parts.tail
    m_c = instantaneous_wing_mass(parts) if comp else np.zeros((2, 2))
    m_inv = np.linalg.inv(parts.rest.mass_matrix() + m_c)
    # q'' = m_inv (K_t q + C_t q' + E_t eps + G_t w_t + W + M_c q''_meas)
    a = np.zeros((5, 5))
    b = np.zeros((5, 6))  # inputs: F_z, M_y, acc_meas (2), gust wing, gust tail
    a[0:2, 2:4] = np.eye(2)
    a[2:4, 0:2] = m_inv @ tail.stiffness
    a[2:4, 2:4] = m_inv @ tail.damping
    a[2:4, 4] = m_inv @ tail.downwash_output
    b[2:4, 0:2] = m_inv
    b[2:4, 2:4] = m_inv @ m_c
    b[2:4, 5] = m_inv @ tail.gust_tail
    a[4, 0:2], a[4, 2:4], a[4, 4] = tail.lag_q, tail.lag_qdot, tail.lag_rate
    b[4, 4] = tail.lag_gust_wing
    c = np.vstack([np.eye(4, 5), a[2:4]])
    d = np.vstack([np.zeros((4, 6)), b[2:4]])
    return StateSpace(
        a,
        b,
        c,
        d,
        input_names=(*ROOT_LOADS, *MEASURED_ACC, GUST_WING, GUST_TAIL),
        output_names=(*MOTION, *RATES, *ACCELERATIONS),
        state_names=("heave", "pitch", "heave_rate", "pitch_rate", "downwash"),
        metadata={**_meta(parts, "numerical_substructure"), "inertia_compensation": comp},
    )


def _free_flight_outputs(
    w: _Wing, a: FloatArray, b: FloatArray, nxi: int
) -> tuple[FloatArray, FloatArray]:
    """Output matrices of the free-flight system ``(a, b)`` (states ``q, q', lags``, ``nxi``
    generalised coordinates): root motion ``q_r, q_r', q_r''``, wrench, tip; the accelerations
    and the wrench's inertial part come from the rows of ``q''``."""
    nx = w.ax.shape[0]
    nl, size = nx + 1, a.shape[0]
    iq, iqd, ix = slice(0, nxi), slice(nxi, 2 * nxi), slice(2 * nxi, size)
    acc = a[iqd], b[iqd]
    c_out = np.zeros((14, size))
    d_out = np.zeros((14, b.shape[1]))
    c_out[0:2, 0:2] = np.eye(2)
    c_out[2:4, nxi : nxi + 2] = np.eye(2)
    c_out[4:6], d_out[4:6] = acc[0][:2], acc[1][:2]
    wrench_x = np.zeros((6, nl))
    wrench_x[:, :nx] = w.w_x
    c_out[6:12, iq] = w.w_xi + w.w_xi_dd @ acc[0][:, iq]
    c_out[6:12, iqd] = w.w_xi_d + w.w_xi_dd @ acc[0][:, iqd]
    c_out[6:12, ix] = wrench_x + w.w_xi_dd @ acc[0][:, ix]
    d_out[6:12] = w.w_xi_dd @ acc[1]
    d_out[6:12, 0] += w.w_g
    c_out[12:14, iq] = w.tip
    return c_out, d_out


def _aircraft_lags(
    w: _Wing, tail: TailModel, nxi: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The aerodynamic lag states of the wing's strips and the tail's downwash: how they follow
    the generalised coordinates and their rates, and their own dynamics."""
    nx = w.ax.shape[0]
    nl = nx + 1
    lag_q = np.zeros((nl, nxi))
    lag_qd = np.zeros((nl, nxi))
    lag_q[:nx], lag_qd[:nx] = w.bq, w.bqd
    lag_q[nx, :2], lag_qd[nx, :2] = tail.lag_q, tail.lag_qdot
    a_lag = np.zeros((nl, nl))
    a_lag[:nx, :nx] = w.ax
    a_lag[nx, nx] = tail.lag_rate
    return lag_q, lag_qd, a_lag


def free_flight(
    parts: Parts, *, root_load_inputs: bool = False, stall_ports: bool = False
) -> StateSpace:
    """Cut 4: wing, rest of the aircraft and tail as one system; gusts in; motion, wrench, tip
    out. With ``root_load_inputs`` the root loads (F_z, M_y) join the inputs as an extra load on
    the rest of the aircraft at the root (what a wing differing from the model adds); with
    ``stall_ports`` the strips' lift changes join the inputs (last) and their effective angles of
    attack the outputs (:class:`sim_core.aero.stall.StallStepper`)."""
    w = _wing(parts)
    tail = parts.tail
    n, nx = parts.n_modes, w.ax.shape[0]
    nxi = 2 + n
    m = w.m.copy()
    c = w.c.copy()
    k = w.k.copy()
    m[:2, :2] += parts.rest.mass_matrix()
    c[:2, :2] -= tail.damping
    k[:2, :2] -= tail.stiffness
    e_all = np.zeros((nxi, nx + 1))
    e_all[:, :nx] = w.e
    e_all[:2, nx] = tail.downwash_output
    g = np.zeros((nxi, 2))
    g[:, 0] = w.g
    g[:2, 1] = tail.gust_tail
    m_inv = np.linalg.inv(m)
    nl = nx + 1
    size = 2 * nxi + nl
    inputs: tuple[str, ...] = (GUST_WING, GUST_TAIL)
    if root_load_inputs:
        inputs = (*inputs, *ROOT_LOADS)
    lifts, alphas = stall_names(parts) if stall_ports else ((), ())
    inputs = (*inputs, *lifts)
    a = np.zeros((size, size))
    b = np.zeros((size, len(inputs)))
    iq, iqd, ix = slice(0, nxi), slice(nxi, 2 * nxi), slice(2 * nxi, size)
    a[iq, iqd] = np.eye(nxi)
    a[iqd, iq], a[iqd, iqd], a[iqd, ix] = -m_inv @ k, -m_inv @ c, m_inv @ e_all
    b[iqd, :2] = m_inv @ g
    if root_load_inputs:
        b[iqd, 2:4] = m_inv[:, :2]
    first_lift = len(inputs) - len(lifts)
    if stall_ports:
        b[iqd, first_lift:] = m_inv @ w.lift_xi
    a[ix, iq], a[ix, iqd], a[ix, ix] = _aircraft_lags(w, tail, nxi)
    b[2 * nxi : 2 * nxi + nx, 0] = w.bw
    b[2 * nxi + nx, 0] = tail.lag_gust_wing
    c_out, d_out = _free_flight_outputs(w, a, b, nxi)
    if stall_ports:
        d_out[6:12, first_lift:] += w.lift_w  # the lift changes' own share of the wrench
        c_alpha = np.zeros((len(alphas), size))
        c_alpha[:, iq], c_alpha[:, iqd] = w.alpha_xi, w.alpha_xi_d
        c_alpha[:, 2 * nxi : 2 * nxi + nx] = w.alpha_x
        d_alpha = np.zeros((len(alphas), len(inputs)))
        d_alpha[:, 0] = w.alpha_g
        c_out, d_out = np.vstack([c_out, c_alpha]), np.vstack([d_out, d_alpha])
    return StateSpace(
        a,
        b,
        c_out,
        d_out,
        input_names=inputs,
        output_names=(*MOTION, *RATES, *ACCELERATIONS, *WRENCH, *TIP, *alphas),
        state_names=(
            *MOTION,
            *_names("eta", n),
            *RATES,
            *_names("eta_rate", n),
            *parts.aero.state_names,
            "downwash",
        ),
        metadata=_meta(parts, "free_flight"),
    )


def _meta(parts: Parts, kind: str) -> dict[str, object]:
    return {
        "kind": kind,
        "speed_m_s": float(parts.aero.speed_m_s),
        "density_kg_m3": float(parts.aero.density_kg_m3),
        "n_modes": parts.n_modes,
        "n_strips": parts.aero.n_strips,
        "wing": parts.config.wing.name,
        "tail_gust_offset_m": float(parts.tail.gust_offset_m),
    }


def check_step(parts: Parts, period_s: float, *, samples_per_period: float = 10.0) -> None:
    """Refuse a step too coarse for the fastest retained mode (fewer than 10 steps per period)."""
    f_max = float(np.max(parts.modes.frequencies_hz))
    if period_s * f_max * samples_per_period > 1.0 + 1e-12:
        raise ModelError(
            f"step {period_s:g} s is too coarse for the fastest retained mode ({f_max:.2f} Hz): "
            f"expected at most {1.0 / (samples_per_period * f_max):.3g} s "
            f"({samples_per_period:g} steps per period); lower structure.n_modes or the step"
        )
