r"""Modal analysis of the clamped beam: frequencies, mode shapes, mode types, effective masses,
rigid-body mass properties.

Mode shapes are mass-normalised, :math:`\phi^T M \phi = 1`, and returned per node with the six
components of :data:`sim_core.structure.fem.DOF_NAMES`; each is signed so that its largest
component of the dominant kind is positive at the tip side.

Effective modal mass follows ANSYS's participation-factor table (thesis Appendix A.5/A.6): for a
rigid-body direction vector :math:`r_d` (unit translation along X, Y, Z, or unit rotation about the
global X, Y, Z axes through the root), the participation factor is
:math:`\Gamma_{d} = \phi^T M r_d`, the effective mass :math:`\Gamma_d^2`, the *ratio* column
:math:`|\Gamma_d| / \max_{modes} |\Gamma_d|`, the cumulative mass fraction is the running sum of
effective masses over the sum over the extracted modes, and the ratio to total mass is
:math:`\Gamma_d^2 / m`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from sim_core.errors import ModelError
from sim_core.structure.fem import N_DOF_PER_NODE, RX, RY, RZ, UX, UY, UZ, BeamModel, expand

DIRECTIONS = ("x", "y", "z", "rotx", "roty", "rotz")
MODE_KINDS = ("flap", "lag", "torsion", "axial")
_KIND_DOFS = {"flap": (UZ, RX), "lag": (UX, RZ), "torsion": (RY,), "axial": (UY,)}


@dataclass(frozen=True)
class Modes:
    """Result of :func:`modal_analysis`."""

    frequencies_hz: NDArray[np.float64]
    shapes: NDArray[np.float64]
    """(n_modes, n_nodes, 6) mass-normalised shapes, root node included (zeros)."""
    shapes_free: NDArray[np.float64]
    """(n_free, n_modes) the same shapes over the free DOFs, as columns."""
    kinds: tuple[str, ...]
    energy_fractions: NDArray[np.float64]
    """(n_modes, 4) kinetic-energy fraction in flap, lag, torsion, axial motion."""

    @property
    def n_modes(self) -> int:
        return int(self.frequencies_hz.size)


def modal_analysis(model: BeamModel, n_modes: int) -> Modes:
    """The ``n_modes`` lowest modes of the clamped beam (generalised symmetric eigenproblem)."""
    n_free = model.free.size
    if not 1 <= n_modes <= n_free:
        raise ModelError(f"n_modes = {n_modes}: expected between 1 and {n_free} for this mesh")
    k, m = model.k_free, model.m_free
    eigenvalues, vectors = scipy.linalg.eigh(k, m, subset_by_index=[0, n_modes - 1])
    return modes_of(model, eigenvalues, vectors)


def modes_of(
    model: BeamModel, eigenvalues: NDArray[np.float64], vectors: NDArray[np.float64]
) -> Modes:
    """The :class:`Modes` of eigenpairs of ``model`` (``vectors``: (n_free, n_modes), mass-
    normalised against ``model.m_free``), kinds and signs as :func:`modal_analysis` gives them:
    for eigenpairs solved another way (a reduced basis, :mod:`sim_core.studies.specimen_model`)."""
    if np.any(eigenvalues <= 0):
        raise ModelError("non-positive eigenvalue: the beam is not restrained (check the root)")
    vectors = np.array(vectors, dtype=np.float64)
    n_free, n_modes = vectors.shape
    m = model.m_free
    shapes_full = expand(model, vectors.T)
    fractions = np.zeros((n_modes, len(MODE_KINDS)))
    for i in range(n_modes):
        phi = vectors[:, i]
        for j, kind in enumerate(MODE_KINDS):
            mask = np.zeros(n_free, dtype=bool)
            for comp in _KIND_DOFS[kind]:
                mask[(model.free % N_DOF_PER_NODE) == comp] = True
            part = np.where(mask, phi, 0.0)
            fractions[i, j] = part @ m @ part
        fractions[i] /= fractions[i].sum()
    kinds = tuple(MODE_KINDS[int(j)] for j in np.argmax(fractions, axis=1))
    # Sign: the dominant translational/rotational component at the tip positive.
    for i, kind in enumerate(kinds):
        comp = {"flap": UZ, "lag": UX, "torsion": RY, "axial": UY}[kind]
        tip_value = shapes_full[i, -1, comp]
        if tip_value < 0:
            shapes_full[i] *= -1.0
            vectors[:, i] *= -1.0
    return Modes(np.sqrt(eigenvalues) / (2 * np.pi), shapes_full, vectors, kinds, fractions)


def rigid_body_vectors(
    model: BeamModel, about_m: tuple[float, float, float] = (0, 0, 0)
) -> NDArray[np.float64]:
    """(6 * n_nodes, 6) rigid-body motions: unit translations X, Y, Z, unit rotations about the
    X, Y, Z axes through point ``about_m``. Nodes lie at (0, y, 0) on the elastic axis."""
    n = model.n_nodes
    r = np.zeros((N_DOF_PER_NODE * n, 6))
    px, py, pz = about_m
    for node, y in enumerate(model.node_y_m):
        base = N_DOF_PER_NODE * node
        arm = np.array([0.0 - px, y - py, 0.0 - pz])
        for d in range(3):
            r[base + d, d] = 1.0
            omega = np.zeros(3)
            omega[d] = 1.0
            r[base : base + 3, 3 + d] = np.cross(omega, arm)
            r[base + 3 + d, 3 + d] = 1.0
    return r


@dataclass(frozen=True)
class MassProperties:
    mass_kg: float
    centre_of_mass_m: NDArray[np.float64]
    inertia_about_cm_kg_m2: NDArray[np.float64]
    """3x3 inertia tensor about the centre of mass, axes X, Y, Z."""


def mass_properties(model: BeamModel) -> MassProperties:
    """Total mass, centre of mass and inertia tensor from the assembled (unconstrained) mass
    matrix, i.e. exactly the rigid-body kinetic energy the finite elements carry.

    The elements couple a chordwise mass offset only with flap and torsion, so I_zz lacks the
    (small) m d^2 of an offset mass axis; for the thesis wing d = 0.
    """
    r0 = rigid_body_vectors(model)
    m = model.mass
    mass = float(r0[:, 0] @ m @ r0[:, 0])
    # First moments: a rotation about X moves u_z by +y, one about Y moves u_z by -x.
    y_c = float(r0[:, 2] @ m @ r0[:, 3]) / mass
    x_c = -float(r0[:, 2] @ m @ r0[:, 4]) / mass
    centre = np.array([x_c, y_c, 0.0])
    rc = rigid_body_vectors(model, (float(centre[0]), float(centre[1]), 0.0))
    inertia = rc[:, 3:].T @ m @ rc[:, 3:]
    return MassProperties(mass, centre, inertia)


@dataclass(frozen=True)
class ParticipationTable:
    """ANSYS-style participation-factor table for one direction (Appendix A.5 layout)."""

    direction: str
    frequencies_hz: NDArray[np.float64]
    participation_factor: NDArray[np.float64]
    ratio: NDArray[np.float64]
    effective_mass: NDArray[np.float64]
    cumulative_mass_fraction: NDArray[np.float64]
    ratio_to_total_mass: NDArray[np.float64]


def effective_masses(model: BeamModel, modes: Modes) -> dict[str, ParticipationTable]:
    """Participation tables for the six directions of :data:`DIRECTIONS`."""
    r = rigid_body_vectors(model)[model.free]
    gamma = modes.shapes_free.T @ model.m_free @ r  # (n_modes, 6)
    total = mass_properties(model).mass_kg
    tables = {}
    for d, name in enumerate(DIRECTIONS):
        g = gamma[:, d]
        eff = g**2
        peak = np.max(np.abs(g))
        cumulative = np.cumsum(eff) / eff.sum() if eff.sum() > 0 else np.zeros_like(eff)
        tables[name] = ParticipationTable(
            name,
            modes.frequencies_hz,
            g,
            np.abs(g) / peak if peak > 0 else np.zeros_like(g),
            eff,
            cumulative,
            eff / total,
        )
    return tables
