r"""Modal Assurance Criterion between two sets of mode shapes.

:math:`\mathrm{MAC}(\phi_i, \psi_j) = |\phi_i^T \psi_j|^2 / ((\phi_i^T \phi_i)(\psi_j^T \psi_j))`
(thesis eq 4.27, Allemang 2003).

The thesis's variant (section 4.6.3, eqs 4.27-4.28) first scales each mode's components by that
mode's effective modal mass ratio m_eff/m in the matching direction (u_x by X, u_z by Z, theta_y by
ROTY), stacks them as :math:`[u_x; u_z; \theta_y]` and normalises the stacked vector once with its
Euclidean norm; :func:`thesis_mac_vectors` builds those vectors.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sim_core.errors import DataError


def mac_matrix(phi: NDArray[np.float64], psi: NDArray[np.float64]) -> NDArray[np.float64]:
    """MAC matrix of shape (len(phi), len(psi)); rows of ``phi`` and ``psi`` are mode vectors."""
    phi = np.atleast_2d(np.asarray(phi, dtype=float))
    psi = np.atleast_2d(np.asarray(psi, dtype=float))
    if phi.shape[1] != psi.shape[1]:
        raise DataError(
            f"MAC: mode vectors have {phi.shape[1]} and {psi.shape[1]} components; expected equal"
        )
    cross = phi @ psi.T
    norms = np.outer(np.einsum("ij,ij->i", phi, phi), np.einsum("ij,ij->i", psi, psi))
    with np.errstate(invalid="ignore", divide="ignore"):
        mac = np.where(norms > 0, cross**2 / norms, 0.0)
    return mac


def stacked_vectors(
    u_x: NDArray[np.float64], u_z: NDArray[np.float64], theta_y: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Plain stacked mode vectors [u_x; u_z; theta_y] (each input (n_modes, n_stations))."""
    return np.concatenate([u_x, u_z, theta_y], axis=1)


def thesis_mac_vectors(
    u_x: NDArray[np.float64],
    u_z: NDArray[np.float64],
    theta_y: NDArray[np.float64],
    *,
    ratio_x: NDArray[np.float64],
    ratio_z: NDArray[np.float64],
    ratio_roty: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Thesis eqs 4.27-4.28: components scaled by effective-mass ratios, stacked, unit norm.

    ``u_x``, ``u_z``, ``theta_y`` are (n_modes, n_stations); ``ratio_*`` are (n_modes,) effective
    mass over total mass in the X, Z and ROTY directions.
    """
    v = np.concatenate(
        [u_x * ratio_x[:, None], u_z * ratio_z[:, None], theta_y * ratio_roty[:, None]], axis=1
    )
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(norm > 0, v / np.where(norm > 0, norm, 1.0), 0.0)
