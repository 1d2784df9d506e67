"""Lockstep determinism under load: N feedforward and N feedback runs beside busy loops.

Each run is ``hybrid-tunnel run MODE --clock lockstep`` of the embedded default (feedforward plays
the profile ``hybrid-tunnel simulate freeflight`` writes), with ``--busy`` busy-loop processes
running beside the runs the whole time. Printed: per mode, how many runs ended other than ``done``
(with their reasons), and whether every run recorded the same control-topic payloads (the CDR
bytes of ``/platform/measured``, ``/platform/joint_states``, ``/balance/wrench``,
``/model/target`` and ``/platform/setpoint``, a lockstep re-send of a sample counted once), as
the number of distinct payload sets (1: identical) and the steps recorded per run.

    .venv/bin/python benchmarks/lockstep_determinism.py --runs 20 --busy 2

No assertions: it prints figures (the lockstep clock's own guarantee is tested in
``tests/test_step_gate.py`` and ``tests/test_lockstep_runs.py``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from msgs_py.bag.reader import control_payloads

REPO = Path(__file__).resolve().parent.parent
CLI = (sys.executable, "-m", "ros_nodes.cli.main")
BUSY_LOOP = "while True:\n    pass\n"


def control_digest(bag: Path) -> tuple[str, dict[str, int]]:
    """A digest of the bag's control-topic payloads (re-sends once) and the count per topic."""
    found = control_payloads(bag)
    digest = hashlib.sha256()
    for topic, payloads in found.items():
        digest.update(topic.encode())
        for data in payloads:
            digest.update(len(data).to_bytes(4, "little") + data)
    return digest.hexdigest()[:16], {topic: len(payloads) for topic, payloads in found.items()}


def one_run(mode: str, bag: Path, profile: Path, duration_s: float | None) -> dict[str, object]:
    command = [*CLI, "run", mode, "--clock", "lockstep"]
    command += ["--out", str(bag)]
    if mode == "feedforward":
        command += ["--profile", str(profile)]
    if duration_s is not None:
        command += ["--duration", str(duration_s)]
    start = time.monotonic()
    result = subprocess.run(command, capture_output=True, text=True, cwd=REPO, check=False)
    wall_s = time.monotonic() - start
    if (bag / "latest").is_dir():  # --out is the runs' parent: each run in its own directory
        bag = (bag / "latest").resolve()
    summary_path = bag / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    digest, counts = control_digest(bag) if bag.is_dir() else ("", {})
    return {
        "exit_code": result.returncode,
        "final_state": summary.get("final_state", "?"),
        "reason": summary.get("reason", result.stdout.strip().splitlines()[-1:]),
        "digest": digest,
        "steps": counts.get("/platform/measured", 0),
        "wall_s": wall_s,
        "output": result.stdout + result.stderr,
        "run_dir": bag,
    }


def keep(run: dict[str, object], where: Path) -> None:
    """Copy a failed run's directory and the launcher's output to ``where``; print its tail."""
    shutil.rmtree(where, ignore_errors=True)
    run_dir = Path(str(run["run_dir"]))
    if run_dir.is_dir():
        shutil.copytree(run_dir, where)
    where.mkdir(parents=True, exist_ok=True)
    output = str(run["output"])
    (where / "launcher_output.txt").write_text(output)
    run["kept"] = where
    print("   " + "\n   ".join(output.strip().splitlines()[-15:]), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=20, help="runs per mode (default 20)")
    parser.add_argument("--busy", type=int, default=2, help="busy loops beside the runs")
    parser.add_argument("--duration", type=float, default=None, help="run time, s (config)")
    parser.add_argument("--modes", nargs="+", default=["feedforward", "feedback"])
    parser.add_argument(
        "--keep",
        type=Path,
        default=Path(tempfile.gettempdir()) / "lockstep_determinism_kept",
        help="where a run that is not done or exits non-zero is copied, with its logs and the "
        "launcher's output (default: %(default)s)",
    )
    args = parser.parse_args()
    busy = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(args.busy)]
    try:
        with tempfile.TemporaryDirectory(prefix="lockstep_determinism_") as work:
            work_dir = Path(work)
            profile_dir = work_dir / "freeflight"
            subprocess.run(
                [*CLI, "simulate", "freeflight", "--out", str(profile_dir), "--no-plots"],
                cwd=REPO,
                check=True,
                capture_output=True,
            )
            for mode in args.modes:
                runs = []
                for i in range(args.runs):
                    run = one_run(
                        mode,
                        work_dir / f"{mode}_{i}",
                        profile_dir / "latest" / "profile.csv",
                        args.duration,
                    )
                    runs.append(run)
                    if run["final_state"] != "done" or run["exit_code"] != 0:
                        keep(run, args.keep / f"{mode}_{i}")
                    print(
                        f"{mode} {i + 1}/{args.runs}: exit {run['exit_code']}, "
                        f"{run['final_state']}, {run['steps']} steps, payloads {run['digest']}, "
                        f"wall {run['wall_s']:.1f} s",
                        flush=True,
                    )
                faults = [r for r in runs if r["final_state"] != "done" or r["exit_code"] != 0]
                digests = {r["digest"] for r in runs}
                walls = sorted(float(r["wall_s"]) for r in runs)  # type: ignore[arg-type]
                print(
                    f"== {mode}: {len(runs)} lockstep runs beside {args.busy} busy loops: "
                    f"{len(faults)} not done, {len(digests)} distinct control-topic payload "
                    f"set(s), steps per run {sorted({int(str(r['steps'])) for r in runs})}, "
                    f"median wall {walls[len(walls) // 2]:.1f} s",
                    flush=True,
                )
                for run in faults:
                    print(
                        f"   not done: exit {run['exit_code']}, {run['final_state']}: "
                        f"{run['reason']}; kept in {run['kept']}"
                    )
    finally:
        for process in busy:
            process.kill()
            process.wait()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
