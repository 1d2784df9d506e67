"""``run --external-nodes``: a required node started outside the launcher (here the simulated
load source, by the command the launcher prints, as a lab starts its balance driver) takes part
in the run exactly as the launcher's own would: the lockstep run ends done with the figures of a
run whose nodes the launcher started all (the offline loop's, to 1e-6)."""

from __future__ import annotations

import json
import os
import signal
import subprocess

import pytest

from tests.ros_harness import latest_run, run_cli, start_cli, wait_line

pytestmark = pytest.mark.ros

RUN = ["run", "feedback", "--clock", "lockstep", "--duration", "0.35"]


@pytest.mark.timeout(300)
def test_a_load_source_started_by_hand_takes_part_in_the_run(tmp_path):
    out = tmp_path / "external"
    launcher = start_cli([*RUN, "--external-nodes", "load_source", "--out", str(out)])
    driver = None
    try:
        lines = wait_line(launcher, "external node load_source", 120.0)
        command = lines[-1].split("The simulated one would be: ", 1)[1].strip()
        log = (tmp_path / "driver.log").open("wb")
        driver = subprocess.Popen(
            ["sh", "-c", f"exec env {command}"],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        rest, _ = launcher.communicate(timeout=240)
    finally:
        if launcher.poll() is None:
            launcher.kill()
        if driver is not None and driver.poll() is None:
            os.killpg(driver.pid, signal.SIGINT)  # the driver is ours to stop, not the launcher's
            driver.wait(timeout=30)
    assert launcher.returncode == 0, "".join(lines) + rest
    assert driver.returncode == 0, (tmp_path / "driver.log").read_text()
    external = json.loads((latest_run(out) / "summary.json").read_text())
    assert external["final_state"] == "done", external
    assert "load_source" not in external["exit_codes"], external["exit_codes"]

    own = run_cli([*RUN, "--out", str(tmp_path / "own")])
    assert own.returncode == 0, own.stdout + own.stderr
    reference = json.loads((latest_run(tmp_path / "own") / "summary.json").read_text())
    for key in ("vs_freeflight_moment_x_nm", "vs_freeflight_heave_m"):
        got = external["j_metrics"][key]["normalized_peak_error"]
        want = reference["j_metrics"][key]["normalized_peak_error"]
        assert got == pytest.approx(want, rel=1e-6), key


def test_a_node_that_runs_the_test_cannot_be_external(tmp_path):
    result = run_cli([*RUN, "--external-nodes", "supervisor", "--out", str(tmp_path)])
    assert result.returncode == 2, result.stdout + result.stderr
    assert "--external-nodes supervisor: the launcher's own" in result.stderr + result.stdout
    result = run_cli([*RUN, "--external-nodes", "balance", "--out", str(tmp_path)])
    assert result.returncode == 2
    assert "--external-nodes balance: not nodes of this run" in result.stderr + result.stdout
