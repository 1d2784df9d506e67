"""Aeroelastic stability of the wing versus airspeed: eigenvalues, V-g / V-f data, flutter and
divergence speeds, for the clamped wing (the classical tunnel case) or the free-flying aircraft.

The eigenvalues lambda = sigma + i omega of the state matrix at each speed give the V-g diagram
as the damping ratio g = -sigma / |lambda| (positive stable) and the V-f diagram as
f = omega / 2 pi. Each branch is followed from speed to speed by eigenvector correlation (the
modal assurance criterion between the eigenvectors at neighbouring speeds, assigned one to one),
as the V-g of NASTRAN's PK method and SHARPy's stability solver do, so curves stay with their
mode where frequencies cross. Branches are followed from nearly zero speed, where each is one
mode of the wing, and named after it: ``mode 3 (torsion, 35.68 Hz)``, with the group of degrees
of freedom (flap, torsion, lag) holding most of its strain energy and its in-vacuo frequency.
Flutter is the first speed where an oscillatory eigenvalue crosses into the right half plane,
divergence the first where a real one does (:func:`sim_core.aero.typical_section.find_flutter`);
the divergence root is the followed branch that is the real eigenvalue crossing zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from sim_core.aero.typical_section import find_flutter
from sim_core.errors import ConfigError
from sim_core.model.assembly import Parts, build_parts, clamped_wing, free_flight
from sim_core.model.statespace import StateSpace
from sim_core.run_config import RunConfig
from sim_core.structure.fem import N_DOF_PER_NODE, RX, RY, RZ, UX, UZ

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
Assembly = Literal["clamped", "freeflight"]

_ZERO_SPEED_FRACTION = 1e-3
"""The lead-in starts at this fraction of the first speed: aerodynamic loads ~ U^2 vanish."""
_MAX_LEAD_IN = 40
_KINDS = (("flap", (UZ, RX)), ("torsion", (RY,)), ("lag", (UX, RZ)))


@dataclass(frozen=True)
class Branch:
    """One eigenvalue followed over the speed grid."""

    label: str
    eigenvalues: ComplexArray
    """(n_speeds,) lambda = sigma + i omega (1/s) at each speed, Im >= 0."""

    @property
    def frequencies_hz(self) -> FloatArray:
        return np.asarray(self.eigenvalues.imag / (2 * np.pi), dtype=np.float64)

    @property
    def damping_ratio(self) -> FloatArray:
        """g = -Re(lambda) / |lambda| (positive stable)."""
        return np.asarray(-self.eigenvalues.real / np.abs(self.eigenvalues), dtype=np.float64)


@dataclass(frozen=True)
class FlutterResult:
    speeds_m_s: FloatArray
    branches: tuple[Branch, ...]
    """The oscillatory branches at the first speed, by their frequency there."""
    divergence_root: Branch | None
    """The followed branch that becomes the real eigenvalue crossing zero at divergence."""
    flutter_speed_m_s: float | None
    flutter_frequency_hz: float | None
    flutter_branch: str | None
    """Label of the branch that crossed at the flutter speed."""
    divergence_speed_m_s: float | None
    assembly: str

    @property
    def frequencies_hz(self) -> FloatArray:
        """(n_speeds, n_branches) frequency of each followed branch."""
        return np.column_stack([b.frequencies_hz for b in self.branches])

    @property
    def damping_ratio(self) -> FloatArray:
        """(n_speeds, n_branches) g = -Re(lambda)/|lambda| of the same branches."""
        return np.column_stack([b.damping_ratio for b in self.branches])


def parse_speeds(text: str) -> FloatArray:
    """``START:STOP:STEP`` (inclusive of STOP when it falls on the grid) in m/s."""
    try:
        start, stop, step = (float(x) for x in text.split(":"))
    except ValueError:
        raise ConfigError(
            f"--speeds {text!r}: expected START:STOP:STEP in m/s, e.g. 5:60:0.5"
        ) from None
    if not (start > 0 and step > 0 and stop > start):
        raise ConfigError(
            f"--speeds {text!r}: expected 0 < START < STOP and STEP > 0 (m/s); the range is empty"
        )
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    if n < 2:
        raise ConfigError(f"--speeds {text!r}: expected at least two speeds in the range")
    return start + step * np.arange(n, dtype=np.float64)


def _model(config: RunConfig, assembly: Assembly, speed: float) -> tuple[Parts, StateSpace]:
    parts = build_parts(config, speed)
    return parts, clamped_wing(parts) if assembly == "clamped" else free_flight(parts)


def _mac(prev: ComplexArray, cur: ComplexArray) -> FloatArray:
    """(n, n) modal assurance criterion |v_j^H w_k|^2 / (|v_j|^2 |w_k|^2) of the columns."""
    cross = np.abs(prev.conj().T @ cur) ** 2
    norms = np.outer(np.sum(np.abs(prev) ** 2, 0), np.sum(np.abs(cur) ** 2, 0))
    return np.asarray(cross / norms, dtype=np.float64)


def track(a_matrices: list[FloatArray]) -> tuple[ComplexArray, ComplexArray]:
    """Eigenvalues (n_speeds, n_states), column j one branch followed over the speeds, and the
    eigenvectors (n_states, n_states) of the first matrix, column j that of branch j.

    Neighbouring speeds are matched one to one (:func:`scipy.optimize.linear_sum_assignment`)
    on 1 - MAC of the eigenvectors; a match across the real axis (Im of opposite signs) is
    barred, since a real matrix's conjugate eigenvectors correlate as well as the same one's.
    """
    lam, vec = np.linalg.eig(a_matrices[0])
    first_vectors = vec
    rows = [lam]
    for a in a_matrices[1:]:
        lam_new, vec_new = np.linalg.eig(a)
        cost = 1.0 - _mac(vec, vec_new)
        cost += 2.0 * (np.sign(lam.imag)[:, None] * np.sign(lam_new.imag)[None, :] < 0)
        _, order = linear_sum_assignment(cost)
        lam, vec = lam_new[order], vec_new[:, order]
        rows.append(lam)
    return np.array(rows, dtype=complex), first_vectors


def _mode_kind(parts: Parts, mode: int) -> str:
    """flap, torsion or lag: the DOF group holding most of the mode's strain energy (the beam's
    stiffness does not couple the groups about its elastic axis; its mass does)."""
    shape = parts.basis[:, 2 + mode]
    stiffness = parts.beam.stiffness
    energy = []
    for _, dofs in _KINDS:
        mask = np.zeros_like(shape)
        for dof in dofs:
            mask[dof::N_DOF_PER_NODE] = 1.0
        part = shape * mask
        energy.append(float(part @ stiffness @ part))
    return _KINDS[int(np.argmax(energy))][0]


def _labels(parts: Parts, names: list[str], vectors: ComplexArray) -> list[str]:
    """Name branches after their dominant displacement coordinates at zero speed, one coordinate
    per branch: a clamped-wing mode (mass-normalised coordinate; named with its in-vacuo
    frequency) or a rigid one (weighted by its mass)."""
    rigid = np.sqrt(np.diag(parts.wing_rigid_mass + parts.rest.mass_matrix()))
    coords = [(f"eta{k + 1}", 1.0) for k in range(parts.n_modes)]
    coords += [(s, float(w)) for s, w in zip(("heave_m", "pitch_rad"), rigid, strict=True)]
    coords = [(s, w) for s, w in coords if s in names]
    weight = np.array([[abs(v[names.index(s)]) * w for s, w in coords] for v in vectors.T])
    rows, cols = linear_sum_assignment(-weight / np.max(weight, axis=1, keepdims=True))
    labels = [f"branch {j + 1}" for j in range(vectors.shape[1])]
    for j, c in zip(rows, cols, strict=True):
        name = coords[c][0]
        if not name.startswith("eta"):
            labels[j] = f"rigid {name.split('_')[0]}"
            continue
        k = int(name[3:]) - 1
        f_hz = float(parts.modes.frequencies_hz[k])
        labels[j] = f"mode {k + 1} ({_mode_kind(parts, k)}, {f_hz:.2f} Hz)"
    return labels


def _lead_in(speeds: FloatArray) -> FloatArray:
    """Speeds from nearly zero up to (not including) the first: as fine as the grid, at most
    ``_MAX_LEAD_IN``, so the branches are followed from where each is one mode."""
    step = float(np.min(np.diff(speeds)))
    n = int(min(_MAX_LEAD_IN, max(8, np.ceil(speeds[0] / step))))
    return np.concatenate(
        [[_ZERO_SPEED_FRACTION * speeds[0]], np.linspace(speeds[0] / n, speeds[0], n)[:-1]]
    )


def with_aero_options(
    config: RunConfig,
    *,
    density_kg_m3: float | None = None,
    lift_slope: str | None = None,
    n_strips: int | None = None,
    n_modes: int | None = None,
    damping_ratio: float | None = None,
) -> RunConfig:
    """The config with the given aerodynamic and structural options replaced (None: keep)."""
    from sim_core.run_config import with_changes

    aero = {"density_kg_m3": density_kg_m3, "lift_slope": lift_slope, "n_strips": n_strips}
    structure = {"n_modes": n_modes, "damping_ratio": damping_ratio}
    return with_changes(
        config,
        aero={k: v for k, v in aero.items() if v is not None},
        structure={k: v for k, v in structure.items() if v is not None},
    )


def aerodynamics_used(config: RunConfig) -> dict[str, object]:
    """What the analysis used, for its output."""
    return {
        "density_kg_m3": config.aero.density_kg_m3,
        "lift_slope": config.aero.lift_slope,
        "lift_slope_per_rad": round(config.aero.lift_slope_per_rad(), 6),
        "aspect_ratio": config.aero.aspect_ratio,
        "n_strips": config.aero.n_strips,
        "n_modes": config.structure.n_modes,
        "damping_ratio": config.structure.damping_ratio,
    }


def flutter_analysis(
    config: RunConfig,
    speeds_m_s: FloatArray,
    *,
    assembly: Assembly = "clamped",
) -> FlutterResult:
    """Eigenvalues of the clamped wing (or free flight) over ``speeds_m_s``; flutter, divergence.

    The aerodynamics and modal truncation are the config's (:func:`with_aero_options`).
    """
    speeds = np.asarray(speeds_m_s, dtype=float)
    models = [_model(config, assembly, float(u)) for u in speeds]
    grid = {float(u): m.a for u, (_, m) in zip(speeds, models, strict=True)}

    def a_of(u: float) -> FloatArray:
        return grid[u] if u in grid else _model(config, assembly, u)[1].a

    result = find_flutter(speeds, a_of, xtol_m_s=1e-4)
    # Followed from nearly zero speed (where each branch is one structural mode) to the grid.
    lead_in = _lead_in(speeds)
    lam_all, vectors = track([a_of(float(u)) for u in lead_in] + [m.a for _, m in models])
    lam = lam_all[lead_in.size :]
    scale = max(1.0, float(np.max(np.abs(lam[0]))))
    first = np.flatnonzero(lam[0].imag > 1e-6 * scale)
    first = first[np.argsort(lam[0, first].imag)]
    parts, model = models[0]
    names = list(model.state_names)
    labels = _labels(parts, names, vectors[:, first])
    branches = tuple(Branch(lab, _upper(lam[:, j])) for lab, j in zip(labels, first, strict=True))
    return FlutterResult(
        speeds_m_s=speeds,
        branches=branches,
        divergence_root=_divergence_root(speeds, lam, result.divergence_speed_m_s),
        flutter_speed_m_s=result.flutter_speed_m_s,
        flutter_frequency_hz=(
            None
            if result.flutter_frequency_rad_s is None
            else result.flutter_frequency_rad_s / (2 * np.pi)
        ),
        flutter_branch=_crossed(
            speeds, branches, result.flutter_speed_m_s, result.flutter_eigenvalue
        ),
        divergence_speed_m_s=result.divergence_speed_m_s,
        assembly=assembly,
    )


def _upper(eigenvalues: ComplexArray) -> ComplexArray:
    """The branch in the upper half plane (a real matrix's conjugate is the same mode)."""
    return np.asarray(eigenvalues.real + 1j * np.abs(eigenvalues.imag), dtype=complex)


def _crossed(
    speeds: FloatArray, branches: tuple[Branch, ...], u_f: float | None, lam_f: complex | None
) -> str | None:
    """The branch unstable at the first grid speed above flutter, nearest to its eigenvalue."""
    if u_f is None or lam_f is None:
        return None
    k = min(int(np.searchsorted(speeds, u_f)), speeds.size - 1)
    unstable = [b for b in branches if b.eigenvalues[k].real > 0] or list(branches)
    return min(unstable, key=lambda b: abs(b.eigenvalues[k] - lam_f)).label


def _divergence_root(speeds: FloatArray, lam: ComplexArray, u_d: float | None) -> Branch | None:
    if u_d is None:
        return None
    k = min(int(np.searchsorted(speeds, u_d)), speeds.size - 1)
    real = np.flatnonzero(np.abs(lam[k].imag) <= 1e-9 * max(1.0, float(np.max(np.abs(lam[k])))))
    j = int(real[np.argmax(lam[k, real].real)])
    return Branch("divergence root", _upper(lam[:, j]))
