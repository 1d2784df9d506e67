r"""Unsteady strip theory: linear time-domain loads of 2D aerofoil strips (Theodorsen, Jones).

Each strip is a thin 2D aerofoil section of semichord ``b`` (m) and span width ``dy`` (m) with its
elastic axis (EA) a distance ``a b`` aft of mid-chord (Theodorsen's ``a``, -1 <= a <= 1), in a
stream of speed ``U`` (m/s) and density ``rho`` (kg/m^3), lift-curve slope ``c_la`` (1/rad, 2 pi
for thin-aerofoil theory or a finite-span value).

Project sign convention (used for every input and output here)
--------------------------------------------------------------
* ``z``: heave of the elastic axis, m, positive **up**;
* ``theta``: pitch about the elastic axis, rad, positive **nose up**;
* ``L``: lift, N, positive up; ``M``: moment about the elastic axis, N m, positive nose up;
* ``w_g``: vertical gust velocity, m/s, positive **up** (an up-gust raises the angle of attack),
  taken at the strip's leading edge (the Kuessner function counts from the gust front reaching it).

Theodorsen's plunge ``h`` is positive down, so ``h = -z`` and ``alpha = theta``.

Equations (per unit span; Theodorsen 1935; Bisplinghoff, Ashley and Halfman ch. 5;
Fung ch. 6; Hodges and Pierce, *Introduction to Structural Dynamics and Aeroelasticity*,
2nd ed., ch. 5)
-----------------------------------------------------------------------------------------------
Downwash at the three-quarter chord, the input of the circulation,

.. math:: w = \dot h + U\alpha + b(\tfrac12 - a)\dot\alpha
            = -\dot z + U\theta + b(\tfrac12 - a)\dot\theta .

Non-circulatory (apparent-mass) loads, with the 2D potential-flow value (not scaled by c_la),

.. math::

    L_{nc} &= \pi\rho b^2 (\ddot h + U\dot\alpha - b a \ddot\alpha)
            = \pi\rho b^2 (-\ddot z + U\dot\theta - b a\ddot\theta), \\
    M_{nc} &= \pi\rho b^2 \left[-b a \ddot z - U b(\tfrac12 - a)\dot\theta
              - b^2(\tfrac18 + a^2)\ddot\theta\right].

Circulatory loads act at the quarter chord, ``e_b = b(1/2 + a)`` ahead of the EA. In the frequency
domain :math:`L_c = c_{l\alpha}\rho U b\, C(k)\, w`; in the time domain the Wagner function of
:mod:`sim_core.aero.indicial` with its two lag states (Leishman, *Principles of Helicopter
Aerodynamics*, 2nd ed., ch. 8, indicial methods):

.. math::

    \dot x_j = -\beta_j x_j + w, \quad \beta_j = b_j U/b, \qquad
    L_c = c_{l\alpha}\rho U b \Big[\phi(0) w + \sum_j A_j\beta_j x_j\Big], \qquad M_c = e_b L_c .

Gust penetration (Kuessner function, two more lag states driven by w_g):

.. math::

    \dot x_{g,j} = -\gamma_j x_{g,j} + w_g, \quad \gamma_j = g_j U/b, \qquad
    L_g = c_{l\alpha}\rho U b \Big[\psi(0) w_g + \sum_j G_j\gamma_j x_{g,j}\Big], \qquad
    M_g = e_b L_g.

Quasi-steady limit (slow motion, lag states settled: x_j = w/beta_j) gives
:math:`L = c_{l\alpha}\rho U b\,(U\theta - \dot z + b(\tfrac12-a)\dot\theta)`, i.e.
:math:`L = \tfrac12\rho U^2 (2b) c_{l\alpha}\theta` for a fixed pitch.

Assembly
--------
For n strips the DOFs are interleaved, ``q = (z_1, theta_1, ..., z_n, theta_n)``; the loads
``F = (L_1 dy_1, M_1 dy_1, ...)`` (N, N m) are

.. math::

    F = M_a \ddot q + C_a \dot q + K_a q + E x + G w_g, \qquad
    \dot x = A x + B_q q + B_{\dot q}\dot q + B_w w_g,

with aerodynamic states per strip ``(wagner_1, wagner_2, kuessner_1, kuessner_2)`` (m) and one
gust input per strip. A beam assembler maps its DOFs ``u`` to strip DOFs with ``q = T u`` and
applies ``T^T F`` (see :func:`couple_structure`).

Effective angle of attack (for a nonlinearity of the lift, :mod:`sim_core.aero.stall`)
--------------------------------------------------------------------------------------
The circulatory lift of strip i is :math:`L_{c,i} = c_{l\alpha}\rho U b\, dy\, w_{e,i}` with
the *effective* downwash

.. math:: w_e = \phi(0) w + \sum_j A_j\beta_j x_j + \psi(0) w_g + \sum_j G_j\gamma_j x_{g,j}
          = W_{e,q} q + W_{e,\dot q}\dot q + W_{e,x} x + W_{e,g} w_g,

the downwash the lift has built up to, so :math:`\alpha_e = w_e / U` is the angle of attack the
circulatory lift answers (the geometric angle once the motion is slow). A lift change
:math:`\Delta L_i` (N) at the strip's quarter chord adds :math:`S\,\Delta L` to the strip loads,
with column i of ``S`` equal to ``(1, e_b)`` at the strip's DOFs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_core.aero.indicial import KUESSNER_JONES, WAGNER_JONES, IndicialFunction
from sim_core.aero.theodorsen import theodorsen
from sim_core.config.schema import Validated, param
from sim_core.errors import ConfigError, ModelError

__all__ = [
    "Strip",
    "StripAeroModel",
    "couple_structure",
    "harmonic_load_matrix",
    "strip_model",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
N_DOF_PER_STRIP = 2
"""Strip DOFs (z, theta)."""


@dataclass(frozen=True)
class Strip(Validated):
    """Geometry and lift slope of one aerodynamic strip (a beam element supplies one each)."""

    semichord_m: float = param(description="semichord b (half the chord)", unit="m", gt=0)
    span_m: float = param(description="span width dy of the strip", unit="m", gt=0)
    elastic_axis: float = param(
        0.0,
        description="Theodorsen's a: elastic axis a*b aft of mid-chord (-1: leading edge)",
        ge=-1.0,
        le=1.0,
    )
    lift_slope_per_rad: float = param(
        2.0 * math.pi,
        description="lift-curve slope c_la of the circulatory lift",
        unit="1/rad",
        gt=0,
    )

    @property
    def quarter_chord_arm_m(self) -> float:
        """Distance e_b = b (1/2 + a) of the quarter chord ahead of the elastic axis (m)."""
        return self.semichord_m * (0.5 + self.elastic_axis)


@dataclass(frozen=True)
class StripAeroModel:
    """Linear aerodynamic model of n strips at one airspeed and density (see module docstring).

    Shapes: ``mass``, ``damping``, ``stiffness`` (2n, 2n); ``lag_output`` E (2n, 4n);
    ``gust_feedthrough`` G (2n, n); ``state_matrix`` A (4n, 4n); ``state_input_q`` (4n, 2n);
    ``state_input_qdot`` (4n, 2n); ``state_input_gust`` (4n, n). Units SI; states in m.
    """

    speed_m_s: float
    density_kg_m3: float
    mass: FloatArray
    damping: FloatArray
    stiffness: FloatArray
    lag_output: FloatArray
    gust_feedthrough: FloatArray
    state_matrix: FloatArray
    state_input_q: FloatArray
    state_input_qdot: FloatArray
    state_input_gust: FloatArray
    state_names: tuple[str, ...]
    effective_downwash_q: FloatArray
    """W_e,q (n, 2n): effective downwash of each strip per strip DOF (module doc)."""
    effective_downwash_qdot: FloatArray
    """W_e,q' (n, 2n)."""
    effective_downwash_lag: FloatArray
    """W_e,x (n, 4n): per lag state (1/s)."""
    effective_downwash_gust: FloatArray
    """W_e,g (n, n): per strip gust velocity."""
    lift_input: FloatArray
    """S (2n, n): the strip loads of a lift change at each strip's quarter chord."""
    lift_per_rad: FloatArray
    """(n,) circulatory lift of each strip per radian of effective angle, c_la rho U^2 b dy (N)."""

    @property
    def n_strips(self) -> int:
        """Number of strips n."""
        return self.gust_feedthrough.shape[1]

    @property
    def n_states(self) -> int:
        """Number of aerodynamic lag states (4 per strip with the Jones functions)."""
        return self.state_matrix.shape[0]

    def loads(
        self,
        q: FloatArray,
        qdot: FloatArray,
        qddot: FloatArray,
        states: FloatArray,
        gust_m_s: FloatArray,
    ) -> FloatArray:
        """Strip loads F = M_a q'' + C_a q' + K_a q + E x + G w_g (N, N m, interleaved)."""
        return (
            self.mass @ qddot
            + self.damping @ qdot
            + self.stiffness @ q
            + self.lag_output @ states
            + self.gust_feedthrough @ gust_m_s
        )

    def effective_angle(
        self, q: FloatArray, qdot: FloatArray, states: FloatArray, gust_m_s: FloatArray
    ) -> FloatArray:
        """Effective angle of attack of each strip, alpha_e = w_e / U (rad; module doc)."""
        w_e = (
            self.effective_downwash_q @ q
            + self.effective_downwash_qdot @ qdot
            + self.effective_downwash_lag @ states
            + self.effective_downwash_gust @ gust_m_s
        )
        return np.asarray(w_e / self.speed_m_s, dtype=float)

    def state_derivative(
        self, q: FloatArray, qdot: FloatArray, states: FloatArray, gust_m_s: FloatArray
    ) -> FloatArray:
        """x' = A x + B_q q + B_q' q' + B_w w_g (m/s)."""
        return (
            self.state_matrix @ states
            + self.state_input_q @ q
            + self.state_input_qdot @ qdot
            + self.state_input_gust @ gust_m_s
        )

    def transfer(self, omega_rad_s: float) -> tuple[ComplexArray, ComplexArray]:
        r"""Harmonic load matrices of the state-space model at angular frequency omega (rad/s).

        For :math:`q = \hat q e^{i\omega t}` and :math:`w_g = \hat w e^{i\omega t}`,
        :math:`\hat F = Q(i\omega)\hat q + Q_g(i\omega)\hat w` with
        :math:`Q = -\omega^2 M_a + i\omega C_a + K_a
        + E (i\omega I - A)^{-1}(B_q + i\omega B_{\dot q})` and
        :math:`Q_g = G + E (i\omega I - A)^{-1} B_w`. Returns (Q, Q_g).
        """
        s = 1j * omega_rad_s
        resolvent = np.linalg.inv(s * np.eye(self.n_states) - self.state_matrix)
        motion = -(omega_rad_s**2) * self.mass + s * self.damping + self.stiffness
        motion = motion + self.lag_output @ resolvent @ (
            self.state_input_q + s * self.state_input_qdot
        )
        gust = self.gust_feedthrough + self.lag_output @ resolvent @ self.state_input_gust
        return motion.astype(complex), gust.astype(complex)


