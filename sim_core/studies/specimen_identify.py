r"""Specimen identification: update the model's wing from the balance's root loads on the
platform, wind off and then wind on.

From the pre-test records (:mod:`sim_core.studies.specimen_record`) the measured response ``H``
of the root loads (lift, root bending moment, root torsion moment) to each axis's motion is
fitted by the model's platform-mounted wing ``G(theta)`` (:mod:`sim_core.studies.specimen_model`),
by weighted complex least squares (``scipy.optimize.least_squares``):

.. math:: \min_\theta \sum_{axis, load, line} \frac{|G(\theta) - H|^2}{\sigma^2 + (\epsilon |H|)^2}

with ``sigma`` the measurement's standard error and ``epsilon`` = :data:`MODEL_FLOOR` (no line
weighs more than a 1 % relative error: the model is a beam, not the wing). Two steps:

1. **wind off** (still air): the factors on the model wing's bending stiffness, torsional
   stiffness and mass, and the modal damping ratio; below the first mode the loads are the
   wing's inertia (its mass), the resonances give stiffness over mass, the torsion mode the
   torsional stiffness;
2. **wind on** (the run config's airspeed): the factor on the lift slope, the beam held at step
   1's. The written config takes ``two_pi`` or ``finite_span`` when the identified slope is
   within :data:`NAMED_SLOPE_TOLERANCE` of it, else the nearer one times the identified factor.

Each parameter's standard deviation is that of the linearised least squares,
``sqrt(diag((J^T J)^-1) chi^2 / (m - n))`` (``J`` the weighted residual's Jacobian at the
solution, ``m`` residuals, ``n`` parameters).

A fit that cannot be trusted is refused with :class:`~sim_core.errors.RecordError` naming why:
the record's own faults (:func:`~sim_core.studies.specimen_record.check_load_record`), a wind-off
record taken with the wind on or the reverse, no load response above the noise, a model that
does not describe the measurement (reduced chi-square above ``max_chi2``), a parameter at its
bound, or one the record does not determine (relative uncertainty above ``max_uncertainty``:
e.g. no torsion mode within the excited band).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter1d
from scipy.optimize import least_squares

from sim_core.errors import RecordError
from sim_core.hybrid.specimen import scaled_wing, specimen_config
from sim_core.loop.platform_config import AxisLimits
from sim_core.model.aircraft import helmbold_lift_slope
from sim_core.model.assembly import Parts, platform_wing
from sim_core.run_config import RunConfig, with_changes
from sim_core.structure.beam_config import BeamConfig
from sim_core.studies.multisine import Excitation
from sim_core.studies.specimen_model import (
    LOADS,
    ParametricWing,
    WingParameters,
    wing_response,
)
from sim_core.studies.specimen_record import (
    LoadRecord,
    MeasuredResponse,
    check_load_record,
    measured_response,
)

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

MODEL_FLOOR = 0.01
"""Relative error of a line below which the fit does not weigh it more (module docstring)."""
POOLED_LINES = 5
"""Neighbouring lines whose scatter is pooled into one noise estimate (:func:`_weights`)."""
NAMED_SLOPE_TOLERANCE = 0.02
"""An identified lift slope within this of 2 pi or the finite-span value is written as it."""
STRUCTURE = ("bending", "torsion", "mass", "damping_ratio")
BOUNDS = {
    "bending": (0.25, 4.0),
    "torsion": (0.25, 4.0),
    "mass": (0.25, 4.0),
    "damping_ratio": (1e-4, 0.5),
    "lift_slope_factor": (0.25, 4.0),
}


@dataclass(frozen=True)
class Limits:
    """When a fit is refused."""

    max_chi2: float = 4.0
    """Largest reduced chi-square: mean squared residual over (noise + model floor)^2."""
    max_uncertainty: float = 0.02
    """Largest relative standard deviation of a factor (of the damping ratio: 5 times this)."""
    min_snr: float = 10.0
    """Median |H| / sigma the principal loads of each axis must reach."""


@dataclass(frozen=True)
class StepFit:
    """One least-squares step: its parameters, their standard deviations, the residual."""

    wind_on: bool
    names: tuple[str, ...]
    values: tuple[float, ...]
    std: tuple[float, ...]
    chi2: float
    """Reduced chi-square of the fit."""
    fit_error: dict[str, float]
    """Per "axis->load": ``rms|G - H| / rms|H|``."""
    channel_chi2: dict[str, float]
    """Per "axis->load": the mean squared weighted residual (per real component)."""
    measured: MeasuredResponse
    fitted: ComplexArray
    """(2, n_lines, 3) the fitted model's response."""
    model: ComplexArray
    """(2, n_lines, 3) the model's response before the fit."""
    evaluations: int

    def value(self, name: str) -> float:
        return self.values[self.names.index(name)]


