r"""The model of specimen identification: the platform-mounted wing as a function of factors on
its bending stiffness, torsional stiffness and mass, its modal damping and its lift slope, and its
frequency response from platform motion to root loads.

The factors are those of :func:`sim_core.hybrid.specimen.scaled_wing` on the model's wing: the
beam's stiffness is linear in its sections' EI, EA and GJ and its mass matrix in their mass per
length and inertias, so

.. math:: K(f_b, f_t) = f_b K_B + f_t K_T, \qquad M(f_m) = f_m M_0

exactly, with :math:`K_B` the part of EI (flap, lag) and EA and :math:`K_T` that of GJ (two
beam assemblies give both). A least-squares fit evaluates the model at many factors, and one
full eigenproblem of the beam costs about 0.2 s; so the clamped modes are found in a reduced
(Ritz) basis instead: the lowest modes of the beam at three corners of the factors (nominal,
bending stiffer and torsion softer, the reverse) spanning the shapes a mixture of bending and
torsion stiffness gives, M-orthonormalised. The modes of the retained truncation then agree with
the full eigenproblem's to about 1e-5 in frequency over factors 0.7-1.4 (a test checks it
against :func:`sim_core.model.assembly.build_parts`).

The wing's aerodynamics come from :func:`~sim_core.model.assembly.build_parts` of the run config
at the lift slope asked for; **wind off** (the tunnel's fan stopped, still air) keeps only the
apparent mass of the strips (:func:`still_air`): the circulatory loads and the apparent-mass
damping grow with the airspeed and vanish with it, the air the wing accelerates does not.

The frequency response at ``f`` of the platform-mounted wing
(:func:`~sim_core.model.assembly.platform_wing`, continuous) to a harmonic motion of one axis,
position ``x``, velocity ``j omega x``, acceleration ``-omega^2 x`` (what the platform's measured
state carries), is :math:`G = C (j\omega I - A)^{-1} B_u + D_u`, per root load, times the
balance's first-order low-pass when it has one (``balance.cutoff_hz``:
``alpha / (1 - (1 - alpha) e^{-j omega T})``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from sim_core.hybrid.specimen import scaled_wing, still_air
from sim_core.model.assembly import ACCELERATIONS, MOTION, RATES, Parts, build_parts, platform_wing
from sim_core.model.statespace import StateSpace
from sim_core.run_config import BalanceConfig, RunConfig, with_changes
from sim_core.structure.beam_config import BeamConfig
from sim_core.structure.fem import build_beam
from sim_core.structure.modal import modes_of

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

LOADS = ("force_z_n", "moment_x_nm", "moment_y_nm")
"""The root loads fitted: lift force, root bending moment, root torsion (pitch) moment."""
LOAD_UNITS = ("N", "N m", "N m")
BASIS_CORNER = 1.5
"""The Ritz basis holds the modes at bending x / torsion / this factor and the reverse."""
EXTRA_MODES = 7
"""Modes beyond the retained ones per corner of the basis."""


@dataclass(frozen=True)
class WingParameters:
    """What identification changes on the model's wing (1, 1, 1: the model's own)."""

    bending: float = 1.0
    """Factor on EI (flap and lag) and EA."""
    torsion: float = 1.0
    """Factor on GJ."""
    mass: float = 1.0
    """Factor on the mass per length, rotary and point inertias."""
    damping_ratio: float | None = None
    """Modal damping ratio; None: the run config's ``structure.damping_ratio``."""
    lift_slope_factor: float = 1.0
    """Factor on the run config's lift slope (``aero.lift_slope`` times its factor)."""


