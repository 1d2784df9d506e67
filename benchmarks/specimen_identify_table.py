"""The table of docs/specimen_identify.md: per specimen, the root-moment error of the hybrid run
before and after the model is corrected by specimen identification, and the identified factors
beside the true ones.

On ``servo_hydraulic`` (12 ms, 12 Hz; the compensator told that rig), default 1-cosine gust, 2 s;
the specimens of issue 18 (15 % stiffer, 15 % softer, 10 % heavier, lift slope 2 pi against the
model's finite-span value, a stall at 8 deg trimmed at 7.5 deg). The pre-test is ``hybrid-tunnel
specimen identify``'s default (lines 0.5-50 Hz, 4 analysed periods, settling from the model's first
mode, envelope 0.2) unless the options say otherwise. Prints a markdown table and one JSON line per
case.

Run: ``python benchmarks/specimen_identify_table.py`` (about a minute).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

from sim_core.hybrid.specimen import specimen_config
from sim_core.loop.platform_config import PlatformConfig
from sim_core.run_config import load_run_config, with_changes
from sim_core.studies.multisine import ExcitationConfig, design_excitation
from sim_core.studies.simulation import simulate_hybrid
from sim_core.studies.specimen_identify import check_fit, corrected_config, identify_specimen
from sim_core.studies.specimen_record import record_pretest, settle_periods

CASES = {
    "15 % stiffer": {"bending_stiffness_factor": 1.15, "torsion_stiffness_factor": 1.15},
    "15 % softer": {"bending_stiffness_factor": 0.85, "torsion_stiffness_factor": 0.85},
    "10 % heavier": {"mass_factor": 1.10},
    "lift slope 2 pi": {"lift_slope": "two_pi"},
    "stall at 8 deg, trimmed at 7.5 deg": {"stall_angle_deg": 8.0, "trim_angle_deg": 7.5},
}


def _error(config) -> tuple[float, str]:  # type: ignore[no-untyped-def]
    summary = simulate_hybrid(config).summary
    error = summary["vs_freeflight_moment_x_nm"]["normalized_peak_error"]
    return error, "fault" if summary["fault"] or summary["guard_fault"] else "stable"


def _case(base, specimen: dict, args: argparse.Namespace) -> dict:  # type: ignore[no-untyped-def]
    """One specimen: identified from its records, run before and after the correction."""
    config = with_changes(base, specimen=specimen)
    excitation_config = ExcitationConfig(
        f_max_hz=args.f_max,
        n_periods=args.periods,
        n_settle_periods=settle_periods(config, ExcitationConfig().f_min_hz),
    )
    excitation = design_excitation(
        excitation_config, config.platform.limits(), config.loop.period_s
    )
    start = time.perf_counter()
    off = record_pretest(config, excitation, wind_on=False)
    on = record_pretest(config, excitation, wind_on=True)
    fit = identify_specimen(config, off, on, excitation)
    check_fit(fit)
    seconds = time.perf_counter() - start
    before, before_state = _error(config)
    corrected = corrected_config(config, fit)
    after, after_state = _error(corrected)
    p, std = fit.parameters, fit.wind_off.std
    return {
        "before": before,
        "before_state": before_state,
        "after": after,
        "after_state": after_state,
        "bending": (p.bending, std[0], config.specimen.bending_stiffness_factor),
        "torsion": (p.torsion, std[1], config.specimen.torsion_stiffness_factor),
        "mass": (p.mass, std[2], config.specimen.mass_factor),
        "damping": (p.damping_ratio, std[3], config.structure.damping_ratio),
        "lift_slope_per_rad": (
            corrected.aero.lift_slope_per_rad(),
            specimen_config(config).aero.lift_slope_per_rad(),
        ),
        "lift_slope_written": fit.lift_slope,
        "record_s": 2 * excitation.n_ticks * excitation.period_s,
        "identify_wall_s": seconds,
    }


def _print_table(rows: list[dict]) -> None:
    print()
    print("| specimen | before | after | bending | torsion | mass | damping | lift slope [1/rad] |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:

        def cell(key: str, r: dict = r, digits: int = 3) -> str:
            value, std, true = r[key]
            return f"{value:.{digits}f} +- {std:.{digits}f} ({true:g})"

        slope, true_slope = r["lift_slope_per_rad"]
        unstable = " (unstable)" if r["before_state"] != "stable" else ""
        print(
            f"| {r['case']} | {100 * r['before']:.1f} %{unstable} | {100 * r['after']:.2f} % | "
            f"{cell('bending')} | {cell('torsion')} | {cell('mass')} | "
            f"{cell('damping', digits=4)} | {slope:.3f} ({true_slope:.3f}) |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="servo_hydraulic")
    parser.add_argument("--periods", type=int, default=ExcitationConfig().n_periods)
    parser.add_argument("--f-max", type=float, default=50.0)
    parser.add_argument("--only", default="", help="only the specimens whose name contains this")
    args = parser.parse_args()
    base = dataclasses.replace(load_run_config(), platform=PlatformConfig.preset(args.preset))
    rows = []
    for name, specimen in CASES.items():
        if args.only not in name:
            continue
        row = {"case": name, **_case(base, specimen, args)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    _print_table(rows)


if __name__ == "__main__":
    main()
