"""Per-tick cost of the compensation stages and the error/margin table over the rig presets.

Prints one JSON object:

- ``per_tick_us``: median cost of one ``step`` of each compensation stage (model-side
  prediction, command stage, synchronisation monitor), their sum beside the
  goal (under 20 us together), and the bare model kernel the prediction replaces, over
  ``--ticks`` calls with the default config and constant inputs (medians of ``--repeats``
  batches, the batches one continuing run: the gust passes in the first 0.3 s and its
  aerodynamic lags decay afterwards, as in a run); in wall-clock time (``wall``) and in the
  thread's CPU time (``cpu``, which the other processes of a loaded machine do not inflate), with
  one BLAS thread (``OPENBLAS_NUM_THREADS=1``, what a loop node should run with: a threaded
  OpenBLAS runs even these small matrix-vector products on two threads, and on a loaded 2-core
  machine the wait for the second one costs several times the product; ``--blas-threads``
  keeps the library's default to show it);
- ``table``: per rig (``default``, ``electric_hexapod``, ``servo_hydraulic``), the normalised peak
  errors of root bending moment, heave and pitch against free flight, bare and compensated
  (platform model as identified, and 30 % wrong), with the tunnel's wing as built
  (:mod:`sim_core.studies.compensation_table`);
- ``margins``: the delay margins of the default config, bare and compensated, known and unknown.

Run: ``python benchmarks/bench_compensation.py`` (about a minute; lockstep offline work only;
``--cost-only``: the per-tick figures alone, a few seconds).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import statistics
import time

import numpy as np

from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.compensation.command import CommandCompensator
from sim_core.loop.compensation.config import CompensationConfig
from sim_core.loop.compensation.prediction import PredictiveModel
from sim_core.model.assembly import build_parts
from sim_core.run.sync_watchdog import SyncWatchdog
from sim_core.run_config import load_run_config
from sim_core.structure.fit.blas_threads import single_blas_thread
from sim_core.studies.compensated_stability import delay_margin
from sim_core.studies.compensation_table import IDENTIFIED, RIGS, WRONG, case, rig, tunnel_parts


def _median_us(step, ticks: int, repeats: int) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """Median wall-clock and CPU (this thread's) time of one call, over ``repeats`` batches of
    ``ticks`` calls at consecutive loop times."""
    wall, cpu = [], []
    for batch in range(repeats):
        start, start_cpu = time.perf_counter(), time.thread_time()
        for k in range(batch * ticks, (batch + 1) * ticks):
            step(k * 1e-3)
        cpu.append((time.thread_time() - start_cpu) / ticks * 1e6)
        wall.append((time.perf_counter() - start) / ticks * 1e6)
    return statistics.median(wall), statistics.median(cpu)


GOAL_US = 20.0
"""Issue 13: the compensation stages together under 20 us per tick."""


def per_tick(ticks: int, repeats: int) -> dict[str, dict[str, float]]:
    """Per clock (``wall``, and ``cpu``: the thread's own time, what a loaded machine's other
    processes do not add), each stage's median, their sum, the goal and the bare kernel."""
    config = load_run_config()
    parts = build_parts(config)
    wrench, measured = np.full(6, 1e-3), np.full((3, 2), 1e-4)
    build = LoopBuilder(config, parts)
    kernel = build.model_kernel()
    prediction = PredictiveModel(parts, build.gust(), build.period_s, (12, 12))
    platform = rig("servo_hydraulic")
    comp = CompensationConfig()
    command = CommandCompensator(comp, comp.assumed(platform), platform.limits())
    monitor = SyncWatchdog(1e-3, 13)
    steps = {
        "prediction": lambda t: prediction.step(t, (wrench, measured)),
        "command": lambda t: command.step(t, measured),
        "monitor": lambda t: monitor.step(t, (measured, measured)),
    }
    times = {name: _median_us(step, ticks, repeats) for name, step in steps.items()}
    bare = _median_us(lambda t: kernel.step(t, (wrench, measured[2])), ticks, repeats)
    out = {}
    for i, clock in enumerate(("wall", "cpu")):
        stages = {name: pair[i] for name, pair in times.items()}
        out[clock] = {
            **stages,
            "together": sum(stages.values()),
            "goal_together": GOAL_US,
            "model_kernel_bare": bare[i],
        }
    return out


def table() -> list[dict[str, object]]:
    config = load_run_config()
    parts, tunnel = build_parts(config), tunnel_parts(config)
    rows = []
    for name in RIGS:
        for label, comp, scales in (
            ("bare", CompensationConfig.off(), {}),
            ("compensated, identified", CompensationConfig(), IDENTIFIED),
            ("compensated, 30 % wrong", CompensationConfig(), WRONG),
        ):
            row = case(config, name, compensation=comp, parts=parts, tunnel=tunnel, **scales)
            rows.append({"case": label, **row})
    return rows


def margins() -> dict[str, float]:
    config = load_run_config()
    parts, tunnel = build_parts(config), tunnel_parts(config)
    bare = dataclasses.replace(config, compensation=CompensationConfig.off())
    out = {}
    for label, cfg in (("bare", bare), ("compensated", config)):
        for known in (True, False):
            m = delay_margin(cfg, parts, known=known, tunnel_parts=tunnel)
            key = f"{label}_{'known' if known else 'unknown'}_delay_margin_s"
            out[key] = m["delay_margin_s"]
            out[key.replace("margin_s", "stable_over_scan")] = m["stable_over_scan"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cost-only", action="store_true", help="the per-tick figures alone")
    parser.add_argument(
        "--blas-threads", action="store_true", help="time the stages with BLAS's default threads"
    )
    args = parser.parse_args()
    with contextlib.nullcontext() if args.blas_threads else single_blas_thread():
        cost = per_tick(args.ticks, args.repeats)
    report: dict[str, object] = {"per_tick_us": cost}
    if not args.cost_only:
        report["table"] = table()
        report["margins"] = margins()
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
