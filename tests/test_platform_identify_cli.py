"""``hybrid-tunnel platform identify``: offline files and refusals, and the over-ROS path in
lockstep against the platform node, which must reproduce the offline identification."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ros_nodes.cli.main import main
from sim_core.loop.assumed_platform import load_assumed_platform
from sim_core.run_config import DEFAULT_RUN_CONFIG
from tests.ros_harness import run_cli

SHORT = ["--f-min", "1", "--periods", "2", "--lines", "25"]
"""A 10 s identification (5 s per axis): enough for the tolerances, short for a ROS test."""


def test_offline_identify_writes_the_model_and_the_figures(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    code = main(
        ["platform", "identify", "--preset", "servo_hydraulic", *SHORT, "--out", str(tmp_path)]
    )
    assert code == 0
    model = load_assumed_platform(tmp_path / "platform_model.yaml")
    for axis in model.axes():
        assert abs(axis.delay_s - 0.012) < 0.5e-3
        assert axis.natural_frequency_hz == pytest.approx(12.0, rel=0.05)
    for name in ("bode.png", "identify.json", "frequency_response.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    out = capsys.readouterr().out
    assert "heave: delay" in out and "pitch: delay" in out


def test_a_record_without_response_is_refused_with_exit_code_5(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Position noise of 5 mm (std) buries the 0.7 mm excitation: one line, exit code 5, no
    model file."""
    data = yaml.safe_load(DEFAULT_RUN_CONFIG.read_text())
    data["wing"] = str(DEFAULT_RUN_CONFIG.parent / data["wing"])
    data["platform"] = {"preset": "electric_hexapod", "heave_servo": {"position_noise_std": 5e-3}}
    config = tmp_path / "noisy.yaml"
    config.write_text(yaml.safe_dump(data))
    code = main(
        [
            "platform",
            "identify",
            "--config",
            str(config),
            *SHORT,
            "--out",
            str(tmp_path / "out"),
            "--no-plots",
        ]
    )
    assert code == 5
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "heave: no response above the noise" in err
    assert not (tmp_path / "out" / "platform_model.yaml").exists()


def test_help_documents_the_exit_code(capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit):
        main(["platform", "identify", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "5 record refused" in text and "--ros" in text and "--spawn-platform" in text


@pytest.mark.ros
def test_identify_over_ros_in_lockstep_reproduces_offline(tmp_path: Path) -> None:
    """The CLI drives the platform node (its own process, in a domain it reserves) over
    /platform/setpoint and /platform/measured on a lockstep clock: the identified model equals
    the offline one to 1e-12 (the same platform, seed and commands)."""
    common = ["platform", "identify", "--preset", "electric_hexapod", *SHORT, "--no-plots"]
    ros = run_cli(
        [
            *common,
            "--ros",
            "--spawn-platform",
            "--clock",
            "lockstep",
            "--out",
            str(tmp_path / "ros"),
        ],
        timeout_s=240,
    )
    assert ros.returncode == 0, ros.stdout + ros.stderr
    offline = run_cli([*common, "--out", str(tmp_path / "offline")])
    assert offline.returncode == 0, offline.stderr
    over_ros = load_assumed_platform(tmp_path / "ros" / "platform_model.yaml")
    reference = load_assumed_platform(tmp_path / "offline" / "platform_model.yaml")
    for got, want in zip(over_ros.axes(), reference.axes(), strict=True):
        assert got.natural_frequency_hz is not None and want.natural_frequency_hz is not None
        assert got.delay_s == pytest.approx(want.delay_s, abs=1e-12)
        assert got.natural_frequency_hz == pytest.approx(want.natural_frequency_hz, rel=1e-12)
        assert got.damping_ratio == pytest.approx(want.damping_ratio, rel=1e-12)
        assert abs(got.delay_s - 0.005) < 0.5e-3
    assert "ROS (lockstep)" in over_ros.source


@pytest.mark.ros
def test_identify_over_ros_in_realtime_ends_cleanly(tmp_path: Path) -> None:
    """The realtime path end to end (connect, activate, drive on the platform's own timer,
    deactivate): the model within the tolerances, or, on a machine too loaded to keep 1 kHz, the
    record refused with exit code 5 for missed states (never a hang or another failure)."""
    result = run_cli(
        [
            "platform",
            "identify",
            "--preset",
            "electric_hexapod",
            *SHORT,
            "--no-plots",
            "--ros",
            "--spawn-platform",
            "--clock",
            "realtime",
            "--out",
            str(tmp_path),
        ],
        timeout_s=240,
    )
    if result.returncode == 5:
        assert "measured states not received" in result.stderr or "off the loop grid" in (
            result.stderr
        ), result.stderr
        return
    assert result.returncode == 0, result.stdout + result.stderr
    model = load_assumed_platform(tmp_path / "platform_model.yaml")
    for axis in model.axes():
        assert abs(axis.delay_s - 0.005) < 1.5e-3  # plus the transport of a realtime answer