@dataclass(frozen=True)
class SpecimenFit:
    """The identified wing: the parameters on the model's wing and both steps' fits."""

    parameters: WingParameters
    wind_off: StepFit
    wind_on: StepFit | None
    lift_slope: str
    lift_slope_factor: float
    """What the corrected config's ``aero`` takes (the named slope and its factor)."""


def _weights(measured: MeasuredResponse) -> FloatArray:
    """``1 / sqrt(sigma^2 + (epsilon |H|)^2)``, the variance pooled over :data:`POOLED_LINES`
    neighbouring lines: a few periods' scatter is itself noisy (6 degrees of freedom from 4
    periods), and weights that follow the noise of the data they weigh bias the fit (a
    torsion factor 2 % low from 4 periods, 0.5 % from 8; pooled 5 lines, ...)."""
    h = measured.response
    variance = uniform_filter1d(measured.noise**2, POOLED_LINES, axis=1, mode="nearest")
    return 1.0 / np.sqrt(variance + (MODEL_FLOOR * np.abs(h)) ** 2 + 1e-300)


def _residual(g: ComplexArray, measured: MeasuredResponse, weight: FloatArray) -> FloatArray:
    e = ((g - measured.response) * weight).ravel()
    return np.concatenate([e.real, e.imag])


def _fit_errors(
    g: ComplexArray, measured: MeasuredResponse
) -> tuple[dict[str, float], dict[str, float]]:
    """Per "axis->load": the relative residual and the reduced chi-square."""
    h, weight = measured.response, _weights(measured)
    errors, chi2 = {}, {}
    for axis, name in enumerate(("heave", "pitch")):
        for load_index, load in enumerate(LOADS):
            e = g[axis, :, load_index] - h[axis, :, load_index]
            ref = np.sqrt(np.mean(np.abs(h[axis, :, load_index]) ** 2))
            key = f"{name}->{load}"
            errors[key] = float(np.sqrt(np.mean(np.abs(e) ** 2)) / ref)
            chi2[key] = float(np.mean(np.abs(e * weight[axis, :, load_index]) ** 2) / 2)
    return errors, chi2


def _check_principal_snr(measured: MeasuredResponse, min_snr: float, wind: str) -> None:
    """The loads an axis drives most (heave: lift and root bending; pitch: torsion) must stand
    above their noise; a cross-coupled load may be small (a wing with its mass on its elastic
    axis has none) and is weighted by its own noise."""
    snr = measured.snr()
    for axis, name, loads in ((0, "heave", (0, 1)), (1, "pitch", (2,))):
        for index in loads:
            if snr[axis, index] < min_snr:
                raise RecordError(
                    f"{wind}: {name}: no {LOADS[index]} response above the noise (median |H| / "
                    f"sigma = {snr[axis, index]:.1f}, expected >= {min_snr:g}): is the balance "
                    "connected and the platform moving? Raise --envelope or --periods"
                )


def _least_squares(
    evaluate: Any, x0: list[float], names: tuple[str, ...], measured: MeasuredResponse
) -> tuple[FloatArray, FloatArray, float, ComplexArray, int]:
    weight = _weights(measured)
    lower = [BOUNDS[n][0] for n in names]
    upper = [BOUNDS[n][1] for n in names]

    def residual(x: FloatArray) -> FloatArray:
        return _residual(evaluate(x), measured, weight)

    solution = least_squares(
        residual, np.array(x0), bounds=(lower, upper), x_scale="jac", diff_step=1e-4
    )
    x = solution.x
    dof = max(1, solution.fun.size - x.size)
    chi2 = float(np.sum(solution.fun**2) / dof)
    jac = solution.jac
    try:
        cov = np.linalg.inv(jac.T @ jac) * chi2
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        std = np.full(x.size, np.inf)
    for name, value, lo, hi in zip(names, x, lower, upper, strict=True):
        if value <= lo * (1 + 1e-6) or value >= hi * (1 - 1e-6):
            raise RecordError(
                f"{name} = {value:.4g} at the bound of its search [{lo:g}, {hi:g}]: the record "
                "cannot be described by the model's wing with other factors (a different wing "
                "or a disturbed record); see the FRF plot"
            )
    return x, std, chi2, evaluate(x), int(solution.nfev)


