"""Realtime feedback on the rig presets without SCHED_FIFO: does the loop end done, how close?

Each run is ``hybrid-tunnel run feedback --clock realtime --rt-priority 0`` of the embedded
default with the platform preset ``--rig`` (a run config written beside the runs: the default
with ``platform: {preset: RIG}``), compensated as configured (the default) and, with
``--bare``, also the bare loop (``--no-compensation``) side by side. ``--specimen KEY=VALUE``
(repeatable) sets the run config's ``specimen:`` section, the wing in the simulated tunnel as it
really is (e.g. ``bending_stiffness_factor=0.9``; docs/run_config.md), so the model does not know
the specimen. Printed per run: the end state and the exit code, the normalised peak errors of root
bending moment, heave and pitch against (the specimen's) free flight over the test, the run's own
estimate of its root-moment error (summary ``fidelity``) and its verdict, the platform's ticks
caught up after a late timer call and the latency from the balance stamp to the setpoint; then the
medians, how many runs met issue 13's bounds (electric hexapod: 3 % moment, 4 % heave and pitch;
servo-hydraulic: 5 % each), and how many met issue 18's: done within the tolerance, or flagged
out of tolerance (exit 7).

    .venv/bin/python benchmarks/realtime_rigs.py --runs 3 --rig electric_hexapod --bare
    .venv/bin/python benchmarks/realtime_rigs.py --runs 3 --specimen bending_stiffness_factor=0.9 \
        --specimen torsion_stiffness_factor=0.9 --out /tmp/realtime_specimen

No assertions: it prints figures (the machine is shared; the closing note quotes them).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parent.parent
CLI = (sys.executable, "-m", "ros_nodes.cli.main")
ERRORS = ("moment_x_nm", "heave_m", "pitch_rad")
BOUNDS = {
    "electric_hexapod": {"moment_x_nm": 0.03, "heave_m": 0.04, "pitch_rad": 0.04},
    "servo_hydraulic": {"moment_x_nm": 0.05, "heave_m": 0.05, "pitch_rad": 0.05},
}


def rig_config(rig: str, directory: Path, specimen: dict[str, Any] | None = None) -> Path:
    """The embedded default run config with the platform preset ``rig`` (and the ``specimen:``
    section given), written to a file."""
    data_dir = REPO / "sim_core" / "data"
    config = yaml.safe_load((data_dir / "default_run.yaml").read_text())
    config["wing"] = str(data_dir / config["wing"])
    config["platform"] = {"preset": rig}
    if specimen:
        config["specimen"] = {**(config.get("specimen") or {}), **specimen}
    path = directory / f"{rig}.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def one_run(config: Path, out: Path, bare: bool) -> dict[str, Any]:
    args = [*CLI, "run", "feedback", "--clock", "realtime", "--rt-priority", "0"]
    args += ["--config", str(config), "--out", str(out)]
    if bare:
        args.append("--no-compensation")
    done = subprocess.run(args, check=False, cwd=REPO, capture_output=True, text=True, timeout=300)
    summary_path = out / "latest" / "summary.json"
    if not summary_path.exists():
        return {"state": f"no summary (exit {done.returncode})", "errors": {}}
    summary = json.loads(summary_path.read_text())
    fidelity = summary.get("fidelity") or {}
    metrics = summary.get("j_metrics") or {}
    errors = {  # a run that diverged has no finite error (null in the summary)
        name: metrics[f"vs_freeflight_{name}"]["normalized_peak_error"] or float("inf")
        for name in ERRORS
        if f"vs_freeflight_{name}" in metrics
    }
    latency = summary.get("latency_balance_stamp_to_setpoint_publish") or {}
    timing = summary.get("platform_timing") or {}
    return {
        "state": summary.get("final_state"),
        "exit": done.returncode,
        "reason": summary.get("reason"),
        "estimate": (fidelity.get("estimated_error") or {}).get("moment_x_nm"),
        "tolerance": fidelity.get("tolerance"),
        "verdict": fidelity.get("verdict"),
        "errors": errors,
        "caught_up": timing.get("caught_up_ticks"),
        "ticks": timing.get("ticks"),
        "latency_p50_us": latency.get("p50_us"),
        "latency_p99_us": latency.get("p99_us"),
    }


def _line(label: str, run: dict[str, Any]) -> str:
    errors = " ".join(f"{k} {100 * v:.2f} %" for k, v in run["errors"].items())
    reason = f" ({run['reason']})" if run.get("reason") and run["state"] != "done" else ""
    p50, p99 = run.get("latency_p50_us"), run.get("latency_p99_us")
    latency = f"latency p50 {p50:.0f} / p99 {p99:.0f} us" if p50 is not None else ""
    estimate = run.get("estimate")
    fidelity = (
        f"estimate moment_x_nm {100 * estimate:.2f} % ({run['verdict']}); "
        if estimate is not None
        else ""
    )
    return (
        f"{label}: {run['state']}{reason}, exit {run.get('exit')}; {errors}; {fidelity}"
        f"caught up {run.get('caught_up')} of {run.get('ticks')} ticks; {latency}"
    )


def _medians(label: str, runs: list[dict[str, Any]], bounds: dict[str, float] | None) -> None:
    done = sum(r["state"] == "done" for r in runs)
    parts = []
    for name in ERRORS:
        values = [r["errors"][name] for r in runs if name in r["errors"]]
        if values:
            parts.append(f"{name} {100 * statistics.median(values):.2f} %")
    within = ""
    if bounds:
        ok = sum(
            r["state"] == "done"
            and all(r["errors"].get(k, float("inf")) <= b for k, b in bounds.items())
            for r in runs
        )
        within = f"; {ok} of {len(runs)} done within the bounds {bounds}"
    print(f"{label}: {done} of {len(runs)} done; medians {', '.join(parts)}{within}")
    trusted = sum(_trusted(r) for r in runs)
    print(
        f"{label}: {trusted} of {len(runs)} done within the tolerance (true root-moment error) "
        "or flagged out of tolerance (exit 7)"
    )


def _trusted(run: dict[str, Any]) -> bool:
    """Issue 18's acceptance for one run: it ended done with its true root-moment error within
    the run's tolerance, or it was flagged (ended done, out of tolerance, exit 7)."""
    if run["state"] != "done":
        return False
    if run.get("exit") == 7:
        return True
    tolerance = run.get("tolerance") or 0.05
    return run["errors"].get("moment_x_nm", float("inf")) <= tolerance


