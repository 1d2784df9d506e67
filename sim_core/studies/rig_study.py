"""A pre-test study of random rigs: how wrong a feedback run is on a rig that is not its preset,
and how right after identifying the rig from a pre-test record.

:func:`draw_rigs` draws rigs around a preset (each axis on its own: delay, natural frequency and
damping each uniform within ``+-spread`` of the preset's, the delay rounded to whole loop periods,
which is all the simulated platform takes; seeded). For each rig :func:`study_rig`

1. runs the config's feedback run (:func:`~sim_core.studies.simulation.simulate_hybrid`) on the
   rig with the compensator told the preset's nominal values (what a lab that trusts the preset
   does);
2. identifies the rig from a pre-test multisine record, the offline ``platform identify``
   (:func:`~sim_core.studies.identify.record_offline` and
   :func:`~sim_core.studies.identify.identify` on that rig, measurement noise included);
3. runs again with the identified platform as the compensator's assumed platform;

and reports the drawn and identified values, the root-moment normalised peak error against free
flight before and after, and the run's own estimate of it (``summary["fidelity"]``).
"""

from __future__ import annotations

import dataclasses
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.loop.platform_config import PlatformConfig, ServoAxisConfig
from sim_core.loop.simulated_platform import Platform
from sim_core.run_config import RunConfig
from sim_core.studies.identify import check_fits, identify, record_offline
from sim_core.studies.multisine import ExcitationConfig, design_excitation
from sim_core.studies.simulation import simulate_hybrid

ERROR = "moment_x_nm"
"""The figure the study judges by: the root bending moment."""


def draw_rigs(
    n: int,
    *,
    seed: int = 0,
    preset: str = "servo_hydraulic",
    spread: float = 0.3,
    period_s: float = 0.001,
) -> list[PlatformConfig]:
    """``n`` rigs around ``preset``: per axis delay, natural frequency and damping each times a
    factor uniform in ``[1 - spread, 1 + spread]`` (``numpy.random.default_rng(seed)``), the delay
    rounded to whole periods of ``period_s``; each rig its own measurement-noise seed."""
    rng = np.random.default_rng(seed)
    base = PlatformConfig.preset(preset)
    rigs = []
    for i in range(n):
        servos = []
        for servo in base.servos():
            delay, f_n, zeta = rng.uniform(1 - spread, 1 + spread, 3)
            periods = max(round(servo.delay_s * delay / period_s), 0)
            servos.append(
                dataclasses.replace(
                    servo,
                    delay_s=periods * period_s,
                    natural_frequency_hz=servo.natural_frequency_hz * f_n,
                    damping_ratio=servo.damping_ratio * zeta,
                )
            )
        rigs.append(
            dataclasses.replace(base, heave_servo=servos[0], pitch_servo=servos[1], seed=i + 1)
        )
    return rigs


def identify_rig(
    platform: PlatformConfig,
    period_s: float,
    excitation: ExcitationConfig | None = None,
) -> AssumedPlatform:
    """The rig identified offline from a multisine record (``platform identify``); a refused
    record raises :class:`~sim_core.errors.RecordError`."""
    design = design_excitation(excitation or ExcitationConfig(), platform.limits(), period_s)
    record = record_offline(Platform(platform, period_s), design)
    model, fits = identify(
        record, design, platform.limits(), source="hybrid-tunnel platform identify, offline"
    )
    check_fits(fits)
    return model


def _axes(servos: Sequence[ServoAxisConfig]) -> dict[str, list[float]]:
    return {
        "delay_s": [s.delay_s for s in servos],
        "natural_frequency_hz": [s.natural_frequency_hz for s in servos],
        "damping_ratio": [s.damping_ratio for s in servos],
    }


def _assumed_axes(model: AssumedPlatform) -> dict[str, list[float | None]]:
    return {
        "delay_s": [a.delay_s for a in model.axes()],
        "natural_frequency_hz": [a.natural_frequency_hz for a in model.axes()],
        "damping_ratio": [a.damping_ratio for a in model.axes()],
    }


def _figures(config: RunConfig) -> dict[str, Any]:
    summary = simulate_hybrid(config).summary
    fidelity = summary.get("fidelity") or {}
    estimate = (fidelity.get("estimated_error") or {}).get(ERROR)
    return {
        "error": summary[f"vs_freeflight_{ERROR}"]["normalized_peak_error"],
        "estimated_error": estimate,
        "fault": summary["fault"],
    }


@dataclass(frozen=True)
class RigResult:
    """One rig of the study: drawn and identified values, errors before and after."""

    rig: dict[str, list[float]]
    identified: dict[str, list[float | None]]
    nominal: dict[str, Any]
    """The run with the compensator told the preset's values: ``error``, ``estimated_error``,
    ``fault``."""
    corrected: dict[str, Any]
    """The run with the identified platform."""


def study_rig(
    config: RunConfig,
    platform: PlatformConfig,
    nominal: AssumedPlatform,
    excitation: ExcitationConfig | None = None,
) -> RigResult:
    """One rig: the run told ``nominal``, the identification, the run told the identified rig."""
    period_s = config.loop.period_s
    on_rig = dataclasses.replace(config, platform=platform)

    def told(model: AssumedPlatform) -> RunConfig:
        compensation = dataclasses.replace(config.compensation, assumed_platform=model)
        return dataclasses.replace(on_rig, compensation=compensation)

    before = _figures(told(nominal))
    identified = identify_rig(platform, period_s, excitation)
    after = _figures(told(identified))
    return RigResult(_axes(platform.servos()), _assumed_axes(identified), before, after)


def rig_study(
    config: RunConfig,
    n: int,
    *,
    seed: int = 0,
    preset: str = "servo_hydraulic",
    spread: float = 0.3,
    excitation: ExcitationConfig | None = None,
    progress: Callable[[int, RigResult], None] | None = None,
) -> list[RigResult]:
    """:func:`study_rig` on ``n`` rigs of :func:`draw_rigs`, the compensator first told the
    preset's nominal values."""
    nominal = AssumedPlatform.from_platform(PlatformConfig.preset(preset), f"preset {preset}")
    results = []
    rigs = draw_rigs(n, seed=seed, preset=preset, spread=spread, period_s=config.loop.period_s)
    for i, platform in enumerate(rigs):
        result = study_rig(config, platform, nominal, excitation)
        results.append(result)
        if progress is not None:
            progress(i, result)
    return results


def statistics_of(results: Sequence[RigResult]) -> dict[str, dict[str, float]]:
    """Median and worst of the error before and after identification."""
    out = {}
    for label in ("nominal", "corrected"):
        errors = [getattr(r, label)["error"] for r in results]
        out[label] = {"median": statistics.median(errors), "worst": max(errors)}
    return out
