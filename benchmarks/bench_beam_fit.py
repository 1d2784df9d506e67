"""Time of the thesis equivalent-beam fit (median of a few runs) against one modal analysis.

Run: ``.venv/bin/python benchmarks/bench_beam_fit.py [--runs N]``. BLAS threads are limited to
one before numpy loads (the matrices are small, and on a shared machine threads only contend);
pass ``--threads`` to keep the library default.
"""

from __future__ import annotations

import os
import sys

if "--threads" not in sys.argv:
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")

import argparse
import statistics
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3, help="fits to time (default 3)")
    parser.add_argument("--threads", action="store_true", help="keep default BLAS threads")
    args = parser.parse_args()

    from sim_core.structure.beam_config import default_beam_config_path, load_beam_config
    from sim_core.structure.fem import build_beam
    from sim_core.structure.fit.parametrisation import default_fit_params_path, load_fit_params
    from sim_core.structure.fit.solve import fit_beam
    from sim_core.structure.fit.targets import default_targets_path, load_targets
    from sim_core.structure.modal import modal_analysis

    initial = load_beam_config(default_beam_config_path())
    targets = load_targets(default_targets_path())
    params = load_fit_params(default_fit_params_path())

    modal = []
    for _ in range(5):
        start = time.perf_counter()
        modal_analysis(build_beam(initial), 8)
        modal.append(time.perf_counter() - start)
    baseline = statistics.median(modal)

    fits, evaluations = [], []
    for _ in range(args.runs):
        result = fit_beam(targets, params, initial)
        fits.append(result.elapsed_s)
        evaluations.append(result.n_evaluations)
    median = statistics.median(fits)
    n_params = result.parametrisation.n_parameters
    print(f"one modal analysis (build_beam + 8 modes, 5 mm mesh): {1e3 * baseline:8.1f} ms")
    print(
        f"thesis fit ({n_params} parameters, median of {args.runs}): {median:8.2f} s "
        f"(min {min(fits):.2f}, max {max(fits):.2f}); {result.n_iterations} Jacobians"
    )
    print(f"fit / modal analysis: {median / baseline:8.0f} x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