def _check_flow(speed_m_s: float, density_kg_m3: float) -> None:
    if not (math.isfinite(speed_m_s) and speed_m_s > 0):
        raise ConfigError(f"speed_m_s = {speed_m_s!r}: expected a finite number > 0 (m/s)")
    if not (math.isfinite(density_kg_m3) and density_kg_m3 > 0):
        raise ConfigError(
            f"density_kg_m3 = {density_kg_m3!r}: expected a finite number > 0 (kg/m^3)"
        )


def _check_strips(strips: Sequence[Strip]) -> None:
    if len(strips) == 0:
        raise ConfigError("strips = []: expected at least one Strip")
    for i, strip in enumerate(strips):
        if not isinstance(strip, Strip):
            raise ConfigError(f"strips[{i}] = {strip!r}: expected a Strip")


def _apparent_mass(
    strip: Strip, speed_m_s: float, density_kg_m3: float
) -> tuple[FloatArray, FloatArray]:
    """Non-circulatory mass and damping matrices of one strip per unit span (project signs)."""
    b, a = strip.semichord_m, strip.elastic_axis
    p = math.pi * density_kg_m3 * b * b
    mass = p * np.array([[-1.0, -b * a], [-b * a, -b * b * (0.125 + a * a)]])
    damping = p * np.array([[0.0, speed_m_s], [0.0, -speed_m_s * b * (0.5 - a)]])
    return mass, damping


