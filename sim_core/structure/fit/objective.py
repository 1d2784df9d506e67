r"""Weighted residuals of a beam against target data, with modes paired by MAC.

For parameters x (see :mod:`~sim_core.structure.fit.parametrisation`) the residual vector is

.. math::

    r(x) = \left[\frac{p_k(x) - t_k}{\sigma_k}\right]_{k \in \text{scalars}} \;\Big\|\;
    \left[\frac{b_i - (b_i \cdot a_i)\, a_i}{\sigma_{shape}}\right]_{i \in \text{shapes}} \;\Big\|\;
    \left[w_s (x_j - x_i)\right]_{(i, j) \in \text{adjacent segments}}

with predictions p_k and targets t_k (tip static responses, natural frequencies, mass, inertias,
effective masses), sigma_k their standard deviations (relative ones times |t_k|; effective masses
relative to the direction's total), a_i the unit target mode vector and b_i the unit model vector
(both as the MAC builds them: thesis eqs 4.27-4.28 or plain stacked [u_x; u_z; theta_y]) signed so
that a.b >= 0, so that :math:`|r_i| = \sqrt{1 - \mathrm{MAC}_i} / \sigma` and w_s the smoothness
weight. Modes are paired before residuals are formed: each target mode goes to the model mode of
the same type with the highest MAC (a one-to-one assignment, ``scipy.optimize
.linear_sum_assignment``), or, without a target shape, to the model mode of its rank among the
modes of its type, so that mode swaps during the fit never pair a target with the wrong mode.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from sim_core.errors import ConfigError, DataError
from sim_core.structure.fem import RX, RY, RZ, UX, UZ
from sim_core.structure.fit.affine import AffineBeam, AffineSolution
from sim_core.structure.fit.parametrisation import Parametrisation
from sim_core.structure.fit.targets import EFFECTIVE_DIRECTIONS, STATIC_KEYS, Targets
from sim_core.structure.mac import thesis_mac_vectors

_NO_PAIR = 1.0e6


class StationSampler:
    """The finite-element field of a mode at span stations: u_z and u_x by the elements' cubic
    Hermite interpolation (with slopes theta_x = u_z' and theta_z = -u_x'), theta_y linearly,
    so a coarse mesh samples its own solution exactly rather than a polygon through its nodes."""

    def __init__(self, node_y_m: NDArray[np.float64], stations_m: NDArray[np.float64]) -> None:
        n = node_y_m.size
        e = np.clip(np.searchsorted(node_y_m, stations_m, side="right") - 1, 0, n - 2)
        length = node_y_m[e + 1] - node_y_m[e]
        xi = np.clip((stations_m - node_y_m[e]) / length, 0.0, 1.0)
        self.element = e
        self.hermite = np.stack(
            [
                1 - 3 * xi**2 + 2 * xi**3,
                length * (xi - 2 * xi**2 + xi**3),
                3 * xi**2 - 2 * xi**3,
                length * (-(xi**2) + xi**3),
            ]
        )
        self.xi = xi

    def sample(
        self, shape: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(u_x, u_z, theta_y) at the stations of a per-node (n_nodes, 6) shape."""
        e, h = self.element, self.hermite
        a, b = shape[e], shape[e + 1]
        uz = h[0] * a[:, UZ] + h[1] * a[:, RX] + h[2] * b[:, UZ] + h[3] * b[:, RX]
        ux = h[0] * a[:, UX] - h[1] * a[:, RZ] + h[2] * b[:, UX] - h[3] * b[:, RZ]
        ty = (1 - self.xi) * a[:, RY] + self.xi * b[:, RY]
        return ux, uz, ty


@dataclass(frozen=True)
class ScalarTarget:
    """One scalar target: id (``frequency[4]``, ``static.mx_uz_m``, ...), value and sigma."""

    key: str
    group: str
    value: float
    sigma: float


