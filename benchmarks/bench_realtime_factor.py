"""Benchmark: real-time factor of a 10 s free-flight gust run at 1 kHz, the per-step cost of the
numerical substructure's discrete model, against a baseline of a bare numpy matrix step of the
same size, and the per-step cost of the simulated platform (the config's servo, both axes).
Prints medians of several repetitions; no assertion (shared, noisy machines).

    .venv/bin/python benchmarks/bench_realtime_factor.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from sim_core.aero.gusts import GustField
from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.simulated_platform import Platform
from sim_core.model.assembly import build_parts, free_flight
from sim_core.model.statespace import DiscreteStepper, discretize, simulate, simulate_lifted
from sim_core.run_config import RunConfig, load_run_config, with_changes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    config = with_changes(load_run_config(), loop={"duration_s": 10.0})
    parts = build_parts(config)
    dt = config.loop.period_s
    times = np.arange(config.n_steps) * dt
    gust = GustField(config.gust, config.flight.speed_m_s)
    inputs = np.column_stack([gust.sample(times), gust.sample(times, parts.tail.gust_offset_m)])
    model = discretize(free_flight(parts), dt, "foh")
    for label, run in (("lifted (simulate freeflight)", simulate_lifted), ("stepper", simulate)):
        run_times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            run(model, inputs)
            run_times.append(time.perf_counter() - start)
        median_run = statistics.median(run_times)
        print(
            f"free flight {label}, {model.n_states} states, 10 s at 1 kHz: median "
            f"{median_run * 1e3:.1f} ms -> real-time factor {10.0 / median_run:.0f} (goal >= 500)"
        )

    kernel = LoopBuilder(config, parts).model_kernel()
    inp = (np.zeros(6), np.zeros(2))  # wrench, measured acceleration
    n = 20000
    per_step = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        for k in range(n):
            kernel.step(k * dt, inp)
        per_step.append((time.perf_counter() - start) / n)
    stepper_model = kernel._stepper.model
    stepper = DiscreteStepper(stepper_model)
    u_sub = np.zeros(len(stepper_model.input_names))
    bare_model = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        for _ in range(n):
            stepper.step(u_sub)
        bare_model.append((time.perf_counter() - start) / n)
    a, b = stepper_model.a, stepper_model.b
    x, u, out = np.zeros(a.shape[0]), np.zeros(b.shape[1]), np.zeros(a.shape[0])
    bare = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        for _ in range(n):
            np.dot(a, x, out=out)
            out += b @ u
        bare.append((time.perf_counter() - start) / n)
    med, base = statistics.median(per_step), statistics.median(bare)
    model_step = statistics.median(bare_model)
    print(
        f"numerical substructure discrete model step ({stepper_model.n_states} states): median "
        f"{model_step * 1e6:.2f} us (goal < 20 us); whole ModelKernel.step (gust look-ups, "
        f"checks): {med * 1e6:.2f} us; bare numpy A x + B u of the same size: {base * 1e6:.2f} us;"
        f" ratios {model_step / base:.1f} and {med / base:.1f}"
    )
    print(f"platform step (both axes): median {_platform_step_s(config, args.repeat) * 1e6:.2f} us")
    print(f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores while measuring)")


def _platform_step_s(config: RunConfig, repeat: int, n: int = 20000) -> float:
    """Median wall time of one step of the config's simulated platform under a moving command."""
    dt = config.loop.period_s
    platform = Platform(config.platform, dt)
    command = np.zeros((3, 2))
    per_tick = []
    for _ in range(repeat):
        platform.reset()
        start = time.perf_counter()
        for k in range(n):
            command[0, 0] = 1e-6 * (k % 100)  # a moving heave command, inside the stroke
            platform.step(k * dt, command)
        per_tick.append((time.perf_counter() - start) / n)
    return statistics.median(per_tick)


if __name__ == "__main__":
    main()
