"""The compensation on ROS: a lockstep run on a servo-hydraulic rig (12 ms, 12 Hz position servo:
the model-side prediction in the model node, the servo inverse in the setpoint node), its specimen
stalling in the gust (the load source node's nonlinear tunnel), reproduces the offline loop of the
same config to 1e-6."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from msgs_py import topics
from tests.ros_harness import latest_run, run_cli

pytestmark = pytest.mark.ros


def _rig_config(tmp_path: Path, specimen: dict[str, float] | None = None) -> Path:
    from sim_core.config.schema import to_mapping
    from sim_core.run_config import load_run_config, with_changes
    from sim_core.studies.compensation_table import rig

    config = with_changes(load_run_config(), loop={"duration_s": 0.4}, specimen=specimen or {})
    data = to_mapping(config)
    data["wing"] = "thesis_wing.yaml"
    data["platform"] = to_mapping(rig("servo_hydraulic"))
    path = tmp_path / "servo_hydraulic.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _offline(tmp_path: Path, config: Path) -> dict[str, np.ndarray]:
    """simulate_hybrid's columns."""
    out = tmp_path / "offline.npz"
    code = (
        "import sys, numpy as np\n"
        "from sim_core.run_config import load_run_config\n"
        "from sim_core.studies.simulation import simulate_hybrid\n"
        "r = simulate_hybrid(load_run_config(sys.argv[2]))\n"
        "np.savez(sys.argv[1], **r.columns)\n"
    )
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    subprocess.run(
        [sys.executable, "-c", code, str(out), str(config)], env=env, check=True, timeout=300
    )
    with np.load(out) as data:
        return {key: data[key] for key in data.files}


def _lockstep_matches_offline(
    tmp_path: Path, config: Path, min_ticks: int, exit_code: int = 0
) -> Path:
    """Run ``config`` in lockstep (ending with ``exit_code``); its measured motion and root moment
    against simulate_hybrid's (1e-6 of the peak, over the ticks both have, at least
    ``min_ticks``: a run that ends done ends when the supervisor says so); the run directory."""
    from ros_nodes.run_report import read_run

    bag = tmp_path / "bag"
    result = run_cli(
        ["run", "feedback", "--clock", "lockstep", "--config", str(config), "--out", str(bag)]
    )
    assert result.returncode == exit_code, result.stdout + result.stderr
    offline = _offline(tmp_path, config)
    run = latest_run(bag)
    series = read_run(run)
    measured = np.array(series[topics.PLATFORM_MEASURED]["value"])
    wrench = np.array(series[topics.BALANCE_WRENCH]["value"])
    n = min(len(measured), len(wrench), len(offline["heave_m"]))
    assert n >= min_ticks, (n, len(offline["heave_m"]))
    for name, ros, reference in (
        ("heave_m", measured[:n, 0], offline["heave_m"][:n]),
        ("pitch_rad", measured[:n, 1], offline["pitch_rad"][:n]),
        ("moment_x_nm", wrench[:n, 1], offline["moment_x_nm"][:n]),
    ):
        scale = max(float(np.max(np.abs(reference))), 1e-12)
        error = float(np.max(np.abs(ros - reference))) / scale
        assert error <= 1e-6, f"{name}: lockstep differs from simulate_hybrid by {error:.3g}"
    return run


STALLING = {"stall_angle_deg": 8.0, "trim_angle_deg": 7.6}
"""A specimen that stalls in the gust (the load source's nonlinear path, sim_core.aero.stall)."""


def test_lockstep_compensated_run_matches_offline_on_a_servo_hydraulic_rig(tmp_path) -> None:
    """With a specimen that stalls within the run: the nodes' tunnel is the offline one."""
    from ros_nodes.launcher.orchestration import OUT_OF_TOLERANCE_EXIT_CODE
    from sim_core.run_config import load_run_config
    from sim_core.studies.simulation import freeflight_reference

    config = _rig_config(tmp_path, STALLING)
    assert freeflight_reference(load_run_config(config)).summary["stalled_s"] > 0.01
    # a linear model cannot follow a stall on this rig: the run says so (README, "Can I trust
    # this run?"), and still is the offline run exactly
    _lockstep_matches_offline(tmp_path, config, 400, exit_code=OUT_OF_TOLERANCE_EXIT_CODE)


def test_bare_loop_on_the_rig_is_faulted_by_the_sync_monitor(tmp_path) -> None:
    """--no-compensation on the same rig: the model node's monitor reports the platform out of
    sync (an unstable loop) and the supervisor faults the run."""
    config = _rig_config(tmp_path)
    bag = tmp_path / "bag"
    result = run_cli(
        [
            "run",
            "feedback",
            "--clock",
            "lockstep",
            "--no-compensation",
            "--config",
            str(config),
            "--out",
            str(bag),
        ]
    )
    output = result.stdout + result.stderr
    assert result.returncode != 0, output
    assert "out of sync" in output, output
