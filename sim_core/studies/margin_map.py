"""Stability and root-moment error of the hybrid loop over a delay the compensator is not told.

The run config's rig, plus an *unknown* extra transport delay on heave, on pitch or on both
(the other axis as configured); the compensator keeps what it is told (the config's assumed
platform, times ``1 - model_error`` in delay and natural frequency: a wrong model); the
simulated tunnel's wing is a *specimen* that differs from the model's (``tunnel_parts``: the
wing as built by default, :func:`sim_core.studies.compensation_table.wing_as_built`; several
specimens give the mismatch axis of the map). Per specimen and axes:

- per extra delay of the grid: the spectral radius of the linearised loop
  (:mod:`sim_core.studies.compensated_stability`) and the normalised peak error of the root
  bending moment of an offline run (:func:`sim_core.studies.simulation.simulate_hybrid`)
  against the free flight of that specimen;
- the stable regions over the extra delay (a wrong model or specimen makes them more than one
  interval), from the linearised loop in whole periods;
- the *error margin*: the largest extra delay whose run keeps the root-moment error within the
  tolerance, from direct runs of the run config (its own loop period; a delay between two
  periods is the platform's fractional delay, :func:`sim_core.loop.platform_config.delay_periods`),
  scanned every ``coarse_step_s`` and refined by bisection to ``resolution_s``. A run that faults
  counts as beyond the tolerance.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sim_core.aero.stall import StallLaw
from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.model.assembly import Parts, build_parts
from sim_core.run_config import RunConfig
from sim_core.studies.compensated_stability import (
    AXIS_SETS,
    GROWTH_TOLERANCE,
    Axes,
    delay_scan,
    spectral_radius,
    with_delays,
)
from sim_core.studies.compensation_table import tunnel_parts as wing_as_built_parts
from sim_core.studies.simulation import RunResult, simulate_freeflight, simulate_hybrid

Progress = Callable[[int, int], None]
DEFAULT_TOLERANCE = 0.05
"""Root-moment normalised peak error within which a run is trusted (the issue's 5 %)."""


def assumed_platform(config: RunConfig, model_error: float = 0.0) -> AssumedPlatform:
    """What the compensator is told: the config's assumed platform, its delay and natural
    frequency times ``1 - model_error`` (0.3: 30 % low)."""
    assumed = config.compensation.assumed(config.platform)
    if model_error:
        factor = 1.0 - model_error
        assumed = assumed.scaled(delay=factor, natural_frequency=factor)
    return assumed


def with_unknown_delay(
    config: RunConfig, extra_s: float, axes: Axes, assumed: AssumedPlatform
) -> RunConfig:
    """``config`` with ``extra_s`` added to the delay of ``axes``, the compensator told
    ``assumed`` (which does not follow the extra delay)."""
    delays = [
        s.delay_s + extra_s if i in AXIS_SETS[axes] else None
        for i, s in enumerate(config.platform.servos())
    ]
    platform = with_delays(config.platform, delays)
    comp = dataclasses.replace(config.compensation, assumed_platform=assumed)
    return dataclasses.replace(config, platform=platform, compensation=comp)


def root_moment_error(result: RunResult) -> float:
    """The run's root-moment normalised peak error against its reference; ``inf`` when it
    faulted (the run cannot be trusted, whatever its error so far)."""
    if result.summary["fault"]:
        return math.inf
    return float(result.summary["vs_freeflight_moment_x_nm"]["normalized_peak_error"])


def error_margin(
    config: RunConfig,
    parts: Parts,
    tunnel: Parts,
    *,
    axes: Axes = "both",
    model_error: float = 0.0,
    tolerance: float = DEFAULT_TOLERANCE,
    resolution_s: float = 0.0005,
    coarse_step_s: float = 0.002,
    max_extra_s: float = 0.03,
) -> dict[str, Any]:
    """The largest unknown extra delay on ``axes`` whose direct run keeps the root-moment error
    within ``tolerance`` (module docstring): ``largest_unknown_delay_s`` (None when the run
    without extra delay is beyond it already), ``exceeded_from_s`` (the smallest extra delay
    checked beyond it, None if none up to ``max_extra_s``), the runs checked and their period."""
    if not resolution_s > 0:
        raise ValueError(f"resolution_s = {resolution_s!r}: expected a number > 0 (s)")
    assumed = assumed_platform(config, model_error)
    reference = simulate_freeflight(config, tunnel)
    checked: dict[int, float] = {}  # in units of the resolution

    def error(units: int) -> float:
        if units not in checked:
            run = with_unknown_delay(config, units * resolution_s, axes, assumed)
            result = simulate_hybrid(run, parts, reference=reference, tunnel_parts=tunnel)
            checked[units] = root_moment_error(result)
        return checked[units]

    step = max(1, round(coarse_step_s / resolution_s))
    last = round(max_extra_s / resolution_s)
    scan = sorted({*range(0, last, step), last})
    high = next((n for n in scan if error(n) > tolerance), None)
    low: int | None = None
    if high is None:
        low = last
    elif high > 0:
        low = scan[scan.index(high) - 1]
        while high - low > 1:  # low within the tolerance, high beyond
            mid = (low + high) // 2
            if error(mid) > tolerance:
                high = mid
            else:
                low = mid
    return {
        "axes": axes,
        "tolerance": tolerance,
        "largest_unknown_delay_s": None if low is None else low * resolution_s,
        "exceeded_from_s": None if high is None else high * resolution_s,
        "within_scan": high is not None,
        "scan_max_s": last * resolution_s,
        "resolution_s": resolution_s,
        "loop_period_s": config.loop.period_s,
        "checked": [[n * resolution_s, checked[n]] for n in sorted(checked)],
    }


def stiffer(parts: Parts, factor: float) -> Parts:
    """``parts`` with the wing's bending and torsional stiffness (EI flap and lag, GJ) times
    ``factor``: a specimen stiffer (``> 1``) or softer than ``parts``'s."""
    from sim_core.studies.compensation_table import wing_as_built

    wing = wing_as_built(parts.config.wing, bending=factor, torsion=factor, mass=1.0)
    wing = dataclasses.replace(wing, name=f"{parts.config.wing.name} x{factor:g} stiffness")
    return build_parts(dataclasses.replace(parts.config, wing=wing))


Mapper = Callable[[Callable[[Any], Any], Sequence[Any]], Iterable[Any]]
"""Runs a function over a list of items and yields the results in the items' order: the builtin
``map`` (one process), or one that spreads them over processes or machines (the command line's
Dask cluster). Every item is independent and deterministic, so the map does not depend on it."""


@functools.lru_cache(maxsize=8)
def _parts(config: RunConfig, stall: StallLaw | None = None) -> Parts:
    """The parts of ``config`` (with ``stall``), built once per process: a task carries configs,
    small to send to a worker, and its process builds the parts they make."""
    parts = build_parts(config)
    return parts if stall is None else dataclasses.replace(parts, stall=stall)


@functools.lru_cache(maxsize=8)
def _reference(config: RunConfig, specimen: RunConfig, stall: StallLaw | None) -> RunResult:
    """The free flight of the specimen every cell of a case is judged by, once per process."""
    return simulate_freeflight(config, _parts(specimen, stall))


@dataclass(frozen=True)
class _Task:
    """One independent piece of the map: a cell (``extra`` set), or a case's stable-region scan
    (``kind`` ``scan``) or error margin (``margin``). It carries configs, not parts
    (:func:`_parts`)."""

    kind: str
    config: RunConfig
    told: RunConfig
    specimen_config: RunConfig
    specimen_stall: StallLaw | None
    axes: Axes
    assumed: AssumedPlatform
    extra: float = 0.0
    model_error: float = 0.0
    tolerance: float = DEFAULT_TOLERANCE
    resolution_s: float = 0.0005
    max_extra_s: float = 0.03


def _run(task: _Task) -> Any:
    """A task's result: (spectral radius, root-moment error) of a cell, a scan, a margin."""
    parts = _parts(task.config)
    specimen = _parts(task.specimen_config, task.specimen_stall)
    if task.kind == "cell":
        run = with_unknown_delay(task.config, task.extra, task.axes, task.assumed)
        delays = [s.delay_s for s in run.platform.servos()]
        radius = spectral_radius(task.told, parts, delays, known=False, tunnel_parts=specimen)
        reference = _reference(task.config, task.specimen_config, task.specimen_stall)
        result = simulate_hybrid(run, parts, reference=reference, tunnel_parts=specimen)
        return radius, root_moment_error(result)
    if task.kind == "scan":
        return delay_scan(
            task.told,
            parts,
            axes=task.axes,
            known=False,
            tunnel_parts=specimen,
            max_delay_s=task.max_extra_s,
            coarse_step_s=0.005,
            extra=True,
        )
    return error_margin(
        task.config,
        parts,
        specimen,
        axes=task.axes,
        model_error=task.model_error,
        tolerance=task.tolerance,
        resolution_s=task.resolution_s,
        max_extra_s=task.max_extra_s,
    )


def margin_map(
    config: RunConfig,
    extra_delays_s: Sequence[float],
    *,
    tunnel_parts: Parts | None = None,
    specimens: Mapping[str, Parts] | None = None,
    axes: Sequence[Axes] = ("both", "heave", "pitch"),
    model_error: float = 0.0,
    tolerance: float = DEFAULT_TOLERANCE,
    resolution_s: float = 0.0005,
    max_extra_delay_s: float = 0.03,
    progress: Progress | None = None,
    mapper: Mapper = map,
) -> dict[str, Any]:
    """The map of the module docstring: per specimen (``specimens`` by name; default the one
    ``tunnel_parts``, the wing as built when None) and per ``axes``, the cells over
    ``extra_delays_s``, the stable regions and the error margin; every cell, scan and margin an
    independent task of ``mapper`` (:data:`Mapper`)."""
    if specimens is None:
        tunnel = tunnel_parts or wing_as_built_parts(config)
        specimens = {tunnel.config.wing.name: tunnel}
    assumed = assumed_platform(config, model_error)
    told = dataclasses.replace(
        config, compensation=dataclasses.replace(config.compensation, assumed_platform=assumed)
    )
    tasks: list[_Task] = []
    keys: list[tuple[str, Axes]] = []

    def task(kind: str, specimen: Parts, which: Axes, extra: float = 0.0) -> _Task:
        return _Task(
            kind,
            config,
            told,
            specimen.config,
            specimen.stall,
            which,
            assumed,
            extra=extra,
            model_error=model_error,
            tolerance=tolerance,
            resolution_s=resolution_s,
            max_extra_s=max_extra_delay_s,
        )

    for name, specimen in specimens.items():
        for which in axes:
            keys.append((name, which))
            tasks += [task("cell", specimen, which, extra) for extra in extra_delays_s]
            tasks += [task("scan", specimen, which), task("margin", specimen, which)]
    # the margins (a bisection of runs each) first: spread over workers, the long tasks go out
    # before the short cells fill the gaps; the results go back to their tasks' places
    order = sorted(range(len(tasks)), key=lambda i: tasks[i].kind != "margin")
    results: list[Any] = [None] * len(tasks)
    spread = mapper(_run, [tasks[i] for i in order])
    for done, (i, result) in enumerate(zip(order, spread, strict=True)):
        results[i] = result
        if progress is not None:
            progress(done + 1, len(tasks))
    cases: list[dict[str, Any]] = []
    per_case = len(extra_delays_s) + 2
    for c, (name, which) in enumerate(keys):
        chunk = results[c * per_case : (c + 1) * per_case]
        cells, scan, margin = chunk[:-2], chunk[-2], chunk[-1]
        radius = [r for r, _ in cells]
        cases.append(
            {
                "specimen": name,
                "axes": which,
                "spectral_radius": radius,
                "stable": [r <= 1.0 + GROWTH_TOLERANCE for r in radius],
                "root_moment_normalized_peak_error": [e for _, e in cells],
                "stable_regions_s": scan["stable_regions_s"],
                "stable_over_scan": scan["stable_over_scan"],
                "error_margin": margin,
            }
        )
    return {
        "extra_delay_s": list(extra_delays_s),
        "axes": list(axes),
        "specimens": list(specimens),
        "model_error": model_error,
        "tolerance": tolerance,
        "compensation": config.compensation.delay if config.compensation.enabled else "none",
        "platform_delay_s": [s.delay_s for s in config.platform.servos()],
        "assumed_delay_s": [a.delay_s for a in assumed.axes()],
        "assumed_natural_frequency_hz": [a.natural_frequency_hz for a in assumed.axes()],
        "scan_max_s": max_extra_delay_s,
        "cases": cases,
    }
