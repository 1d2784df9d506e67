"""Benchmark (not a test): a study's wall time with one worker and spread over an embedded Dask
cluster (docs/studies.md). Runs ``hybrid-tunnel simulate margin`` (the default map: three axes
sets, nine extra delays, the error margins) as a whole process with ``--workers 1`` and with
``--workers N`` for each N given, alternating, and prints the median wall time of each and its
ratio to one worker. The machine is shared and noisy: quote medians, side by side, with the load.

    python benchmarks/bench_studies.py [--repeat 3] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _once(workers: int, out: Path) -> float:
    command = [sys.executable, "-m", "ros_nodes.cli.main", "simulate", "margin", "--no-plots"]
    command += ["--workers", str(workers), "--out", str(out)]
    start = time.perf_counter()
    subprocess.run(command, cwd=REPO, check=True, capture_output=True, timeout=3600)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, nargs="+", default=[2])
    args = parser.parse_args()
    counts = [1, *args.workers]
    times: dict[int, list[float]] = {n: [] for n in counts}
    with tempfile.TemporaryDirectory() as work:
        for _ in range(args.repeat):
            for n in counts:
                times[n].append(_once(n, Path(work) / f"w{n}"))
    base = statistics.median(times[1])
    print(
        f"simulate margin (default map), median of {args.repeat}, load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores:"
    )
    for n in counts:
        median = statistics.median(times[n])
        print(f"  {n} worker(s): {median:6.1f} s  ({base / median:.2f}x of one worker)")


if __name__ == "__main__":
    main()
