"""Mutation testing of the numerical kernels with mutmut (a habit, not part of CI).

Each kernel is mutated alone against the tests that guard it, in a scratch copy of the working
tree (mutmut writes its ``mutants/`` folder and cache there, never into the repository)::

    pip install '.[mutation]'   # a regular install: the mutants run from the scratch copy
    python tools/mutation_test.py                      # every kernel below (hours on 2 cores)
    python tools/mutation_test.py theodorsen bag_scan  # some of them (minutes each)
    python tools/mutation_test.py --list

For each kernel it prints mutmut's counts and the surviving mutants (with ``--show`` their diffs;
with ``--keep`` the scratch copy stays, where ``mutmut show NAME`` shows one); a survivor is
either killed by a new test or argued harmless (an equivalent mutant) in the closing note of the
change that ran it.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

KERNELS: dict[str, tuple[str, tuple[str, ...]]] = {
    "theodorsen": ("sim_core/aero/theodorsen.py", ("tests/test_theodorsen.py",)),
    "indicial": ("sim_core/aero/indicial.py", ("tests/test_indicial.py",)),
    "gusts": ("sim_core/aero/gusts.py", ("tests/test_gusts.py",)),
    "typical_section": ("sim_core/aero/typical_section.py", ("tests/test_typical_section.py",)),
    "mac": ("sim_core/structure/mac.py", ("tests/test_beam_thesis.py",)),
    "washout": ("sim_core/model/washout.py", ("tests/test_washout.py",)),
    "aircraft": ("sim_core/model/aircraft.py", ("tests/test_aircraft.py",)),
    "setpoints": ("sim_core/loop/setpoints.py", ("tests/test_setpoints.py",)),
    "platform": (
        "sim_core/loop/simulated_platform.py",
        ("tests/test_platform.py", "tests/test_fractional_delay.py"),
    ),
    "load_source": ("sim_core/loop/load_source.py", ("tests/test_balance.py",)),
    "metrics": ("sim_core/studies/metrics.py", ("tests/test_metrics.py",)),
    "flutter": ("sim_core/studies/flutter.py", ("tests/test_flutter.py",)),
    "bag_scan": ("msgs_py/bag/scan.py", ("tests/test_bag_repair.py",)),
    "wire": ("msgs_py/wire.py", ("tests/test_msgs_wire.py",)),
    "sockets": ("ros_nodes/launcher/sockets.py", ("tests/test_confinement_check.py",)),
    "wireguard": ("ros_nodes/launcher/wireguard.py", ("tests/test_wireguard.py",)),
    "stall": ("sim_core/aero/stall.py", ("tests/test_stall.py",)),
    "stall_stepper": ("sim_core/model/stall_stepper.py", ("tests/test_stall.py",)),
    "balance_processing": ("sim_core/loop/balance.py", ("tests/test_balance_processing.py",)),
}
"""name: (module to mutate, tests that guard it)."""

_COPIED = ("sim_core", "msgs_py", "ros_nodes", "tests", "bags", "pyproject.toml", "setup.py")


def _scratch_copy(root: Path) -> Path:
    work = root / "tree"
    work.mkdir()
    for name in _COPIED:
        source = REPO / name
        if source.is_dir():
            ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "mutants")
            shutil.copytree(source, work / name, ignore=ignore)
        else:
            shutil.copy2(source, work / name)
    return work


def _configure(work: Path, module: str, tests: tuple[str, ...]) -> None:
    """Append a [tool.mutmut] section: mutate ``module`` only, run ``tests`` only."""
    quoted = ", ".join(f'"{t}"' for t in (*tests, "-m", "not ros", "-p", "no:cacheprovider"))
    section = (
        "\n[tool.mutmut]\n"
        'source_paths = ["sim_core", "msgs_py", "ros_nodes"]\n'
        f'only_mutate = ["{module}"]\n'
        'also_copy = ["bags"]\n'
        f"pytest_add_cli_args_test_selection = [{quoted}]\n"
    )
    with (work / "pyproject.toml").open("a", encoding="utf-8") as handle:
        handle.write(section)


def _mutmut(work: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(work), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    command = [sys.executable, "-m", "mutmut", *args]
    return subprocess.run(command, cwd=work, env=env, capture_output=True, text=True, check=False)


def run_kernel(name: str, max_children: int, *, keep: bool, show: bool) -> list[str]:
    """Mutate one kernel; print the counts and return the surviving mutants' names."""
    root = Path(tempfile.mkdtemp(prefix=f"mutation_{name}_"))
    try:
        return _mutate(name, root, max_children=max_children, keep=keep, show=show)
    finally:
        if not keep:
            shutil.rmtree(root, ignore_errors=True)


def _mutate(name: str, root: Path, *, max_children: int, keep: bool, show: bool) -> list[str]:
    module, tests = KERNELS[name]
    work = _scratch_copy(root)
    _configure(work, module, tests)
    run = _mutmut(work, "run", "--max-children", str(max_children))
    if run.returncode != 0:
        print(f"{name}: mutmut run failed ({run.returncode}):\n{run.stderr[-2000:]}")
        return []
    results = _mutmut(work, "results", "--all", "true").stdout.splitlines()
    states = [line.rsplit(":", 1)[1].strip() for line in results if ":" in line]
    counts = {state: states.count(state) for state in sorted(set(states))}
    kept = f"; kept {work}" if keep else ""
    print(f"{name} ({module}): {len(states)} mutants, {counts}{kept}", flush=True)
    survivors = [line.split(":")[0].strip() for line in results if line.endswith("survived")]
    for survivor in survivors:
        if not show:
            print(f"  survived {survivor}", flush=True)
            continue
        diff = _mutmut(work, "show", survivor).stdout
        changed = [line for line in diff.splitlines() if line.startswith(("-", "+"))]
        changed = [line for line in changed if not line.startswith(("---", "+++"))]
        print(f"  survived {survivor}: {' | '.join(changed)[:300]}", flush=True)
    return survivors


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "kernels", nargs="*", help=f"kernels to mutate (default: all {len(KERNELS)})"
    )
    parser.add_argument("--list", action="store_true", help="list the kernels and their tests")
    parser.add_argument("--max-children", type=int, default=2, help="parallel mutants (default 2)")
    parser.add_argument("--keep", action="store_true", help="keep the scratch copies")
    parser.add_argument(
        "--show", action="store_true", help="print each survivor's diff (slow: mutmut show each)"
    )
    args = parser.parse_args(argv)
    if args.list:
        for name, (module, tests) in KERNELS.items():
            print(f"{name:16} {module:40} {' '.join(tests)}")
        return 0
    unknown = [k for k in args.kernels if k not in KERNELS]
    if unknown:
        parser.error(f"unknown kernels {unknown}; expected some of {sorted(KERNELS)}")
    total = 0
    for name in args.kernels or list(KERNELS):
        total += len(run_kernel(name, args.max_children, keep=args.keep, show=args.show))
    print(f"surviving mutants: {total}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