def _refuse_unsure(step: StepFit, limits: Limits, wind: str) -> None:
    worst = max(step.channel_chi2, key=lambda k: step.channel_chi2[k])
    chi2 = max(step.chi2, step.channel_chi2[worst])
    if chi2 > limits.max_chi2:
        raise RecordError(
            f"{wind}: the model's wing does not describe the measured response (reduced "
            f"chi-square {chi2:.2f} > {limits.max_chi2:g} in {worst}, residual "
            f"{100 * step.fit_error[worst]:.1f} %): a wing unlike its beam, a miscalibrated "
            "balance, a nonlinearity or a disturbed record; see the FRF plot"
        )
    for name, value, std in zip(step.names, step.values, step.std, strict=True):
        allowed = limits.max_uncertainty * (5 if name == "damping_ratio" else 1)
        if not std <= allowed * abs(value):
            raise RecordError(
                f"{wind}: {name} not determined by the record (+-{100 * std / abs(value):.1f} %, "
                f"expected <= {100 * allowed:g} %): widen the band (--f-min, --f-max) over the "
                "wing's modes or lengthen the record (--periods)"
            )


def fit_wind_off(
    wing: ParametricWing, measured: MeasuredResponse, limits: Limits = Limits()
) -> StepFit:
    """Step 1 (module docstring): bending, torsion, mass factors and the damping ratio."""
    _check_principal_snr(measured, limits.min_snr, "wind off")
    f, ratios = measured.frequencies_hz, measured.motion_ratios
    config = wing.config

    def evaluate(x: FloatArray) -> ComplexArray:
        p = WingParameters(float(x[0]), float(x[1]), float(x[2]), float(x[3]))
        parts = wing.parts(p, wind_on=False)
        return wing_response(
            parts, f, balance=config.balance, period_s=config.loop.period_s, motion=ratios
        )

    x0 = [1.0, 1.0, 1.0, config.structure.damping_ratio]
    model = evaluate(np.array(x0))
    x, std, chi2, fitted, nfev = _least_squares(evaluate, x0, STRUCTURE, measured)
    step = StepFit(
        False,
        STRUCTURE,
        tuple(float(v) for v in x),
        tuple(float(s) for s in std),
        chi2,
        *_fit_errors(fitted, measured),
        measured,
        fitted,
        model,
        nfev,
    )
    return step


def fit_wind_on(
    wing: ParametricWing,
    structure: WingParameters,
    measured: MeasuredResponse,
    limits: Limits = Limits(),
) -> StepFit:
    """Step 2 (module docstring): the lift slope factor, the beam at ``structure``."""
    _check_principal_snr(measured, limits.min_snr, "wind on")
    f, ratios = measured.frequencies_hz, measured.motion_ratios
    config = wing.config

    def evaluate(x: FloatArray) -> ComplexArray:
        p = dataclasses.replace(structure, lift_slope_factor=float(x[0]))
        return wing_response(
            wing.parts(p), f, balance=config.balance, period_s=config.loop.period_s, motion=ratios
        )

    names = ("lift_slope_factor",)
    model = wing_response(
        wing.parts(WingParameters()),
        f,
        balance=config.balance,
        period_s=config.loop.period_s,
        motion=ratios,
    )
    x, std, chi2, fitted, nfev = _least_squares(evaluate, [1.0], names, measured)
    step = StepFit(
        True,
        names,
        (float(x[0]),),
        (float(std[0]),),
        chi2,
        *_fit_errors(fitted, measured),
        measured,
        fitted,
        model,
        nfev,
    )
    return step


def named_lift_slope(config: RunConfig, factor: float) -> tuple[str, float]:
    """The ``aero`` (lift_slope, lift_slope_factor) of ``factor`` times the config's slope: a
    named slope when within :data:`NAMED_SLOPE_TOLERANCE`, else the nearer one with a factor."""
    slope = config.aero.lift_slope_per_rad() * factor
    named = {"two_pi": 2 * math.pi, "finite_span": helmbold_lift_slope(config.aero.aspect_ratio)}
    name = min(named, key=lambda n: abs(math.log(slope / named[n])))
    ratio = slope / named[name]
    return name, 1.0 if abs(ratio - 1) <= NAMED_SLOPE_TOLERANCE else ratio


