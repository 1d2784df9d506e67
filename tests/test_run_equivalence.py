"""One program, two clocks: the offline loop and a lockstep ROS run fault, brake and stop alike.

For a clean run, five injected faults and a stop request, the offline ``simulate_hybrid`` (in a
child process with one BLAS thread, as the node processes run) and a lockstep run of the real node
processes, given the same fault injection (run config section ``faults``, the nodes' parameters
``faults.*``), must give

1. the same sequence of supervisor states (``/supervisor/state`` in the bag);
2. the same setpoints at every recorded tick, position, velocity and acceleration, to 1e-9 (m,
   rad and their rates), hence the same loop time at which the command comes to rest;
3. the same stop duration as the envelope guard measures it (``last_stop_s``), exactly.

The references are independent of the code under test on the ROS side: the states and setpoints
are read from the recorded bag. The fault times are in the default 1-cosine gust (0.2 to 0.3 s),
late enough for the platform to be moving when they land (checked).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from msgs_py import topics
from msgs_py.bag.reader import read_bag
from ros_nodes import names
from tests.test_faults import Rig, _series, open_bag

pytestmark = pytest.mark.ros

PERIOD_S = 0.001
TOLERANCE = 1e-9
"""Largest |offline - lockstep| of a setpoint component (m, rad, per s, per s^2)."""
TARGET_TIMEOUT_S = 0.05
"""The setpoint publisher's stale-target timeout in these runs (loop time)."""

SCENARIOS: dict[str, tuple[dict[str, float], float, tuple[str, ...]]] = {
    "clean": ({}, 0.35, ("running",)),
    "nan_wrench_burst": (
        {"nan_wrench_at_s": 0.25, "nan_wrench_count": 20},
        0.45,
        ("running", "fault"),
    ),
    "target_beyond_stroke": (
        {"target_heave_at_s": 0.26, "target_heave_m": 0.15},
        0.45,
        ("running", "fault"),
    ),
    "estop_mid_gust": ({"estop_at_s": 0.25}, 0.45, ("running", "stopping", "estopped")),
    "stale_target": ({"stale_target_at_s": 0.25}, 0.45, ("running", "fault")),
    "nan_wrench_during_stop": (
        {"stop_at_s": 0.25, "nan_wrench_at_s": 0.27, "nan_wrench_count": 5},
        0.45,
        ("running", "stopping", "fault"),
    ),
    "stop_request": ({"stop_at_s": 0.26}, 0.6, ("running", "stopping", "done")),
}
"""name -> (faults section, run duration in s, states after ``idle, armed``)."""


def offline_run(tmp_path: Path, faults: dict[str, float], duration_s: float) -> dict[str, Any]:
    """simulate_hybrid with the faults, in a child process with one BLAS thread."""
    out = tmp_path / "offline.npz"
    code = (
        "import json, sys, numpy as np\n"
        "from sim_core.run_config import load_run_config, with_changes\n"
        "from sim_core.run.guard import GuardConfig\n"
        "from sim_core.run.policy import RunPolicy\n"
        "from sim_core.studies.simulation import SETPOINT_COLUMNS, simulate_hybrid\n"
        "c = with_changes(load_run_config(), loop={'duration_s': float(sys.argv[3])},\n"
        "                 faults=json.loads(sys.argv[2]))\n"
        f"policy = RunPolicy(guard=GuardConfig(target_timeout_s={TARGET_TIMEOUT_S}))\n"
        "r = simulate_hybrid(c, policy=policy)\n"
        "setpoints = np.column_stack([r.columns[n] for n in SETPOINT_COLUMNS])\n"
        "summary = json.dumps({k: r.summary[k] for k in ('states', 'last_stop_s', 'reason')})\n"
        "np.savez(sys.argv[1], setpoints=setpoints, summary=summary)\n"
    )
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    command = [sys.executable, "-c", code, str(out), json.dumps(faults), str(duration_s)]
    subprocess.run(command, env=env, check=True, timeout=300)
    with np.load(out) as data:
        return {"setpoints": data["setpoints"], **json.loads(str(data["summary"]))}


