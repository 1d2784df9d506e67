"""Random rigs corrected by identification from a pre-test record (issue 18's acceptance).

For ``--rigs`` rigs drawn around ``--preset`` (each axis on its own: delay, natural frequency and
damping within +-``--spread``, the delay rounded to whole loop periods; ``--seed``), the default
gust runs offline (``simulate_hybrid``) on the rig with the compensator told the preset's nominal
values, the rig is identified from an offline multisine record (``platform identify``), and the
gust runs again with the identified platform (:mod:`sim_core.studies.rig_study`). Prints a table:
per rig the drawn and identified delay (ms), natural frequency (Hz) and damping of heave and
pitch, the root-moment normalised peak error against free flight before and after, and the
run's own estimate of it (``summary["fidelity"]``); then the median and the worst before and
after, against the goal (after: median <= 3 %, worst <= 5 %). ``--json`` prints the rows as JSON.

Run: ``python benchmarks/random_rigs_identified.py`` (20 rigs, about 3 minutes on one core).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from sim_core.run_config import load_run_config
from sim_core.studies.multisine import ExcitationConfig
from sim_core.studies.rig_study import RigResult, rig_study, statistics_of

GOAL = {"median": 0.03, "worst": 0.05}


def _pct(value: float | None) -> str:
    return "   -  " if value is None else f"{100 * value:6.2f}"


def _axis(values: dict[str, list], axis: int) -> str:  # type: ignore[type-arg]
    f_n = values["natural_frequency_hz"][axis]
    f_text = "  none" if f_n is None else f"{f_n:6.2f}"
    return f"{1e3 * values['delay_s'][axis]:5.2f} {f_text} {values['damping_ratio'][axis]:5.3f}"


def _row(i: int, r: RigResult) -> str:
    drawn = " | ".join(_axis(r.rig, a) for a in (0, 1))
    found = " | ".join(_axis(r.identified, a) for a in (0, 1))
    return (
        f"{i:3d}  {drawn}  ->  {found}  "
        f"{_pct(r.nominal['error'])} {_pct(r.nominal['estimated_error'])}  "
        f"{_pct(r.corrected['error'])} {_pct(r.corrected['estimated_error'])}"
        + ("" if r.corrected["fault"] is None else f"  fault: {r.corrected['fault']}")
    )


HEADER = (
    "rig  drawn heave: ms Hz zeta | pitch            ->  identified heave | pitch"
    "                     before%  est%   after%  est%"
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rigs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--preset", default="servo_hydraulic")
    parser.add_argument("--spread", type=float, default=0.3)
    parser.add_argument("--duration", type=float, default=None, help="run length (s)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    config = load_run_config()
    if args.duration is not None:
        config = dataclasses.replace(
            config, loop=dataclasses.replace(config.loop, duration_s=args.duration)
        )
    if not args.json:
        print(HEADER)

    def show(i: int, result: RigResult) -> None:
        if not args.json:
            print(_row(i, result), flush=True)

    results = rig_study(
        config,
        args.rigs,
        seed=args.seed,
        preset=args.preset,
        spread=args.spread,
        excitation=ExcitationConfig(),
        progress=show,
    )
    stats = statistics_of(results)
    if args.json:
        rows = [dataclasses.asdict(r) for r in results]
        print(json.dumps({"rigs": rows, "statistics": stats, "goal": GOAL}, indent=2))
    else:
        for label in ("nominal", "corrected"):
            s = stats[label]
            print(f"{label:9s}: median {_pct(s['median'])} %, worst {_pct(s['worst'])} %")
        ok = all(stats["corrected"][k] <= GOAL[k] for k in GOAL)
        print(
            f"goal after identification (median <= 3 %, worst <= 5 %): {'met' if ok else 'NOT met'}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
