"""Specimen identification over ROS: ``specimen identify --ros --spawn-nodes`` drives the platform
node with the excitation and records the load source's balance wrench, wind off (the load source
started with ``wind_off``: the specimen in still air) then wind on. On the lockstep clock the nodes
are the offline simulated tunnel tick for tick, so the identified wing is the offline one to the
last bit; and it is the specimen's (the embedded default's wing as built), within three standard
deviations of the record."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.ros_harness import run_cli

pytestmark = pytest.mark.ros

SHORT = ["--f-min", "4", "--f-max", "40", "--lines", "10", "--periods", "4", "--settle", "4"]
"""A pre-test of 2 x 4 s per wind condition (every factor still determined), for test time."""


def _identify(out: Path, *extra: str) -> dict:
    result = run_cli(["specimen", "identify", *SHORT, "--no-plots", "--out", str(out), *extra])
    assert result.returncode == 0, result.stdout + result.stderr
    return json.loads((out / "identify.json").read_text())


def test_identified_over_ros_in_lockstep_is_the_offline_identification(tmp_path) -> None:
    from sim_core.run_config import load_run_config

    ros = _identify(tmp_path / "ros", "--ros", "--clock", "lockstep", "--spawn-nodes")
    offline = _identify(tmp_path / "offline")
    assert ros["where"] == "ros" and offline["where"] == "offline"
    assert ros["parameters"] == offline["parameters"]
    specimen = load_run_config().specimen
    truth = {
        "bending": specimen.bending_stiffness_factor,
        "torsion": specimen.torsion_stiffness_factor,
        "mass": specimen.mass_factor,
    }
    for name, value in truth.items():
        fitted = ros["parameters"][name]
        assert abs(fitted["value"] - value) <= 3 * fitted["std"], (name, fitted, value)
    for name in ("wing.yaml", "corrected_run.yaml"):
        assert (tmp_path / "ros" / name).is_file(), name
    for wind in ("wind_off", "wind_on"):  # each record's nodes, their logs kept apart
        logs = sorted(p.name for p in (tmp_path / "ros" / wind).glob("*.log"))
        assert logs == ["load_source.log", "motion_platform.log"], (wind, logs)
    params = (tmp_path / "ros" / "wind_off" / "load_source_params.yaml").read_text()
    assert "wind_off: true" in params, params