def lockstep_run(tmp_path: Path, faults: dict[str, float], duration_s: float) -> dict[str, Any]:
    """The real node processes on the lockstep clock, with the same faults as parameters."""
    extra: dict[str, dict[str, Any]] = {
        "/**": {f"faults.{key}": value for key, value in faults.items()},
        names.LOCKSTEP: {"loop.duration_s": duration_s, "lockstep.run_until_done": False},
        names.SETPOINT: {"guard.target_timeout_s": TARGET_TIMEOUT_S},
    }
    with Rig(tmp_path, "lockstep", extra) as rig:
        rig.start()

        def over() -> bool:
            finished = rig.values.get(names.LOCKSTEP, {}).get("finished") == "True"
            return finished or rig.state() == names.DONE

        rig.wait_for(over, 120.0, "the end of the lockstep run")
        if rig.state() == names.STOPPING:  # the clock ended first: the supervisor ends the stop
            # once it hears so (on /diagnostics, in wall time); the bag must record that state
            rig.wait_for(lambda: rig.state() in names.ENDED, 30.0, "the supervisor's end state")
        if rig.state() == names.DONE:  # the stop ended the run: wait for the guard's report
            rig.wait_for(
                lambda: rig.values.get(names.SETPOINT, {}).get("at_rest") == "True",
                20.0,
                "the setpoint publisher's report at rest",
            )
        last_stop_s = float(rig.values[names.SETPOINT]["last_stop_s"])
        rig.finish()
    bag = open_bag(rig.bag, False, tmp_path)
    states = [r.message.data for r in read_bag(bag) if r.topic == topics.SUPERVISOR_STATE]
    rows = np.array(_series(bag)[topics.PLATFORM_SETPOINT])
    _, first = np.unique(rows[:, 0], return_index=True)  # a lockstep re-send repeats a stamp
    return {"setpoints": rows[first], "states": states, "last_stop_s": last_stop_s}


def _at_rest_from(setpoints: np.ndarray) -> float:
    """Loop time (s) from which every setpoint is at rest (v = a = 0): the tick after the last
    moving one, which a lockstep bag may end before (the supervisor's ``done``, on the setpoint
    stage's report at rest, ends the clock a wall-time-dependent number of ticks later); NaN if
    the setpoints never moved."""
    moving = np.flatnonzero(np.any(setpoints[:, 2:] != 0.0, axis=1))
    if not moving.size:
        return float("nan")
    return (moving[-1] + 1) * PERIOD_S


@pytest.mark.timeout(400)
@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_offline_and_lockstep_runs_fault_brake_and_stop_alike(
    tmp_path: Path, scenario: str
) -> None:
    faults, duration_s, states = SCENARIOS[scenario]
    offline = offline_run(tmp_path, faults, duration_s)
    ros = lockstep_run(tmp_path, faults, duration_s)
    assert offline["states"] == ["idle", "armed", *states], offline
    assert ros["states"] == offline["states"], (ros["states"], offline["reason"])
    stamps = ros["setpoints"][:, 0]
    ticks = np.rint(stamps / (PERIOD_S * 1e9)).astype(int)
    assert np.array_equal(ticks, np.arange(len(ticks))), "lockstep setpoints are not every tick"
    n = min(len(ticks), len(offline["setpoints"]))
    assert n >= 0.2 / PERIOD_S, f"only {n} ticks in common"
    # bag rows: stamp, then (p, v, a) x (heave, pitch) row by row; offline: the same layout
    ros_setpoints = ros["setpoints"][:n, 1:]
    error = np.abs(ros_setpoints - offline["setpoints"][:n])
    worst = np.unravel_index(int(np.argmax(error)), error.shape)
    assert error.max() <= TOLERANCE, (
        f"{scenario}: setpoint component {worst[1]} differs by {error.max():.3g} at "
        f"t = {worst[0] * PERIOD_S:.3f} s (tolerance {TOLERANCE})"
    )
    if scenario != "clean":
        fault_at_s = min(t for key, t in faults.items() if key.endswith("_at_s"))
        k = round(fault_at_s / PERIOD_S)
        assert np.max(np.abs(ros_setpoints[k - 5 : k, 2])) > 0.01, "the platform was not moving"
        rest_s = _at_rest_from(ros_setpoints)
        assert rest_s == _at_rest_from(offline["setpoints"]), "different stop times"
        assert fault_at_s < rest_s <= fault_at_s + 0.15 + TARGET_TIMEOUT_S, rest_s
    assert ros["last_stop_s"] == offline["last_stop_s"], (ros["last_stop_s"], offline)