def _downwash_rows(strip: Strip, speed_m_s: float) -> tuple[FloatArray, FloatArray]:
    """Rows W_q, W_q' with the 3/4-chord downwash w = W_q q + W_q' q' (m/s)."""
    b, a = strip.semichord_m, strip.elastic_axis
    return np.array([0.0, speed_m_s]), np.array([-1.0, b * (0.5 - a)])


def strip_model(
    strips: Sequence[Strip],
    speed_m_s: float,
    density_kg_m3: float,
    *,
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_JONES,
) -> StripAeroModel:
    """Build the time-domain aerodynamic model of ``strips`` at airspeed U and density rho.

    Parameters
    ----------
    strips
        One :class:`Strip` per aerodynamic strip, in the order of the interleaved DOFs.
    speed_m_s
        Airspeed U (m/s, > 0).
    density_kg_m3
        Air density rho (kg/m^3, > 0).
    wagner, kuessner
        Indicial functions of motion and gust lift growth (default R.T. Jones' fits).

    Raises
    ------
    ConfigError
        Non-positive speed or density, or no strips.
    """
    _check_strips(strips)
    _check_flow(speed_m_s, density_kg_m3)
    n = len(strips)
    nw, ng = wagner.n_states, kuessner.n_states
    ns = nw + ng
    blocks = {
        "mass": np.zeros((2 * n, 2 * n)),
        "damping": np.zeros((2 * n, 2 * n)),
        "stiffness": np.zeros((2 * n, 2 * n)),
        "lag_output": np.zeros((2 * n, ns * n)),
        "gust_feedthrough": np.zeros((2 * n, n)),
        "state_matrix": np.zeros((ns * n, ns * n)),
        "state_input_q": np.zeros((ns * n, 2 * n)),
        "state_input_qdot": np.zeros((ns * n, 2 * n)),
        "state_input_gust": np.zeros((ns * n, n)),
        "effective_downwash_q": np.zeros((n, 2 * n)),
        "effective_downwash_qdot": np.zeros((n, 2 * n)),
        "effective_downwash_lag": np.zeros((n, ns * n)),
        "effective_downwash_gust": np.zeros((n, n)),
        "lift_input": np.zeros((2 * n, n)),
        "lift_per_rad": np.zeros(n),
    }
    names: list[str] = []
    for i, strip in enumerate(strips):
        _fill_strip(blocks, i, strip, speed_m_s, density_kg_m3, wagner=wagner, kuessner=kuessner)
        names += [f"strip{i}.{wagner.name}{j + 1}" for j in range(nw)]
        names += [f"strip{i}.{kuessner.name}{j + 1}" for j in range(ng)]
    return StripAeroModel(
        speed_m_s=float(speed_m_s),
        density_kg_m3=float(density_kg_m3),
        **blocks,
        state_names=tuple(names),
    )


