"""Identification from a run's record: the output-error fit against a fit of the measured
frequency response.

For ``--rigs`` rigs drawn around servo_hydraulic (:func:`sim_core.studies.rig_study.draw_rigs`),
the default gust runs offline with the compensator told the preset; from each run's setpoints and
measured motion the platform is identified twice:

- ``output_error`` (:func:`sim_core.studies.identify_run.identify_run`, what ``platform identify
  --bag`` does): the model run on the command, its output against the measured, sample by sample;
- ``frf``: the frequency response ``M / C`` of the Hann-windowed record at the DFT bins of the
  command's band, fitted by :func:`sim_core.studies.identify._fit` (the multisine path's weighted
  complex least squares) with weights ``|C| / sigma`` (the response's standard error: the
  signal-to-noise weighting).

Prints per method the largest and the median error of the delay (ms) and of the natural
frequency (%) over both axes of all rigs. Run: ``python benchmarks/identify_from_run.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

import numpy as np

from sim_core.run_config import load_run_config
from sim_core.studies.identify import _fit
from sim_core.studies.identify_run import _windowed, identify_run, record_from_run
from sim_core.studies.rig_study import draw_rigs
from sim_core.studies.simulation import simulate_hybrid


def frf_fit(command: np.ndarray, measured: np.ndarray, band: tuple[float, float], dt: float):  # type: ignore[no-untyped-def]
    """``(delay_s, f_n)`` of the frequency-response fit over ``band``."""
    u, y = command - command[0], measured - command[0]
    (c, _), (m, _) = _windowed(u), _windowed(y)
    f = np.fft.rfftfreq(u.size, dt)
    bins = (f >= band[0]) & (f <= band[1])
    params, _ = _fit(f[bins], m[bins] / c[bins], np.abs(c[bins]), servo=True)
    return float(params[0]), float(params[2])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rigs", type=int, default=8)
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    config = load_run_config()
    dt = config.loop.period_s
    errors: dict[str, dict[str, list[float]]] = {
        m: {"delay_ms": [], "f_n_pct": []} for m in ("output_error", "frf")
    }
    for rig in draw_rigs(args.rigs, seed=args.seed):
        run = simulate_hybrid(dataclasses.replace(config, platform=rig))
        record = record_from_run(run.columns, dt)
        _, fits = identify_run(record, rig.limits())
        for axis, (servo, fit) in enumerate(zip(rig.servos(), fits, strict=True)):
            f_n = fit.model.natural_frequency_hz or float("inf")
            results = {
                "output_error": (fit.model.delay_s, f_n),
                "frf": frf_fit(
                    record.command[:, 0, axis], record.measured[1:, 0, axis], fit.band_hz, dt
                ),
            }
            for method, (delay, fn) in results.items():
                errors[method]["delay_ms"].append(abs(delay - servo.delay_s) * 1e3)
                errors[method]["f_n_pct"].append(abs(fn / servo.natural_frequency_hz - 1) * 100)
    for method, values in errors.items():
        print(
            f"{method:13s} delay error: median {statistics.median(values['delay_ms']):.3f} ms, "
            f"worst {max(values['delay_ms']):.3f} ms; f_n error: median "
            f"{statistics.median(values['f_n_pct']):.2f} %, worst {max(values['f_n_pct']):.2f} %"
        )


if __name__ == "__main__":
    main()
