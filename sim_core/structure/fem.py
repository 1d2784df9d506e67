r"""Euler-Bernoulli 3D beam finite elements along the span, assembled for an equivalent beam wing.

Axes as in the thesis: X chordwise (aft), Y spanwise (root to tip), Z up. Each node carries six
degrees of freedom in the order ``DOF_NAMES`` = (u_x, u_y, u_z, theta_x, theta_y, theta_z), SI
units (m, rad). Rotations follow the right-hand rule, so for a beam along +Y

* flap bending (Y-Z plane): :math:`\theta_x = +\,\partial u_z/\partial y`, stiffness EI_x;
* lag bending (X-Y plane): :math:`\theta_z = -\,\partial u_x/\partial y`, stiffness EI_z;
* torsion: :math:`\theta_y` (positive nose up: a point aft of the axis moves down), stiffness GJ;
* axial: :math:`u_y`, stiffness EA.

Bending uses cubic Hermite shape functions (exact for end loads), torsion and axial linear ones.
Mass matrices are consistent and include rotary inertia per length (flap and lag) and the
inertial flap-torsion coupling of a mass axis lying a distance d aft of the elastic axis: the mass
axis moves by :math:`u_z - d\,\theta_y`, giving the coupling :math:`-m d` and the torsional inertia
about the elastic axis :math:`I_{cg} + m d^2`. Point inertias between nodes are lumped on the two
nodes of their element by linear interpolation weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_core.errors import ConfigError
from sim_core.structure.beam_config import BeamConfig

DOF_NAMES = ("u_x", "u_y", "u_z", "theta_x", "theta_y", "theta_z")
UX, UY, UZ, RX, RY, RZ = range(6)
N_DOF_PER_NODE = 6

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)

# Default axial stiffness when a direct-form section gives none: effectively rigid in the axial
# direction compared with lag bending (axial modes then lie far above any mode of interest).
_AXIAL_RIGIDITY_FACTOR = 1.0e4


def hermite(xi: float, length: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cubic Hermite shape functions and their y-derivatives at ``xi`` in [0, 1] of an element.

    Order of the element DOFs: (w1, w1', w2, w2').
    """
    n = np.array(
        [
            1 - 3 * xi**2 + 2 * xi**3,
            length * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            length * (-(xi**2) + xi**3),
        ]
    )
    dn = (
        np.array(
            [
                -6 * xi + 6 * xi**2,
                length * (1 - 4 * xi + 3 * xi**2),
                6 * xi - 6 * xi**2,
                length * (-2 * xi + 3 * xi**2),
            ]
        )
        / length
    )
    return n, dn


def bending_stiffness(ei: float, length: float) -> NDArray[np.float64]:
    """Hermite bending stiffness in (w1, w1', w2, w2'): EI/L^3 [12 6L -12 6L; ...]."""
    el = length
    return (ei / el**3) * np.array(
        [
            [12, 6 * el, -12, 6 * el],
            [6 * el, 4 * el**2, -6 * el, 2 * el**2],
            [-12, -6 * el, 12, -6 * el],
            [6 * el, 2 * el**2, -6 * el, 4 * el**2],
        ]
    )


def _quadrature(length: float, integrand: object) -> NDArray[np.float64]:
    total = None
    for x, w in zip(_GAUSS_X, _GAUSS_W, strict=True):
        xi = 0.5 * (x + 1.0)
        value = integrand(xi) * (0.5 * w * length)  # type: ignore[operator]
        total = value if total is None else total + value
    return np.asarray(total)


def element_matrices(
    length: float,
    *,
    ei_flap: float,
    ei_lag: float,
    gj: float,
    ea: float,
    mass_per_length: float,
    torsional_inertia_ea: float,
    flap_rotary: float,
    lag_rotary: float,
    mass_offset: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """12x12 stiffness and consistent mass of one element, DOFs (node 1: 6, node 2: 6).

    ``torsional_inertia_ea`` is per length about the elastic axis; ``mass_offset`` is d, the
    distance of the mass axis aft of the elastic axis (m).
    """
    k = np.zeros((12, 12))
    m = np.zeros((12, 12))
    flap = [UZ, RX, 6 + UZ, 6 + RX]  # (w, w') = (u_z, theta_x)
    lag = [UX, RZ, 6 + UX, 6 + RZ]  # (w, w') = (u_x, -theta_z)
    lag_sign = np.array([1.0, -1.0, 1.0, -1.0])
    tors = [RY, 6 + RY]
    axial = [UY, 6 + UY]

    k[np.ix_(flap, flap)] += bending_stiffness(ei_flap, length)
    k[np.ix_(lag, lag)] += bending_stiffness(ei_lag, length) * np.outer(lag_sign, lag_sign)
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]]) / length
    k[np.ix_(tors, tors)] += gj * bar
    k[np.ix_(axial, axial)] += ea * bar

    def linear(xi: float) -> NDArray[np.float64]:
        return np.array([1.0 - xi, xi])

    def bend_mass(rotary: float) -> NDArray[np.float64]:
        def integrand(xi: float) -> NDArray[np.float64]:
            n, dn = hermite(xi, length)
            return mass_per_length * np.outer(n, n) + rotary * np.outer(dn, dn)

        return _quadrature(length, integrand)

    m[np.ix_(flap, flap)] += bend_mass(flap_rotary)
    m[np.ix_(lag, lag)] += bend_mass(lag_rotary) * np.outer(lag_sign, lag_sign)
    lin = _quadrature(length, lambda xi: np.outer(linear(xi), linear(xi)))
    m[np.ix_(tors, tors)] += torsional_inertia_ea * lin
    m[np.ix_(axial, axial)] += mass_per_length * lin
    if mass_offset != 0.0:
        coupling = _quadrature(
            length,
            lambda xi: (
                -mass_per_length * mass_offset * np.outer(hermite(xi, length)[0], linear(xi))
            ),
        )
        m[np.ix_(flap, tors)] += coupling
        m[np.ix_(tors, flap)] += coupling.T
    return k, m