def _fill_strip(
    blocks: dict[str, FloatArray],
    i: int,
    strip: Strip,
    speed_m_s: float,
    density_kg_m3: float,
    *,
    wagner: IndicialFunction,
    kuessner: IndicialFunction,
) -> None:
    """Strip ``i``'s entries of the model's matrices (its two DOFs, its lag states)."""
    nw, ng = wagner.n_states, kuessner.n_states
    ns = nw + ng
    dofs = slice(2 * i, 2 * i + 2)
    wag = slice(ns * i, ns * i + nw)
    kue = slice(ns * i + nw, ns * (i + 1))
    b, dy = strip.semichord_m, strip.span_m
    # Circulatory lift per unit downwash; the column r distributes it to (L, M about the EA).
    gain = strip.lift_slope_per_rad * density_kg_m3 * speed_m_s * b
    r = np.array([1.0, strip.quarter_chord_arm_m]) * dy * gain
    w_q, w_qd = _downwash_rows(strip, speed_m_s)
    m_nc, c_nc = _apparent_mass(strip, speed_m_s, density_kg_m3)
    blocks["mass"][dofs, dofs] = m_nc * dy
    blocks["damping"][dofs, dofs] = c_nc * dy + wagner.initial_value * np.outer(r, w_qd)
    blocks["stiffness"][dofs, dofs] = wagner.initial_value * np.outer(r, w_q)
    beta = np.asarray(wagner.rates) * speed_m_s / b
    gamma = np.asarray(kuessner.rates) * speed_m_s / b
    blocks["lag_output"][dofs, wag] = np.outer(r, np.asarray(wagner.amplitudes) * beta)
    blocks["lag_output"][dofs, kue] = np.outer(r, np.asarray(kuessner.amplitudes) * gamma)
    blocks["gust_feedthrough"][dofs, i] = kuessner.initial_value * r
    blocks["state_matrix"][wag, wag] = np.diag(-beta)
    blocks["state_matrix"][kue, kue] = np.diag(-gamma)
    blocks["state_input_q"][wag, dofs] = w_q
    blocks["state_input_qdot"][wag, dofs] = w_qd
    blocks["state_input_gust"][kue, i] = 1.0
    blocks["effective_downwash_q"][i, dofs] = wagner.initial_value * w_q
    blocks["effective_downwash_qdot"][i, dofs] = wagner.initial_value * w_qd
    blocks["effective_downwash_lag"][i, wag] = np.asarray(wagner.amplitudes) * beta
    blocks["effective_downwash_lag"][i, kue] = np.asarray(kuessner.amplitudes) * gamma
    blocks["effective_downwash_gust"][i, i] = kuessner.initial_value
    blocks["lift_input"][dofs, i] = (1.0, strip.quarter_chord_arm_m)
    blocks["lift_per_rad"][i] = gain * dy * speed_m_s


