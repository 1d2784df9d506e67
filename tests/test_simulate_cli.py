"""``hybrid-tunnel simulate``: a faulted hybrid run exits 1, the envelope preflight of ``run``
refuses a gust the platform cannot follow (exit 2), and the plots carry the free-flight overlay
and the fault (checked on the figure values handed to the renderer, not on pixels)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from ros_nodes.cli.simulate_plots import fault_time_s, run_figure
from sim_core.studies.simulation import RunResult

REPO = Path(__file__).resolve().parent.parent
DEFAULT_RUN = REPO / "sim_core" / "data" / "default_run.yaml"


def _simulate(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    return subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env=env,
        cwd=REPO,
    )


def _diverging_config(tmp_path: Path) -> Path:
    """8 ms of platform delay (the loop is unstable from about 3 ms, README) and an envelope too
    wide to stop it: the model's state grows past its bound."""
    config = yaml.safe_load(DEFAULT_RUN.read_text())
    platform = config.setdefault("platform", {})
    for servo in ("heave_servo", "pitch_servo"):
        platform.setdefault(servo, {})["delay_s"] = 0.008
    wide = {"stroke_min": -1e3, "stroke_max": 1e3, "max_velocity": 1e4}
    for limits in ("heave_limits", "pitch_limits"):
        platform[limits] = {**wide, "max_acceleration": 1e6, "max_jerk": 1e9}
    path = tmp_path / "diverging.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_a_faulted_hybrid_simulation_exits_1(tmp_path: Path) -> None:
    config = _diverging_config(tmp_path)
    # the bare loop: the delay compensation (on by default) keeps this 8 ms loop stable
    result = _simulate(
        "hybrid",
        "--config",
        str(config),
        "--duration",
        "1",
        "--no-compensation",
        "--out",
        str(tmp_path / "out"),
    )
    output = result.stdout + result.stderr
    assert result.returncode == 1, output
    # the synchronisation watchdog, the fidelity estimate's fault bound or the divergence
    # watchdog names the unstable loop, in the words the model node puts on /diagnostics
    unstable = (
        r"FAULT: model(: platform out of sync with the model from t = | diverged at t = "
        r"|: estimated root-moment error [0-9.]+ % beyond the fault bound)"
    )
    assert re.search(unstable, result.stdout), output
    assert "Traceback" not in output, output
    assert (tmp_path / "out" / "latest" / "hybrid.png").is_file()
    # the summary (and so the plot's marker) names the fault the supervisor ended in
    summary = json.loads((tmp_path / "out" / "latest" / "summary.json").read_text())
    assert summary["final_state"] == "fault" and summary["fault"], summary
    assert summary["fault"] in result.stdout, (summary["fault"], result.stdout)


def test_the_envelope_preflight_refuses_a_gust_beyond_the_stroke(tmp_path: Path) -> None:
    # turbulence drives the neutrally stable free-flight heave far beyond the 0.1 m stroke
    args = ["hybrid", "--ideal-platform", "--gust", "dryden", "--sigma", "0.3", "--duration", "10"]
    result = _simulate(*args, "--out", str(tmp_path / "out"))
    output = result.stdout + result.stderr
    assert result.returncode == 2, output
    assert "platform.heave_limits.stroke_max" in output and "needs stroke" in output, output
    assert "allows 0.1" in output and len(output.strip().splitlines()) == 1, output
    assert not (tmp_path / "out").exists(), "outputs were written for a refused run"


def _result(kind: str, columns: dict[str, np.ndarray], fault: str | None = None) -> RunResult:
    times = np.linspace(0.0, 1.0, 11)
    return RunResult(kind, times, columns, {"fault": fault} if fault else {})


