"""``hybrid-tunnel run`` as a user repeats it: the README's main-job command twice, and
feedforward without ``--profile`` (it plays the free-flight response of its own config)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from msgs_py import topics
from msgs_py.bag.reader import is_finished
from tests.ros_harness import latest_run, run_cli, start_cli

pytestmark = pytest.mark.ros

DURATION_S = 0.35
"""Through the default gust (0.2 to 0.3 s): the platform moves."""


def _replays(run: Path) -> None:
    """``hybrid-tunnel replay`` of a fresh run reproduces it (README: to round-off)."""
    result = run_cli(["replay", str(run)])
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.rstrip().endswith(": ok"), result.stdout


def test_the_main_job_command_runs_twice_each_run_in_its_own_directory(tmp_path: Path) -> None:
    out = tmp_path / "runs" / "feedback"
    command = ["run", "feedback", "--clock", "lockstep", "--duration", str(DURATION_S)]
    runs = []
    for attempt in (1, 2):
        result = run_cli([*command, "--out", str(out)])
        output = result.stdout + result.stderr
        assert result.returncode == 0, f"attempt {attempt}: {output}"
        run = latest_run(out)
        assert f"latest run: {out / 'latest'} -> {run.name}" in result.stdout, output
        runs.append(run)
    assert runs[0] != runs[1] and runs[0].parent == runs[1].parent == out
    for run in runs:
        summary = json.loads((run / "summary.json").read_text())
        assert summary["final_state"] == "done" and is_finished(run), summary
    assert sorted(p.name for p in out.iterdir()) == sorted([runs[0].name, runs[1].name, "latest"])
    _replays(out / "latest")  # a compensated run (the default) replays too
    _fidelity_as_offline(json.loads((runs[0] / "summary.json").read_text()))


def _fidelity_as_offline(summary: dict, config_path: Path | None = None) -> None:
    """The run's own fidelity estimate over ROS is the offline loop's of the same config (the
    default one without ``config_path``) to 1e-6 (issue 18), and within a factor 1.5 of the
    run's true error against free flight."""
    from sim_core.run_config import load_run_config, with_changes
    from sim_core.studies.simulation import simulate_hybrid

    config = load_run_config(config_path)
    if config_path is None:
        config = with_changes(config, loop={"duration_s": DURATION_S})
    offline = simulate_hybrid(config).summary["fidelity"]["estimated_error"]
    ros = summary["fidelity"]["estimated_error"]
    for name, value in offline.items():
        assert ros[name] == pytest.approx(value, rel=1e-6, abs=1e-12), (name, ros, offline)
    true = summary["j_metrics"]["vs_freeflight_moment_x_nm"]["normalized_peak_error"]
    estimate = ros["moment_x_nm"]
    assert true / 1.5 <= estimate <= 1.5 * true or abs(estimate - true) <= 0.015, (estimate, true)


def _unknown_delay_config(tmp_path: Path) -> Path:
    """The default run on a rig of 5 ms per axis whose compensator is told the rig exactly but
    for a delay of 1 ms: 4 ms it does not know (whole loop periods)."""
    import dataclasses

    from sim_core.loop.assumed_platform import AssumedPlatform
    from sim_core.run_config import load_run_config, run_config_text, with_changes

    config = load_run_config()
    rig = config.platform.with_servos(heave={"delay_s": 0.005}, pitch={"delay_s": 0.005})
    told = AssumedPlatform.from_platform(rig, "told 1 ms, the rig has 5 ms").scaled(delay=0.2)
    config = with_changes(
        dataclasses.replace(config, platform=rig),
        compensation={"assumed_platform": told},
        loop={"duration_s": DURATION_S},
    )
    path = tmp_path / "unknown_delay.yaml"
    path.write_text(run_config_text(config), encoding="utf-8")
    return path


