"""``hybrid-tunnel bag export``: a shipped run as a CSV and a MAT table, checked against the bag as
an independent reader (rosbags, not the project's MCAP reader) decodes it."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from tests.ros_harness import run_cli

REPO = Path(__file__).resolve().parent.parent
BAG = REPO / "bags" / "feedback"


def _independent() -> dict[str, dict[int, np.ndarray]]:
    """Per topic, stamp -> the values rosbags decodes (positions, velocities, accelerations of a
    motion; the six wrench components)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    out: dict[str, dict[int, np.ndarray]] = {}
    with Reader(BAG) as reader:
        for connection, _, raw in reader.messages():
            if connection.topic not in (
                "/platform/measured",
                "/platform/setpoint",
                "/model/target",
                "/balance/wrench",
            ):
                continue
            message = store.deserialize_cdr(raw, connection.msgtype)
            stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
            if connection.topic == "/balance/wrench":
                f, t = message.wrench.force, message.wrench.torque
                values = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
            else:
                p = message.points[0]
                values = np.concatenate([p.positions, p.velocities, p.accelerations])
            out.setdefault(connection.topic, {})[stamp] = values
    return out


def _export(tmp_path: Path, fmt: str) -> Path:
    out = tmp_path / f"run.{fmt}"
    done = run_cli(["bag", "export", str(BAG), "--format", fmt, "--out", str(out)], timeout_s=120)
    assert done.returncode == 0, done.stderr
    return out


def test_the_csv_holds_every_tick_and_every_value_of_the_bag(tmp_path):
    reference = _independent()
    with _export(tmp_path, "csv").open() as handle:
        rows = list(csv.DictReader(handle))
    measured = reference["/platform/measured"]
    assert [int(row["stamp_ns"]) for row in rows] == sorted(measured)
    first = min(measured)
    for prefix, topic in (
        ("measured", "/platform/measured"),
        ("setpoint", "/platform/setpoint"),
        ("target", "/model/target"),
        ("balance", "/balance/wrench"),
    ):
        names = [n for n in rows[0] if n.startswith(prefix + "_")]
        assert len(names) == 6, names
        for row in rows:
            stamp = int(row["stamp_ns"])
            assert float(row["time_s"]) == pytest.approx((stamp - first) * 1e-9, abs=1e-12)
            expected = reference[topic].get(stamp)
            got = [float(row[n]) for n in names]
            if expected is None:
                assert all(math.isnan(v) for v in got), (prefix, stamp, got)
            else:
                assert got == list(expected), (prefix, stamp)  # repr: every bit kept
    states = {row["supervisor_state"] for row in rows}
    assert "running" in states, states


def test_the_mat_file_holds_the_same_columns(tmp_path):
    reference = _independent()["/balance/wrench"]
    data = scipy.io.loadmat(_export(tmp_path, "mat"))
    stamps = data["stamp_ns"].ravel()
    moment = data["balance_moment_x_nm"].ravel()
    assert len(stamps) == len(moment) > 100
    for stamp, value in zip(stamps, moment, strict=True):
        assert value == reference[int(stamp)][3]
    states = [str(np.ravel(cell)[0]) for cell in np.ravel(data["state"])]  # a cellstr
    assert states[:3] == ["idle", "armed", "running"], states
    assert len(data["state_time_s"].ravel()) == len(states)


def test_a_file_that_is_no_bag_is_refused_with_exit_code_3(tmp_path):
    bogus = tmp_path / "not_a_bag.mcap"
    bogus.write_bytes(b"hello")
    done = run_cli(["bag", "export", str(bogus)], timeout_s=60)
    assert done.returncode == 3, done.stderr
    assert "not an MCAP file" in done.stderr, done.stderr


def _compare(tmp_path: Path, a: Path, b: Path) -> dict:
    done = run_cli(
        ["campaign", "compare", str(a), str(b), "--out", str(tmp_path), "--no-plots"],
        timeout_s=120,
    )
    assert done.returncode == 0, done.stderr
    return json.loads((tmp_path / "compare.json").read_text())


def test_a_run_compared_with_itself_differs_nowhere(tmp_path):
    result = _compare(tmp_path, BAG, BAG)
    assert result["ticks"]["common"] == result["ticks"]["a"] == result["ticks"]["b"] > 100
    assert all(d["max_abs_difference"] == 0.0 for d in result["signals"].values())


def test_two_runs_differ_by_what_an_independent_reader_finds(tmp_path):
    other = REPO / "bags" / "feedforward"
    result = _compare(tmp_path, BAG, other)

    def moments(path: Path) -> dict[float, float]:
        store = get_typestore(Stores.ROS2_JAZZY)
        stamps, values = [], {}
        with Reader(path) as reader:
            wanted = [
                c
                for c in reader.connections
                if c.topic in ("/platform/measured", "/balance/wrench")
            ]
            for connection, _, raw in reader.messages(connections=wanted):
                message = store.deserialize_cdr(raw, connection.msgtype)
                stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
                if connection.topic == "/platform/measured":
                    stamps.append(stamp)
                elif connection.topic == "/balance/wrench":
                    values[stamp] = message.wrench.torque.x
        first = min(stamps)
        return {round((s - first) / 1000): v for s, v in values.items() if s in set(stamps)}

    a, b = moments(BAG), moments(other)
    common = sorted(set(a) & set(b))
    expected = max(abs(a[t] - b[t]) for t in common)
    got = result["signals"]["balance_moment_x_nm"]["max_abs_difference"]
    assert got == pytest.approx(expected, rel=1e-12)
    assert expected > 0
