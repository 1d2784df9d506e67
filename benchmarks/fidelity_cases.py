"""Can I trust this run? The run's own fidelity estimate against its true error, case by case.

Offline ``simulate hybrid`` (the default gust, 2 s) on the cases a lab meets: a delay the
compensator is not told, unequal axes, rigs drawn at random around a preset with the compensator
told the nominal rig (``sim_core.studies.rig_study.draw_rigs``; these with the embedded default's
specimen, the wing as built), and a specimen 10-15 % unlike its model or stalling in the gust. For
each: the true normalised peak error of the root moment against the specimen's free flight (which a
rig cannot see), the run's own estimate (sim_core.run.fidelity, from what a rig measures), whether
the run was flagged out of tolerance (5 %), and the final state. Prints a Markdown table (README,
"Can I trust this run?").

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/fidelity_cases.py [--random N] [--seed S]
        [--only TEXT]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import sys
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


from sim_core.config.specimen import SpecimenConfig
from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.loop.platform_config import PlatformConfig
from sim_core.run_config import RunConfig, load_run_config, with_changes
from sim_core.studies.rig_study import draw_rigs
from sim_core.studies.simulation import simulate_hybrid

Case = tuple[str, Callable[[], RunConfig]]


def _on(platform: PlatformConfig, **sections: dict[str, object]) -> RunConfig:
    config = dataclasses.replace(load_run_config(), platform=platform)
    return with_changes(config, **sections) if sections else config


def _specimen(platform: PlatformConfig, specimen: dict[str, object]) -> RunConfig:
    """A specimen this far from the model, and nothing else (not the default's as built)."""
    config = dataclasses.replace(load_run_config(), platform=platform)
    return dataclasses.replace(config, specimen=SpecimenConfig(**specimen))  # type: ignore[arg-type]


def cases(n_random: int, seed: int) -> list[Case]:
    base = load_run_config().platform
    out: list[Case] = []
    for ms in (3, 5, 8, 11):
        rig = base.with_servos(heave={"delay_s": ms / 1e3}, pitch={"delay_s": ms / 1e3})
        # the compensator told the rig exactly (its own servo model) but for a 1 ms delay
        told = AssumedPlatform.from_platform(rig, "told 1 ms").scaled(delay=1.0 / ms)
        out.append(
            (
                f"unknown delay: rig {ms} ms, told 1 ms",
                lambda r=rig, t=told: _on(r, compensation={"assumed_platform": t}),
            )
        )
    unequal = PlatformConfig.preset("servo_hydraulic").with_servos(
        heave={"delay_s": 0.006, "natural_frequency_hz": 25.0},
        pitch={"delay_s": 0.015, "natural_frequency_hz": 10.0},
    )
    out.append(("unequal axes 6 ms/25 Hz, 15 ms/10 Hz, identified", lambda: _on(unequal)))
    for preset in ("servo_hydraulic", "electric_hexapod"):
        rig = PlatformConfig.preset(preset)
        for label, specimen in (
            ("15 % stiffer", {"bending_stiffness_factor": 1.15, "torsion_stiffness_factor": 1.15}),
            ("15 % softer", {"bending_stiffness_factor": 0.85, "torsion_stiffness_factor": 0.85}),
            ("10 % heavier", {"mass_factor": 1.10}),
            ("lift slope 2 pi", {"lift_slope": "two_pi"}),
            ("stall at 8 deg, trimmed at 7.5 deg", {"stall_angle_deg": 8.0, "trim_angle_deg": 7.5}),
        ):
            out.append((f"specimen {label}, {preset}", lambda r=rig, s=specimen: _specimen(r, s)))
    told = AssumedPlatform.from_platform(PlatformConfig.preset("servo_hydraulic"), "nominal")
    for i, rig in enumerate(draw_rigs(n_random, seed=seed)):
        h, p = rig.servos()
        label = (
            f"random rig {i}: heave {1e3 * h.delay_s:.0f} ms/{h.natural_frequency_hz:.1f} Hz, "
            f"pitch {1e3 * p.delay_s:.0f} ms/{p.natural_frequency_hz:.1f} Hz"
        )
        out.append((label, lambda r=rig: _on(r, compensation={"assumed_platform": told})))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--random", type=int, default=20, help="random rigs (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random rigs")
    parser.add_argument("--only", default="", help="only the cases whose label contains this")
    args = parser.parse_args()
    print("| case | true error | estimate | flagged (> 5 %) | final state |")
    print("|---|---|---|---|---|")
    ratios, misses = [], 0
    for label, make in cases(args.random, args.seed):
        if args.only not in label:
            continue
        summary = simulate_hybrid(make()).summary
        true = summary["vs_freeflight_moment_x_nm"]["normalized_peak_error"]
        fidelity = summary["fidelity"]
        estimate = fidelity["estimated_error"]["moment_x_nm"]
        flagged = not fidelity["within_tolerance"]
        close = abs(estimate - true) <= 0.015 or true / 1.5 <= estimate <= 1.5 * true
        wrong_flag = (true > fidelity["tolerance"] and not flagged) or (true < 0.03 and flagged)
        misses += int(not close or wrong_flag)
        ratios.append(estimate / true if true > 0 else float("nan"))
        print(
            f"| {label} | {100 * true:.2f} % | {100 * estimate:.2f} % | "
            f"{'yes' if flagged else 'no'} | {summary['final_state']} |",
            flush=True,
        )
    finite = [r for r in ratios if not math.isnan(r)]
    print(
        f"\n{len(ratios)} cases; estimate / true: median {statistics.median(finite):.3f}, "
        f"range {min(finite):.3f} to {max(finite):.3f}; {misses} outside a factor 1.5 (or 1.5 "
        "points) or wrongly flagged"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