def harmonic_load_matrix(
    strips: Sequence[Strip],
    speed_m_s: float,
    density_kg_m3: float,
    omega_rad_s: float,
    lift_deficiency: Callable[[ArrayLike], ArrayLike] = theodorsen,
) -> ComplexArray:
    r"""Frequency-domain motion load matrix Q with :math:`\hat F = Q \hat q` (Theodorsen).

    The circulatory lift is :math:`c_{l\alpha}\rho U b\, C(k)\,\hat w` with
    :math:`k = \omega b / U` per strip and ``C = lift_deficiency`` (exact
    :func:`~sim_core.aero.theodorsen.theodorsen` by default, or
    :func:`~sim_core.aero.theodorsen.theodorsen_jones`); the apparent-mass terms are as in the
    time domain. Interleaved (z, theta) DOFs, loads (L dy, M dy), project signs.
    """
    _check_strips(strips)
    _check_flow(speed_m_s, density_kg_m3)
    n = len(strips)
    s = 1j * omega_rad_s
    out = np.zeros((2 * n, 2 * n), dtype=complex)
    for i, strip in enumerate(strips):
        dofs = slice(2 * i, 2 * i + 2)
        b, dy = strip.semichord_m, strip.span_m
        k = omega_rad_s * b / speed_m_s
        c_k = complex(np.asarray(lift_deficiency(k)))
        gain = strip.lift_slope_per_rad * density_kg_m3 * speed_m_s * b * c_k
        r = np.array([1.0, strip.quarter_chord_arm_m]) * dy * gain
        w_q, w_qd = _downwash_rows(strip, speed_m_s)
        m_nc, c_nc = _apparent_mass(strip, speed_m_s, density_kg_m3)
        out[dofs, dofs] = (-(omega_rad_s**2) * m_nc + s * c_nc) * dy + np.outer(r, w_q + s * w_qd)
    return out