def test_hybrid_and_clamped_plots_overlay_free_flight_in_a_contrasting_style() -> None:
    ramp = np.linspace(0.0, 1.0, 11)
    free = _result("freeflight", {"heave_m": 2 * ramp, "moment_x_nm": 3 * ramp, "pitch_rad": ramp})
    hybrid = _result(
        "hybrid", {"heave_m": ramp, "moment_x_nm": ramp, "target_heave_m": ramp, "pitch_rad": ramp}
    )
    clamped = _result("clamped", {"moment_x_nm": 5 * ramp, "tip_uz_m": ramp})
    for result, panels in ((hybrid, 3), (clamped, 1)):
        figure = run_figure(result, free)
        assert figure.file_name == f"{result.kind}.png"
        with_free = [p for p in figure.panels if "free flight" in p.labels()]
        assert len(with_free) == panels, [p.labels() for p in figure.panels]
        moment = figure.panel("root bending moment")
        run_line, free_line = moment.curves[0], moment.curves[-1]
        assert free_line.label == "free flight" and np.array_equal(free_line.y, 3 * ramp)
        assert (free_line.style, free_line.color) != (run_line.style, run_line.color)
        for panel in figure.panels:
            assert panel.xlabel == "time [s]" and panel.ylabel, panel
    assert run_figure(hybrid, free).panel("heave").labels()[1] == "model target"


def test_a_faulted_simulation_plot_marks_the_fault_at_its_time() -> None:
    fault = "model diverged at t = 0.8740 s"
    assert fault_time_s(fault) == 0.874 and fault_time_s("no time here") is None
    figure = run_figure(_result("hybrid", {"heave_m": np.zeros(11)}, fault))
    assert "FAULT" in figure.title and fault in figure.title
    (marker,) = figure.panel("heave").markers
    assert marker.x == 0.874 and fault in marker.label
    assert not run_figure(_result("hybrid", {"heave_m": np.zeros(11)})).panel("heave").markers


def test_two_hybrid_simulations_in_one_out_get_two_directories_and_latest(tmp_path: Path) -> None:
    """issue 20: `simulate hybrid` overwrote out/hybrid silently on every call."""
    out = tmp_path / "out"
    args = ["hybrid", "--ideal-platform", "--duration", "0.4", "--no-plots", "--out", str(out)]
    outputs = []
    for _ in range(2):
        result = _simulate(*args)
        assert result.returncode == 0, result.stdout + result.stderr
        outputs.append(re.search(r"outputs in (\S+)/$", result.stdout, re.M))
    made = [Path(found.group(1)) for found in outputs if found]
    assert len(made) == 2 and made[0] != made[1] and {m.parent for m in made} == {out}, made
    for run in made:
        assert run.name.startswith("hybrid-") and (run / "summary.json").is_file(), run
    assert (out / "latest").resolve() == made[1].resolve()
    assert sorted(p.name for p in out.iterdir()) == sorted([made[0].name, made[1].name, "latest"])


def test_the_simulation_plot_title_names_the_case() -> None:
    import argparse

    from ros_nodes.cli.simulate_cmd import case_text
    from sim_core.run_config import load_run_config

    config = load_run_config()
    args = argparse.Namespace(kind="hybrid", ideal_platform=True, config=None)
    case = case_text(config, args)
    title = run_figure(_result("hybrid", {"heave_m": np.zeros(11)}), case=case).title
    for part in (config.wing.name, "20 m/s", config.gust.kind, "ideal platform", "compensation"):
        assert part in title, (part, title)


def test_a_clean_simulation_says_nothing_stopped_it_not_still_running() -> None:
    """issue 20: a clean `simulate hybrid` printed 'run rules: still running at the end of the
    simulated time', as if something were wrong."""
    from ros_nodes.cli.simulate_cmd import format_summary

    summary = {"duration_s": 2.0, "speed_m_s": 20.0, "gust": "dryden", "final_state": "running"}
    text = format_summary("hybrid", summary, Path("out/hybrid/x"))
    assert "still running" not in text, text
    assert "run rules: nothing stopped or faulted the run" in text, text