def test_a_run_done_but_out_of_tolerance_says_so_and_exits_7(tmp_path: Path) -> None:
    """issue 18: a rig 4 ms later than its compensator believes ends done with an error the run
    cannot see directly; it flags it in its first lines and exits with its own code, 7 (README
    exit codes)."""
    config = _unknown_delay_config(tmp_path)
    out = tmp_path / "runs"
    command = ["run", "feedback", "--clock", "lockstep", "--config", str(config)]
    result = run_cli([*command, "--out", str(out)])
    output = result.stdout + result.stderr
    assert result.returncode == 7, output
    assert "OUT OF TOLERANCE" in result.stdout, output
    summary = json.loads((latest_run(out) / "summary.json").read_text())
    assert summary["final_state"] == "done", summary
    fidelity = summary["fidelity"]
    assert fidelity["within_tolerance"] is False and fidelity["verdict"] == "out of tolerance"
    assert fidelity["estimated_error"]["moment_x_nm"] > fidelity["tolerance"] == 0.05, fidelity
    _fidelity_as_offline(summary, config)


def test_two_runs_started_together_in_one_out_each_get_a_complete_directory(
    tmp_path: Path,
) -> None:
    """issue 20: two runs started in the same second took one directory; the second's recorder
    refused it (exit 3), and its summary, plots and logs went into the first run's directory."""
    out = tmp_path / "runs"
    command = ["run", "feedback", "--clock", "lockstep", "--duration", "0.05", "--out", str(out)]
    launchers = [start_cli(command), start_cli(command)]  # back to back: the same second
    outputs = []
    for launcher in launchers:
        stdout, _ = launcher.communicate(timeout=300)
        outputs.append(stdout)
        assert launcher.returncode == 0, stdout
    runs = sorted(p for p in out.iterdir() if p.name != "latest")
    assert len(runs) == 2, (sorted(p.name for p in out.iterdir()), outputs)
    for run in runs:
        summary = json.loads((run / "summary.json").read_text())
        assert summary["final_state"] == "done" and is_finished(run), (run, summary)
        logs = sorted(p.name for p in (run / "logs").iterdir())
        assert "recorder.log" in logs and "supervisor.log" in logs, (run, logs)
        assert (run / "motion.png").is_file(), run
    assert latest_run(out) in runs


def test_feedforward_without_profile_plays_the_configs_free_flight(tmp_path: Path) -> None:
    from ros_nodes.run_report import read_run
    from sim_core.run_config import load_run_config
    from sim_core.studies.simulation import simulate_freeflight

    out = tmp_path / "runs"
    command = ["run", "feedforward", "--clock", "lockstep", "--duration", str(DURATION_S)]
    result = run_cli([*command, "--out", str(out)])
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    assert "feedforward without --profile: playing the free-flight response of" in output, output
    run = latest_run(out)
    assert (run / "profile.csv").is_file(), "the played profile is not kept with the run"
    # independent reference: the offline free flight of the same (default) config
    config = load_run_config()  # the run is shorter than the config: it plays the beginning
    free = simulate_freeflight(config)
    target = read_run(run)[topics.MODEL_TARGET]
    stamps_s = np.asarray(target["stamp"]) * 1e-9
    heave = np.asarray(target["value"])[:, 0]
    # played ahead by the compensation's lead: the platform's delay (the default compensation
    # assumes the true platform), in whole periods of the larger axis, plus one period
    period = config.loop.period_s
    delays = (config.platform.heave_servo.delay_s, config.platform.pitch_servo.delay_s)
    lead_s = (max(round(d / period) for d in delays) + 1) * period
    expected = np.interp(stamps_s + lead_s, free.times_s, free.columns["heave_m"])
    scale = float(np.max(np.abs(free.columns["heave_m"])))
    error = float(np.max(np.abs(heave - expected)))
    assert stamps_s.size == round(DURATION_S / period), stamps_s.size
    assert np.ptp(heave) > 0.1 * scale, "the played profile did not move in the gust"
    assert error <= 1e-9 * max(scale, 1e-12) + 1e-15, (
        f"played target heave differs from the free flight by {error:.3g} m (peak {scale:.3g} m)"
    )
    _replays(run)