def _check_coupling(
    mass: FloatArray,
    damping: FloatArray,
    stiffness: FloatArray,
    aero: StripAeroModel,
    t: FloatArray,
) -> None:
    if (
        t.shape != (aero.mass.shape[0], mass.shape[0])
        or damping.shape != mass.shape
        or (stiffness.shape != mass.shape)
    ):
        raise ModelError(
            f"couple_structure: T {t.shape}, M {mass.shape}, C {damping.shape}, "
            f"K {stiffness.shape}: expected T ({aero.mass.shape[0]}, n_dof) and square "
            "(n_dof, n_dof) matrices"
        )


def couple_structure(
    mass: FloatArray,
    damping: FloatArray,
    stiffness: FloatArray,
    aero: StripAeroModel,
    strip_dofs: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    r"""First-order aeroelastic system of a structure carrying the strips.

    The structure :math:`M\ddot u + C\dot u + K u = T^T F` with strip DOFs :math:`q = T u`
    (``strip_dofs`` T of shape (2n, n_dof)) becomes, with state :math:`X = (u, \dot u, x)`,
    :math:`\dot X = A X + B_g w_g`:

    .. math::

        \bar M \ddot u = -\bar K u - \bar C \dot u + T^T E x + T^T G w_g,\quad
        \bar M = M - T^T M_a T,\ \bar C = C - T^T C_a T,\ \bar K = K - T^T K_a T,

        \dot x = A_a x + B_q T u + B_{\dot q} T \dot u + B_w w_g .

    Returns (A, B_g) of shapes (2 n_dof + n_x, 2 n_dof + n_x) and (2 n_dof + n_x, n).

    Raises
    ------
    ModelError
        Mismatched shapes, or a singular total mass matrix.
    """
    t = np.asarray(strip_dofs, dtype=float)
    n_dof = mass.shape[0]
    _check_coupling(mass, damping, stiffness, aero, t)
    m_bar = mass - t.T @ aero.mass @ t
    c_bar = damping - t.T @ aero.damping @ t
    k_bar = stiffness - t.T @ aero.stiffness @ t
    try:
        m_inv = np.linalg.inv(m_bar)
    except np.linalg.LinAlgError:
        raise ModelError("couple_structure: structural plus apparent mass is singular") from None
    nx = aero.n_states
    size = 2 * n_dof + nx
    a = np.zeros((size, size))
    b = np.zeros((size, aero.n_strips))
    u, ud, x = slice(0, n_dof), slice(n_dof, 2 * n_dof), slice(2 * n_dof, size)
    a[u, ud] = np.eye(n_dof)
    a[ud, u] = -m_inv @ k_bar
    a[ud, ud] = -m_inv @ c_bar
    a[ud, x] = m_inv @ t.T @ aero.lag_output
    a[x, u] = aero.state_input_q @ t
    a[x, ud] = aero.state_input_qdot @ t
    a[x, x] = aero.state_matrix
    b[ud, :] = m_inv @ t.T @ aero.gust_feedthrough
    b[x, :] = aero.state_input_gust
    return a, b
