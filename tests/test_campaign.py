"""Test campaigns: the points of a campaign file (sim_core.campaign), and a lockstep campaign of
six points over ROS, interrupted with Ctrl-C and resumed, then reported (ros_nodes.campaign)."""

from __future__ import annotations

import csv
import json
import signal
import sqlite3
from pathlib import Path

import pytest

from sim_core.campaign import load_campaign
from sim_core.errors import ConfigError
from tests.ros_harness import run_cli, start_cli, wait_line

SIX = """\
mode: feedback
clock: lockstep
duration_s: 1.5
vary:
  flight.speed_m_s: [18.0, 20.0]
  gust.amplitude_m_s: [0.2, 0.3, 0.4]
"""


def test_the_points_are_every_combination_in_the_order_written(tmp_path):
    path = tmp_path / "six.yaml"
    path.write_text(SIX)
    campaign = load_campaign(path)
    names = [p.name for p in campaign.points]
    assert names == [
        "01_speed_m_s-18_amplitude_m_s-0.2",
        "02_speed_m_s-18_amplitude_m_s-0.3",
        "03_speed_m_s-18_amplitude_m_s-0.4",
        "04_speed_m_s-20_amplitude_m_s-0.2",
        "05_speed_m_s-20_amplitude_m_s-0.3",
        "06_speed_m_s-20_amplitude_m_s-0.4",
    ]
    last = campaign.points[-1].config
    assert (last.flight.speed_m_s, last.gust.amplitude_m_s) == (20.0, 0.4)
    assert last.loop.duration_s == 1.5 and campaign.mode == "feedback"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (SIX.replace("flight.speed_m_s", "flight.speed"), "flight has no field 'speed'"),
        (SIX.replace("flight.speed_m_s", "wing.span_m"), "not wing, aircraft"),
        (SIX.replace("[18.0, 20.0]", "[18.0, -20.0]"), "point 04_speed_m_s--20.*speed_m_s"),
        (SIX.replace("[18.0, 20.0]", "[]"), "expected a non-empty list"),
        (SIX.replace("[18.0, 20.0]", "[18.0, 18.0]"), "a value is given twice"),
        (SIX.replace("clock: lockstep", "clock: wall"), "clock: 'wall': expected one of"),
        (SIX + "speed: 3\n", r"unknown keys \['speed'\]"),
    ],
)
def test_a_bad_campaign_file_is_refused_naming_what_is_wrong(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_campaign(path)


def _index(out: Path) -> dict[str, tuple[str, int, str]]:
    with sqlite3.connect(out / "campaign.sqlite") as db:
        rows = db.execute("SELECT name, state, exit_code, run_dir FROM points").fetchall()
    return {name: (state, code, run_dir) for name, state, code, run_dir in rows}


@pytest.mark.ros
@pytest.mark.timeout(600)
def test_a_lockstep_campaign_interrupted_and_resumed_ends_with_every_point_and_its_report(
    tmp_path,
):
    matrix = tmp_path / "six.yaml"
    matrix.write_text(SIX)
    out = tmp_path / "campaign"
    process = start_cli(["campaign", "run", str(matrix), "--out", str(out)])
    try:
        wait_line(process, "campaign: point 2/6", 180.0)
        # point 2 runs (1.5 s of loop, a second or more of wall time): Ctrl-C mid-point
        wait_line(process, "running (", 120.0)
        process.send_signal(signal.SIGINT)
        rest, _ = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, rest
    assert "run it again to resume" in rest, rest
    first = _index(out)
    assert first["01_speed_m_s-18_amplitude_m_s-0.2"][:2] == ("done", 0), first
    assert first["02_speed_m_s-18_amplitude_m_s-0.3"][0] == "interrupted", first
    assert len(first) == 2, first

    resumed = run_cli(["campaign", "run", str(matrix), "--out", str(out)], timeout_s=480)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert "01_speed_m_s-18_amplitude_m_s-0.2: done, skipped" in resumed.stdout
    index = _index(out)
    assert len(index) == 6 and all(state == "done" for state, _, _ in index.values()), index
    # the done point ran once, the interrupted one twice (its first run kept)
    runs = {
        p.name: len([r for r in p.iterdir() if r.name != "latest"])
        for p in (out / "runs").iterdir()
    }
    assert (
        runs["01_speed_m_s-18_amplitude_m_s-0.2"] == 1
        and runs["02_speed_m_s-18_amplitude_m_s-0.3"] == 2
    )
    summary = json.loads(
        (Path(index["06_speed_m_s-20_amplitude_m_s-0.4"][2]) / "summary.json").read_text()
    )
    assert summary["campaign"]["values"] == {"flight.speed_m_s": 20.0, "gust.amplitude_m_s": 0.4}
    assert summary["test_point"]["speed_m_s"] == 20.0  # what the nodes ran, not the file's word
    assert summary["test_point"]["gust"]["amplitude_m_s"] == 0.4

    report = run_cli(["campaign", "report", str(matrix), "--out", str(out)], timeout_s=300)
    assert report.returncode == 0, report.stdout + report.stderr
    with (out / "report.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [row["point"] for row in rows] == sorted(index)
    for row in rows:  # the lockstep run is the offline loop: the prediction is the run's figure
        run, offline = (
            float(row["moment_error_percent"]),
            float(row["offline_moment_error_percent"]),
        )
        assert run == pytest.approx(offline, rel=1e-6), row
    for name in ("report.md", "report_flight_speed_m_s.png", "report_gust_amplitude_m_s.png"):
        assert (out / name).stat().st_size > 0, name


def test_run_options_set_the_test_point_of_the_config():
    from ros_nodes.cli.main import build_parser
    from ros_nodes.cli.run_cmd import _with_test_point
    from sim_core.run_config import load_run_config

    args = build_parser().parse_args(
        ["run", "feedback", "--speed", "22", "--amplitude", "0.4", "--gradient", "1.5"]
    )
    config = _with_test_point(load_run_config(), args)
    assert (config.flight.speed_m_s, config.gust.amplitude_m_s, config.gust.gradient_m) == (
        22.0,
        0.4,
        1.5,
    )
    untouched = _with_test_point(load_run_config(), build_parser().parse_args(["run", "feedback"]))
    assert untouched == load_run_config()
    with pytest.raises(ConfigError, match="speed_m_s"):
        _with_test_point(
            load_run_config(), build_parser().parse_args(["run", "feedback", "--speed", "-3"])
        )