@dataclass(frozen=True)
class BeamModel:
    """An assembled beam: nodes along the elastic axis, full (unconstrained) K and M, root clamped.

    ``stiffness`` and ``mass`` are over all ``6 * n_nodes`` DOFs; ``free`` indexes the DOFs left
    after clamping the root node (node 0).
    """

    config: BeamConfig
    node_y_m: NDArray[np.float64]
    element_segment: NDArray[np.int64]
    stiffness: NDArray[np.float64]
    mass: NDArray[np.float64]
    free: NDArray[np.int64]

    @property
    def n_nodes(self) -> int:
        return int(self.node_y_m.size)

    @property
    def k_free(self) -> NDArray[np.float64]:
        return self.stiffness[np.ix_(self.free, self.free)]

    @property
    def m_free(self) -> NDArray[np.float64]:
        return self.mass[np.ix_(self.free, self.free)]

    def dof(self, node: int, component: int) -> int:
        """Global index of ``component`` (UX..RZ) at ``node``."""
        return N_DOF_PER_NODE * node + component


def mesh(config: BeamConfig) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Node stations and the segment of each element: each segment split into equal elements
    no longer than ``element_size_m``."""
    stations = [0.0]
    owner: list[int] = []
    for index, segment in enumerate(config.segments):
        n_elements = max(1, math.ceil(segment.length_m / config.element_size_m - 1e-9))
        start = stations[-1]
        for j in range(1, n_elements + 1):
            stations.append(start + segment.length_m * j / n_elements)
            owner.append(index)
    return np.array(stations), np.array(owner, dtype=np.int64)


def build_beam(config: BeamConfig) -> BeamModel:
    """Assemble the clamped beam of ``config``."""
    node_y, owner = mesh(config)
    n_nodes = node_y.size
    n = N_DOF_PER_NODE * n_nodes
    stiffness = np.zeros((n, n))
    mass = np.zeros((n, n))
    for e, segment_index in enumerate(owner):
        seg = config.segments[segment_index].section
        ea_pos, ma_pos = config.axis_offsets_m(int(segment_index))
        d = ma_pos - ea_pos
        ea = (
            seg.ea_n
            if seg.ea_n is not None
            else (_AXIAL_RIGIDITY_FACTOR * seg.ei_lag_nm2 / config.chord_m**2)
        )
        k_e, m_e = element_matrices(
            float(node_y[e + 1] - node_y[e]),
            ei_flap=seg.ei_flap_nm2,
            ei_lag=seg.ei_lag_nm2,
            gj=seg.gj_nm2,
            ea=ea,
            mass_per_length=seg.mass_per_length_kg_m,
            torsional_inertia_ea=seg.torsional_inertia_kg_m + seg.mass_per_length_kg_m * d**2,
            flap_rotary=seg.flap_rotary_inertia_kg_m,
            lag_rotary=seg.lag_rotary_inertia_kg_m,
            mass_offset=d,
        )
        sl = slice(N_DOF_PER_NODE * e, N_DOF_PER_NODE * (e + 2))
        stiffness[sl, sl] += k_e
        mass[sl, sl] += m_e
    for i, point in enumerate(config.point_inertias):
        e = int(np.clip(np.searchsorted(node_y, point.span_m, side="right") - 1, 0, n_nodes - 2))
        xi = (point.span_m - node_y[e]) / (node_y[e + 1] - node_y[e])
        if not -1e-9 <= xi <= 1 + 1e-9:
            raise ConfigError(f"point_inertias[{i}].span_m = {point.span_m!r}: outside the beam")
        for node, weight in ((e, 1.0 - xi), (e + 1, xi)):
            base = N_DOF_PER_NODE * node
            for comp, value in (
                (UX, point.mass_kg),
                (UY, point.mass_kg),
                (UZ, point.mass_kg),
                (RX, point.ixx_kg_m2),
                (RY, point.iyy_kg_m2),
                (RZ, point.izz_kg_m2),
            ):
                mass[base + comp, base + comp] += weight * value
    free = np.arange(N_DOF_PER_NODE, n, dtype=np.int64)
    return BeamModel(config, node_y, owner, stiffness, mass, free)


def expand(model: BeamModel, vector_free: ArrayLike) -> NDArray[np.float64]:
    """Free-DOF vector(s) (last axis) to per-node arrays of shape (..., n_nodes, 6), root zeros."""
    vector_free = np.asarray(vector_free)
    full = np.zeros((*vector_free.shape[:-1], N_DOF_PER_NODE * model.n_nodes))
    full[..., model.free] = vector_free
    return full.reshape(*vector_free.shape[:-1], model.n_nodes, N_DOF_PER_NODE)


def static_response(model: BeamModel, node: int, load: NDArray[np.float64]) -> NDArray[np.float64]:
    """Deflection (n_nodes, 6) of the clamped beam under a nodal load (F_x, F_y, F_z, M_x, M_y, M_z)
    in N and N m applied at ``node``."""
    force = np.zeros(N_DOF_PER_NODE * model.n_nodes)
    force[N_DOF_PER_NODE * node : N_DOF_PER_NODE * (node + 1)] = load
    solution = np.linalg.solve(model.k_free, force[model.free])
    return expand(model, solution)