@dataclass(frozen=True)
class Evaluation:
    """Predictions of one parameter vector."""

    solution: AffineSolution
    pairing: tuple[int, ...]
    """Model mode index of each target mode."""
    type_mismatch: tuple[int, ...]
    """Target modes paired with a model mode of another type (none of the type was left)."""
    predictions: dict[str, float]
    mac: NDArray[np.float64]
    """(n_targets, n_model_modes) MAC of target shapes against model modes (NaN without shape)."""
    residuals: NDArray[np.float64]


def target_key_help() -> str:
    return (
        "frequency[N], shape[N], static.<key> (mx_uz_m, my_theta_y_rad, mz_ux_m, ...), mass, "
        "inertia.ixx|iyy|izz, effective_mass.<dir>[N]"
    )


@dataclass
class Objective:
    """Residuals of ``targets`` for the beams of ``parametrisation`` (``holdout``: ids left out)."""

    targets: Targets
    parametrisation: Parametrisation
    holdout: tuple[str, ...] = ()
    element_size_m: float | None = None
    offsets: dict[str, float] = field(default_factory=dict)
    """Per scalar target id, a shift of the target (mesh correction: fine minus coarse)."""

    def __post_init__(self) -> None:
        base = self.parametrisation.base
        if self.element_size_m is not None:
            import dataclasses

            base = dataclasses.replace(base, element_size_m=self.element_size_m)
        self.model = AffineBeam(base)
        cfg = self.targets.config
        self.n_model_modes = self.targets.n_modes + self.parametrisation.config.extra_modes
        self.scalars = self._scalar_targets()
        known = {s.key for s in self.scalars} | {
            f"shape[{i + 1}]" for i, s in enumerate(self.targets.shapes) if s is not None
        }
        for key in self.holdout:
            if key not in known:
                raise ConfigError(
                    f"--holdout {key!r}: no such target; expected one of: "
                    + ", ".join(sorted(known))
                )
        self.fitted_scalars = [s for s in self.scalars if s.key not in self.holdout]
        self.shape_modes = [
            i
            for i, s in enumerate(self.targets.shapes)
            if s is not None and f"shape[{i + 1}]" not in self.holdout
        ]
        self.method = cfg.mode_shape_method
        self.target_vectors = [
            self._target_vector(i, self.method) for i in range(self.targets.n_modes)
        ]
        self.plain_sigma = cfg.plain_shape_sigma
        self.plain_vectors = [self._target_vector(i, "plain") for i in range(self.targets.n_modes)]
        self._samplers = [
            StationSampler(self.model.node_y_m, s.y_m if s is not None else np.zeros(0))
            for s in self.targets.shapes
        ]
        self.pairs = self.parametrisation.smoothness_pairs()
        self.smoothness = self.parametrisation.config.smoothness_weight
        self.n_data_residuals = len(self.fitted_scalars) + sum(
            self.target_vectors[i].size for i in self.shape_modes
        )
        if self.plain_sigma is not None:
            self.n_data_residuals += sum(self.plain_vectors[i].size for i in self.shape_modes)
        if not self.fitted_scalars and not self.shape_modes:
            raise ConfigError("no targets left to fit after --holdout")

    # ----------------------------------------------------------------------------------------
    def _scalar_targets(self) -> list[ScalarTarget]:
        cfg = self.targets.config
        out: list[ScalarTarget] = []
        if cfg.static_tip is not None:
            for key in STATIC_KEYS:
                value = getattr(cfg.static_tip, key)
                if value is not None:
                    out.append(
                        ScalarTarget(
                            f"static.{key}", "static", value, cfg.static_tip.sigma_rel * abs(value)
                        )
                    )
        for i, mode in enumerate(cfg.modes):
            if mode.frequency_hz is not None:
                out.append(
                    ScalarTarget(
                        f"frequency[{i + 1}]",
                        "frequency",
                        mode.frequency_hz,
                        cfg.frequency_sigma_rel * mode.frequency_hz,
                    )
                )
        if cfg.mass is not None:
            m = cfg.mass
            if m.mass_kg is not None:
                out.append(ScalarTarget("mass", "mass", m.mass_kg, m.mass_sigma_rel * m.mass_kg))
            for axis in ("ixx", "iyy", "izz"):
                value = getattr(m, f"{axis}_kg_m2")
                if value is not None:
                    out.append(
                        ScalarTarget(
                            f"inertia.{axis}", "inertia", value, m.inertia_sigma_rel * value
                        )
                    )
        em = cfg.effective_mass
        if em is not None:
            directions: tuple[str, ...] = em.fit_directions or tuple(self.targets.effective_mass)
            for d in directions:
                values = self.targets.effective_mass[d]
                scale = float(np.sum(values))
                if scale <= 0:
                    raise ConfigError(
                        f"effective_mass.{d}: all zero; expected positive effective masses"
                    )
                for i, value in enumerate(values):
                    out.append(
                        ScalarTarget(
                            f"effective_mass.{d}[{i + 1}]",
                            "effective_mass",
                            float(value),
                            em.sigma * scale,
                        )
                    )
        return out

    def _target_vector(self, i: int, method: str) -> NDArray[np.float64]:
        shape = self.targets.shapes[i]
        if shape is None:
            return np.zeros(0)
        if method == "thesis":
            v = thesis_mac_vectors(
                shape.u_x[None],
                shape.u_z[None],
                shape.theta_y[None],
                ratio_x=self.targets.ratio("x")[i : i + 1],
                ratio_z=self.targets.ratio("z")[i : i + 1],
                ratio_roty=self.targets.ratio("roty")[i : i + 1],
            )[0]
        else:
            v = np.concatenate([shape.u_x, shape.u_z, shape.theta_y])
        norm = np.linalg.norm(v)
        if norm == 0:
            raise DataError(f"{shape.path}: mode shape is zero everywhere")
        return v / norm

    def _model_vector(
        self, sol: AffineSolution, j: int, i: int, method: str | None = None
    ) -> NDArray[np.float64]:
        """Unit vector of model mode j at the stations of target mode i."""
        shape = self.targets.shapes[i]
        assert shape is not None
        ux, uz, ty = self._samplers[i].sample(sol.shapes[j])
        if (method or self.method) == "thesis":
            eff = sol.participation[j] ** 2 / sol.mass_kg
            v = np.concatenate([ux * eff[0], uz * eff[2], ty * eff[4]])
        else:
            v = np.concatenate([ux, uz, ty])
        norm = np.linalg.norm(v)
        return v / norm if norm > 0 else v

    # ----------------------------------------------------------------------------------------
    def pair(self, sol: AffineSolution) -> tuple[tuple[int, ...], tuple[int, ...], NDArray]:
        """Pair target modes with model modes; returns (pairing, mismatched targets, MAC)."""
        modes = self.targets.config.modes
        n_t, n_m = len(modes), sol.frequencies_hz.size
        mac = np.full((n_t, n_m), np.nan)
        cost = np.full((n_t, n_m), _NO_PAIR)
        rank_target: dict[str, int] = {}
        model_rank = {}
        counts: dict[str, int] = {}
        for j, kind in enumerate(sol.kinds):
            model_rank[j] = counts.get(kind, 0)
            counts[kind] = model_rank[j] + 1
        for i, mode in enumerate(modes):
            rank = rank_target.get(mode.type, 0)
            rank_target[mode.type] = rank + 1
            for j in range(n_m):
                if self.targets.shapes[i] is not None:
                    a = self.target_vectors[i]
                    b = self._model_vector(sol, j, i)
                    mac[i, j] = float(a @ b) ** 2
                    value = -mac[i, j]
                else:
                    value = abs(model_rank[j] - rank)
                cost[i, j] = value if sol.kinds[j] == mode.type else _NO_PAIR + value
        rows, cols = scipy.optimize.linear_sum_assignment(cost)
        pairing = [0] * n_t
        for r, c in zip(rows, cols, strict=True):
            pairing[r] = int(c)
        mismatch = tuple(i for i in range(n_t) if sol.kinds[pairing[i]] != modes[i].type)
        return tuple(pairing), mismatch, mac

    def check_types(self, x: NDArray[np.float64]) -> None:
        """Every target type must appear among the initial beam's modes (DataError if not)."""
        sol = self.solve(x)
        wanted: dict[str, list[int]] = {}
        for i, mode in enumerate(self.targets.config.modes):
            wanted.setdefault(mode.type, []).append(i)
        for kind, indices in wanted.items():
            have = sol.kinds.count(kind)
            if have < len(indices):
                i = indices[have]
                raise DataError(
                    f"{self.targets.path or 'targets'}: modes[{i}].type = {kind!r}: the initial "
                    f"beam's lowest {sol.kinds.__len__()} modes are "
                    f"({', '.join(sol.kinds)}), with {have} {kind} mode(s) for "
                    f"{len(indices)} target(s); expected a beam with such modes (raise "
                    "extra_modes, or fix the target's type or the initial beam)"
                )

    def solve(self, x: NDArray[np.float64]) -> AffineSolution:
        seg, pts = self.parametrisation.values(x)
        return self.model.solve(seg, pts, self.n_model_modes)

    def evaluate(
        self, x: NDArray[np.float64], pairing: tuple[int, ...] | None = None
    ) -> Evaluation:
        sol = self.solve(x)
        if pairing is None:
            pairing, mismatch, mac = self.pair(sol)
        else:
            mismatch, mac = (), np.full((self.targets.n_modes, sol.kinds.__len__()), np.nan)
        predictions = self.predictions(sol, pairing)
        res = [
            (predictions[s.key] - s.value - self.offsets.get(s.key, 0.0)) / s.sigma
            for s in self.fitted_scalars
        ]
        blocks = [np.array(res)]
        sigma = self.targets.config.mode_shape_sigma
        for i in self.shape_modes:
            a = self.target_vectors[i]
            b = self._model_vector(sol, pairing[i], i)
            dot = float(a @ b)
            if dot < 0:
                b, dot = -b, -dot
            blocks.append((b - dot * a) / sigma)
        if self.plain_sigma is not None:
            for i in self.shape_modes:
                a = self.plain_vectors[i]
                b = self._model_vector(sol, pairing[i], i, "plain")
                dot = float(a @ b)
                if dot < 0:
                    b, dot = -b, -dot
                blocks.append((b - dot * a) / self.plain_sigma)
        if self.smoothness > 0 and self.pairs:
            blocks.append(np.array([self.smoothness * (x[j] - x[i]) for i, j in self.pairs]))
        return Evaluation(sol, pairing, tuple(mismatch), predictions, mac, np.concatenate(blocks))

    def predictions(self, sol: AffineSolution, pairing: Iterable[int]) -> dict[str, float]:
        """Every scalar the targets can name, for the paired modes."""
        pairing = list(pairing)
        out = {f"static.{k}": v for k, v in sol.static_tip.items()}
        for i, j in enumerate(pairing):
            out[f"frequency[{i + 1}]"] = float(sol.frequencies_hz[j])
            for d, name in enumerate(EFFECTIVE_DIRECTIONS):
                out[f"effective_mass.{name}[{i + 1}]"] = float(sol.participation[j, d] ** 2)
        out["mass"] = sol.mass_kg
        for k, axis in enumerate(("ixx", "iyy", "izz")):
            out[f"inertia.{axis}"] = float(sol.inertia_about_cm_kg_m2[k, k])
        return out

    def residuals(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.evaluate(x).residuals

    def jacobian(self, x: NDArray[np.float64], step: float = 1e-6) -> NDArray[np.float64]:
        """Forward-difference Jacobian with the pairing frozen at ``x`` (steps inside bounds)."""
        base = self.evaluate(x)
        _, upper = self.parametrisation.bounds()
        jac = np.empty((base.residuals.size, x.size))
        for k in range(x.size):
            h = step if x[k] + step <= upper[k] else -step
            xk = x.copy()
            xk[k] += h
            jac[:, k] = (self.evaluate(xk, base.pairing).residuals - base.residuals) / h
        return jac