def _specimen(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs of the ``specimen:`` section, the values read as YAML scalars."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--specimen {item!r}: expected KEY=VALUE, e.g. mass_factor=1.1")
        out[key] = yaml.safe_load(value)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3, help="runs per variant (default 3)")
    parser.add_argument(
        "--rig", default="electric_hexapod", help="platform preset (default electric_hexapod)"
    )
    parser.add_argument("--bare", action="store_true", help="also the bare loop, side by side")
    parser.add_argument(
        "--specimen",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a field of the run config's specimen: section (repeatable), e.g. "
        "bending_stiffness_factor=0.9 or mass_factor=1.1",
    )
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="keep the runs here (default: temp)"
    )
    args = parser.parse_args(argv)
    specimen = _specimen(args.specimen)
    variants = [("compensated", False)] + ([("bare", True)] if args.bare else [])
    results: dict[str, list[dict[str, Any]]] = {label: [] for label, _ in variants}
    with tempfile.TemporaryDirectory(prefix="realtime_rigs_") as tmp:
        where = args.out or Path(tmp)
        where.mkdir(parents=True, exist_ok=True)
        config = rig_config(args.rig, where, specimen)
        for index in range(args.runs):
            for label, bare in variants:
                run = one_run(config, where / f"{label}{index}", bare)
                results[label].append(run)
                print(_line(f"[{index}] {label}", run), flush=True)
    print(
        f"{args.rig}, realtime, --rt-priority 0, {args.runs} run(s) per variant"
        + (f", specimen {specimen}" if specimen else "")
        + ":"
    )
    for label, runs in results.items():
        _medians(f"  {label}", runs, BOUNDS.get(args.rig))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