class ParametricWing:
    """The model's wing under :class:`WingParameters`, as :class:`Parts` (module docstring).

    ``config``: the run config whose ``wing`` the factors apply to (the model's belief).
    """

    def __init__(self, config: RunConfig) -> None:
        self.config = config
        wing = config.wing
        nominal = build_beam(wing)
        stiffer = build_beam(scaled_wing(wing, bending=2.0))
        self._beam = nominal
        self._k_full = (
            stiffer.stiffness - nominal.stiffness,
            2 * nominal.stiffness - stiffer.stiffness,
        )
        k_bending = stiffer.k_free - nominal.k_free
        k_torsion = nominal.k_free - k_bending
        mass = nominal.m_free
        n = min(config.structure.n_modes + EXTRA_MODES, nominal.free.size)
        vectors = []
        for bending, torsion in (
            (1.0, 1.0),
            (BASIS_CORNER, 1 / BASIS_CORNER),
            (1 / BASIS_CORNER, BASIS_CORNER),
        ):
            _, v = scipy.linalg.eigh(
                bending * k_bending + torsion * k_torsion, mass, subset_by_index=[0, n - 1]
            )
            vectors.append(v)
        v = np.hstack(vectors)
        gram, u = np.linalg.eigh(v.T @ mass @ v)
        keep = gram > 1e-12 * gram.max()
        self._basis = v @ (u[:, keep] / np.sqrt(gram[keep]))  # M-orthonormal
        self._k_reduced = (
            self._basis.T @ k_bending @ self._basis,
            self._basis.T @ k_torsion @ self._basis,
        )
        self._aero: dict[float, Parts] = {}

    def wing(self, p: WingParameters, name: str | None = None) -> BeamConfig:
        """The wing config of ``p`` (what a run's ``wing:`` takes)."""
        return scaled_wing(
            self.config.wing, bending=p.bending, torsion=p.torsion, mass=p.mass, name=name
        )

    def run_config(self, p: WingParameters) -> RunConfig:
        """The run config whose own wing, damping and lift slope are ``p``'s."""
        config = dataclasses.replace(self.config, wing=self.wing(p))
        aero = self.config.aero
        changes: dict[str, dict[str, object]] = {
            "aero": {"lift_slope_factor": aero.lift_slope_factor * p.lift_slope_factor}
        }
        if p.damping_ratio is not None:
            changes["structure"] = {"damping_ratio": p.damping_ratio}
        return with_changes(config, **changes)

    def _aero_parts(self, lift_slope_factor: float) -> Parts:
        """Parts of the model's wing at this lift slope (the strips do not depend on the
        factors of the beam); built once per lift slope."""
        if lift_slope_factor not in self._aero:
            aero = self.config.aero
            config = with_changes(
                self.config,
                aero={"lift_slope_factor": aero.lift_slope_factor * lift_slope_factor},
            )
            if len(self._aero) > 64:
                self._aero.clear()
            self._aero[lift_slope_factor] = build_parts(config)
        return self._aero[lift_slope_factor]

    def parts(self, p: WingParameters, *, wind_on: bool = True) -> Parts:
        """The parts of ``p`` (wind off: :func:`still_air`), modes from the reduced basis."""
        base = self._aero_parts(p.lift_slope_factor)
        n = self.config.structure.n_modes
        k = p.bending * self._k_reduced[0] + p.torsion * self._k_reduced[1]
        eigenvalues, psi = scipy.linalg.eigh(k, subset_by_index=[0, n - 1])
        # M = f_m M_0 and the basis is M_0-orthonormal: mass-normalised shapes scale 1/sqrt(f_m)
        vectors = self._basis @ psi / np.sqrt(p.mass)
        eigenvalues = eigenvalues / p.mass
        beam = dataclasses.replace(
            self._beam,
            config=self.wing(p),
            stiffness=p.bending * self._k_full[0] + p.torsion * self._k_full[1],
            mass=p.mass * self._beam.mass,
        )
        modes = modes_of(beam, eigenvalues, vectors)
        phi = np.zeros((beam.stiffness.shape[0], n))
        phi[beam.free] = modes.shapes_free
        basis = np.hstack([base.basis[:, :2], phi])
        parts = dataclasses.replace(
            base, config=self.run_config(p), beam=beam, modes=modes, basis=basis
        )
        return parts if wind_on else still_air(parts)


def load_response(
    model: StateSpace,
    f_hz: FloatArray,
    axis: int,
    *,
    balance: BalanceConfig | None = None,
    period_s: float | None = None,
    motion: ComplexArray | None = None,
) -> ComplexArray:
    """(n_lines, 3): the continuous platform-mounted wing's :data:`LOADS` per unit position of
    ``axis`` (0 heave in m, 1 pitch in rad) at ``f_hz``, with the balance's low-pass (module
    docstring; ``period_s`` the loop period it runs at). ``motion`` (n_lines, 2): the velocity
    and acceleration per unit position the wing is driven with (default ``j omega`` and
    ``-omega^2``; a record's own measured ratios, :class:`MeasuredResponse.motion_ratios`)."""
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    rate_ratio, acc_ratio = (s, s**2) if motion is None else (motion[:, 0], motion[:, 1])
    b, d = model.b, model.d
    pos, rate, acc = (
        model.input_index([names[axis]])[0] for names in (MOTION, RATES, ACCELERATIONS)
    )
    rows = model.output_index(LOADS)
    b_u = b[:, pos][None, :] + rate_ratio[:, None] * b[:, rate] + acc_ratio[:, None] * b[:, acc]
    d_u = (
        d[rows, pos][None, :]
        + rate_ratio[:, None] * d[rows, rate]
        + acc_ratio[:, None] * d[rows, acc]
    )
    n = model.a.shape[0]
    lhs = s[:, None, None] * np.eye(n)[None] - model.a[None]
    x = np.linalg.solve(lhs, b_u[..., None])[..., 0]
    response = x @ model.c[rows].T + d_u
    if balance is not None and balance.cutoff_hz > 0:
        if period_s is None:
            raise ValueError("a balance low-pass needs the loop period")
        alpha = 1.0 - np.exp(-2 * np.pi * balance.cutoff_hz * period_s)
        response = response * (alpha / (1 - (1 - alpha) * np.exp(-s * period_s)))[:, None]
    return np.asarray(response, dtype=np.complex128)


def wing_response(
    parts: Parts,
    f_hz: FloatArray,
    *,
    balance: BalanceConfig | None = None,
    period_s: float | None = None,
    motion: ComplexArray | None = None,
) -> ComplexArray:
    """(2, n_lines, 3): :func:`load_response` of both axes of ``parts``' platform-mounted wing
    (``motion`` (2, n_lines, 2): each axis's velocity and acceleration per unit position)."""
    model = platform_wing(parts)
    return np.stack(
        [
            load_response(
                model,
                f_hz,
                axis,
                balance=balance,
                period_s=period_s,
                motion=None if motion is None else motion[axis],
            )
            for axis in (0, 1)
        ]
    )