def identify_specimen(
    config: RunConfig,
    wind_off: LoadRecord,
    wind_on: LoadRecord | None,
    excitation: Excitation,
    *,
    limits: Limits = Limits(),
    wing: ParametricWing | None = None,
) -> SpecimenFit:
    """The identified wing from the pre-test records (module docstring); ``config`` is what the
    model believes (its ``wing``, ``aero``, ``structure``, ``flight``, ``balance``). A record
    that cannot be analysed is refused here; a fit that cannot be trusted by :func:`check_fit`.
    ``wind_on`` None: the wind-off step alone (the lift slope stays the model's)."""
    envelope: tuple[AxisLimits, AxisLimits] = config.platform.limits()
    if wind_off.wind_on:
        raise RecordError(
            f"wind-off record taken at {wind_off.speed_m_s:g} m/s: expected the wind off (0)"
        )
    check_load_record(wind_off, excitation, envelope)
    wing = wing or ParametricWing(config)
    off = fit_wind_off(wing, measured_response(wind_off, excitation, 0.0), limits)
    b, t, m, z = off.values
    structure = WingParameters(b, t, m, z)
    if wind_on is None:
        return SpecimenFit(structure, off, None, config.aero.lift_slope, 1.0)
    speed = config.flight.speed_m_s
    if not math.isclose(wind_on.speed_m_s, speed, rel_tol=1e-3):
        raise RecordError(
            f"wind-on record taken at {wind_on.speed_m_s:g} m/s: expected the run config's "
            f"flight.speed_m_s = {speed:g} m/s (the model's aerodynamics are at that speed)"
        )
    check_load_record(wind_on, excitation, envelope)
    on = fit_wind_on(wing, structure, measured_response(wind_on, excitation, 0.0), limits)
    factor = on.value("lift_slope_factor")
    name, named_factor = named_lift_slope(config, factor)
    parameters = dataclasses.replace(structure, lift_slope_factor=factor)
    return SpecimenFit(parameters, off, on, name, named_factor)


def check_fit(fit: SpecimenFit, limits: Limits = Limits()) -> None:
    """Refuse a fit that does not describe its record or leaves a parameter undetermined
    (:class:`RecordError`, module docstring)."""
    _refuse_unsure(fit.wind_off, limits, "wind off")
    if fit.wind_on is not None:
        _refuse_unsure(fit.wind_on, limits, "wind on")


def corrected_wing(config: RunConfig, fit: SpecimenFit) -> BeamConfig:
    """The model's wing with the identified factors (what a run's ``wing:`` takes)."""
    p = fit.parameters
    return scaled_wing(
        config.wing,
        bending=p.bending,
        torsion=p.torsion,
        mass=p.mass,
        name=f"{config.wing.name} (identified)",
    )


def corrected_config(config: RunConfig, fit: SpecimenFit) -> RunConfig:
    """``config`` with the model corrected (``wing``, ``structure.damping_ratio``, ``aero``'s
    lift slope) and its ``specimen`` section pinned to the simulated tunnel's own wing, damping
    and lift slope, so that the tunnel is the same wing as before the correction."""
    tunnel = specimen_config(config)
    p = fit.parameters
    out = dataclasses.replace(config, wing=corrected_wing(config, fit))
    out = with_changes(
        out,
        structure={"damping_ratio": p.damping_ratio},
        aero={"lift_slope": fit.lift_slope, "lift_slope_factor": fit.lift_slope_factor},
    )
    specimen = dataclasses.replace(
        config.specimen,
        wing=tunnel.wing,
        bending_stiffness_factor=1.0,
        torsion_stiffness_factor=1.0,
        mass_factor=1.0,
        damping_ratio=tunnel.structure.damping_ratio,
        lift_slope=tunnel.aero.lift_slope,
    )
    if tunnel.aero.lift_slope_factor != 1.0:  # the specimen section has no factor of its own
        raise RecordError(
            "the tunnel's specimen has aero.lift_slope_factor "
            f"{tunnel.aero.lift_slope_factor:g}: the specimen section cannot pin it"
        )
    return dataclasses.replace(out, specimen=specimen)


def aeroelastic_modes(parts: Parts, n: int | None = None) -> list[dict[str, float]]:
    """The platform-mounted wing's (root held) lowest oscillatory modes: frequency (Hz) and
    damping ratio from the eigenvalues of its state matrix (wind off: the structure's)."""
    eig = np.linalg.eigvals(platform_wing(parts).a)
    pairs = eig[eig.imag > 1e-6]
    pairs = pairs[np.argsort(np.abs(pairs))]
    n = n or parts.n_modes
    return [
        {
            "frequency_hz": float(abs(lam) / (2 * math.pi)),
            "damping_ratio": float(-lam.real / abs(lam)),
        }
        for lam in pairs[:n]
    ]
