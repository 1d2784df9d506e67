"""Replay tests over the reference bags of ``bags/`` (``hybrid-tunnel bags regenerate``).

Offline: the ``sim_core`` model on the recorded wrench reproduces the recorded targets (feedback),
the profile reproduces them (feedforward), ruckig on the recorded targets reproduces the recorded
setpoints, all to 1e-9 of each signal's peak; ``expected.json`` holds what the bag holds, recomputed
here through ``rosbags`` (its own CDR decoder and type store, not the project's readers); each bag
opens with ``rosbags`` and with the ``mcap`` reader. On ROS: the bag player feeds the live model
node (a process, in a private domain) the recorded inputs, step by step, and the model's targets
equal the recorded ones to 1e-9.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from msgs_py import topics
from msgs_py.bag.arrays import read_bag_arrays, recorded_config, recorded_run
from sim_core.errors import DataError
from sim_core.hybrid.builder import LoopBuilder
from sim_core.run.guard import GuardStatus
from sim_core.run_config import RunConfig, run_config_from_mapping
from sim_core.studies.profile import load_profile
from sim_core.studies.replay import (
    motion_differences,
    motions_at,
    replay_model,
    replay_profile,
    replay_run,
    replay_setpoints,
    worst_difference,
)

REPO = Path(__file__).resolve().parent.parent
BAGS = REPO / "bags"
BAG_DIRS = sorted(path for path in BAGS.iterdir() if (path / "expected.json").is_file())
TOLERANCE = 1e-9
"""Relative to each signal's peak."""
MAX_BAG_BYTES = 2_000_000


def _ids(paths: list[Path]) -> list[str]:
    return [path.name for path in paths]


@pytest.fixture(scope="module", params=BAG_DIRS, ids=_ids(BAG_DIRS))
def bag(request: pytest.FixtureRequest) -> dict:
    path: Path = request.param
    arrays = read_bag_arrays(path)
    config, _ = recorded_config(arrays)
    expected = json.loads((path / "expected.json").read_text())
    mode = arrays.run_info["mode"]
    return {
        "path": path,
        "arrays": arrays,
        "run": recorded_run(arrays, with_wrench=mode == "feedback"),
        "config": config,
        "expected": expected,
        "mode": mode,
    }


def _check(differences: dict, what: str) -> None:
    for name, difference in differences.items():
        assert difference.max_rel <= TOLERANCE, (
            f"{what}: {name} differs by {difference.max_abs:.3e} (signal unit) at sample "
            f"{difference.index}, {difference.max_rel:.3e} of its peak {difference.peak:.4g}; "
            f"expected <= {TOLERANCE:g} relative"
        )


def test_motions_at_fills_missing_stamps_with_nan() -> None:
    one, two = np.full((3, 2), 1.0), np.full((3, 2), 2.0)
    found = motions_at({10: one, 30: two, 99: one}, [10, 20, 30])
    assert found.shape == (3, 3, 2)
    assert np.array_equal(found[0], one) and np.array_equal(found[2], two)
    assert np.isnan(found[1]).all()


def test_worst_difference_ranks_relative_before_absolute() -> None:
    recorded = np.zeros((2, 3, 2))
    recorded[:, 0, 0] = 10.0  # heave peak 10: 1.0 off is 10 %
    recorded[:, 0, 1] = 0.1  # pitch peak 0.1: 0.05 off is 50 %
    replayed = recorded.copy()
    replayed[1, 0, 0] += 1.0
    replayed[1, 0, 1] += 0.05
    worst = worst_difference("target", replayed, recorded)
    assert worst.name == "target_pitch_rad"
    assert worst.max_abs == pytest.approx(0.05) and worst.max_rel == pytest.approx(0.5)


def test_reference_bags_exist() -> None:
    assert {path.name for path in BAG_DIRS} >= {"feedback", "feedforward"}, (
        f"bags/ should hold feedback and feedforward bags with expected.json, found "
        f"{_ids(BAG_DIRS)}; run `hybrid-tunnel bags regenerate --out bags/`"
    )


# --- (a) offline -----------------------------------------------------------------------------


def test_recorded_steps_are_complete(bag: dict) -> None:
    run = bag["run"]
    assert run.stamps_ns.size == bag["expected"]["steps"] > 100
    assert set(run.dropped.values()) == {0}, f"samples without partners: {run.dropped}"
    period_ns = round(bag["config"].loop.period_s * 1e9)
    assert np.all(np.diff(run.stamps_ns) == period_ns), "lockstep stamps must be t_k = k T"
    n = run.stamps_ns.size
    assert all(k <= 1 or k == n for k, _ in run.commands), (
        f"the supervisor's commands should come before the first step or after the last: "
        f"{run.commands}"
    )


def test_setpoint_commands_are_replayed(bag: dict) -> None:
    """A brake command given before step k changes the setpoints from k on, not before."""
    run = bag["run"]
    k = int(np.argmax(np.abs(run.targets[:, 1, 0])))
    tracking, _ = replay_setpoints(bag["config"], run.targets)
    braking, statuses = replay_setpoints(bag["config"], run.targets, commands=[(k, "brake")])
    np.testing.assert_array_equal(braking[:k], tracking[:k])
    assert np.max(np.abs(braking[k:] - tracking[k:])) > 0
    assert set(statuses[k:].tolist()) == {GuardStatus.STOPPING}
    with pytest.raises(DataError, match="expected one of"):
        replay_setpoints(bag["config"], run.targets, commands=[(0, "jump")])


def test_targets_reproduced_offline(bag: dict) -> None:
    """Feedback: the model on the recorded wrench; feedforward: the played profile."""
    run = bag["run"]
    if bag["mode"] == "feedback":
        assert run.wrench is not None
        targets, statuses = replay_model(bag["config"], run.times_s, run.wrench, run.measured)
        assert not statuses.any(), "the replayed model reported a non-OK status"
        what = "model on the recorded wrench"
    else:
        profile = load_profile(bag["path"] / "profile.csv", bag["config"].platform.limits())
        targets = replay_profile(
            profile, run.profile_times_s, LoopBuilder(bag["config"]).profile_lead_s()
        )
        what = "profile player on profile.csv"
    assert np.ptp(run.targets[:, 0, 0]) > 1e-4, "the recorded heave target should move"
    _check(motion_differences("target", targets, run.targets), what)


def test_setpoints_reproduced_offline(bag: dict) -> None:
    run = bag["run"]
    setpoints, _ = replay_setpoints(bag["config"], run.targets, commands=run.commands)
    _check(motion_differences("setpoint", setpoints, run.setpoints), "ruckig on recorded targets")


def test_replay_detects_a_difference(bag: dict) -> None:
    """The comparison is not vacuous: a 1e-6 relative change of one target is reported."""
    run = bag["run"]
    targets = run.targets.copy()
    k = int(np.argmax(np.abs(targets[:, 0, 0])))
    targets[k, 0, 0] *= 1 + 1e-6
    report = replay_run(
        bag["config"], times_s=run.times_s, targets=targets, setpoints=run.setpoints
    )
    assert report.differences["setpoint_heave_m"].max_rel > TOLERANCE
    assert report.max_rel > TOLERANCE


README_ROUND_OFF = 1e-10
"""What bags/README.md says of the replay's largest relative difference ("at most about 1e-10")."""


def test_replay_cli_reports_within_tolerance(bag: dict) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", "replay", str(bag["path"]), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads(result.stdout)
    assert report["passed"] and report["max_rel_difference"] <= TOLERANCE, report
    # bags/README.md tells the figure: 0 said only of a bag whose replay differs by 0 (issue 20:
    # it said 0 of both, the feedback bag's replay differs by 1.6e-10)
    readme = (REPO / "bags" / "README.md").read_text()
    if report["max_rel_difference"] > 0:
        assert "On these bags the difference is 0." not in readme
        assert report["max_rel_difference"] <= README_ROUND_OFF, report
    assert report["model_replayed"] == (bag["mode"] == "feedback")
    prefix = "target_" if bag["mode"] == "feedback" else "profile_target_"
    assert any(name.startswith(prefix) for name in report["signals"]), report["signals"]


# --- expected.json against the bag, read with rosbags ----------------------------------------


def _rosbags_read(path: Path) -> dict:
    """Counts, stamps and arrays of a bag through rosbags' reader and CDR decoder only."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    counts: dict[str, int] = {}
    values: dict[str, list] = {}
    commands: list[str] = []
    with Reader(path) as reader:
        metadata_counts = {c.topic: c.msgcount for c in reader.connections}
        for connection, _, raw in reader.messages():
            topic = connection.topic
            counts[topic] = counts.get(topic, 0) + 1
            if topic not in (
                topics.BALANCE_WRENCH,
                topics.PLATFORM_MEASURED,
                topics.MODEL_TARGET,
                topics.PLATFORM_SETPOINT,
                "/setpoint_publisher/command",
            ):
                continue
            msg = store.deserialize_cdr(raw, connection.msgtype)
            if topic == "/setpoint_publisher/command":
                commands.append(msg.data)
                continue
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if topic == topics.BALANCE_WRENCH:
                w = msg.wrench
                row = [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
            else:
                assert list(msg.joint_names) == ["heave", "pitch"], msg.joint_names
                point = msg.points[0]
                row = [*point.positions, *point.velocities, *point.accelerations]
            values.setdefault(topic, []).append((stamp, row))
        total = reader.message_count
    arrays = {
        topic: (
            np.array([s for s, _ in rows], dtype=np.int64),
            np.array([r for _, r in rows], dtype=np.float64),
        )
        for topic, rows in values.items()
    }
    return {
        "counts": counts,
        "metadata_counts": metadata_counts,
        "total": total,
        "arrays": arrays,
        "commands": commands,
    }


def _peak(values: np.ndarray) -> float:
    return float(np.max(np.abs(values)))


def test_expected_figures_match_the_bag(bag: dict) -> None:
    expected = bag["expected"]
    found = _rosbags_read(bag["path"])
    counts = {t: n for t, n in found["counts"].items()}
    assert counts == expected["message_counts"]
    assert found["metadata_counts"] == {
        **dict.fromkeys(found["metadata_counts"], 0),
        **counts,
    }, "metadata.yaml counts differ from the messages in the file"
    assert found["total"] == expected["metadata_message_count"] == sum(counts.values())
    for topic in (topics.CLOCK_TOPIC, topics.ROSOUT, topics.DIAGNOSTICS):
        assert counts.get(topic, 0) > 0, f"{topic} must be recorded"
    arrays = found["arrays"]
    measured_stamps, measured = arrays[topics.PLATFORM_MEASURED]
    _, wrench = arrays[topics.BALANCE_WRENCH]
    _, targets = arrays[topics.MODEL_TARGET]
    _, setpoints = arrays[topics.PLATFORM_SETPOINT]
    steps = expected["steps"]
    for topic in (topics.PLATFORM_MEASURED, topics.BALANCE_WRENCH, topics.MODEL_TARGET):
        assert counts[topic] == steps, topic
    assert int(measured_stamps.min()) == expected["first_stamp_ns"]
    assert int(measured_stamps.max()) == expected["last_stamp_ns"]
    figures = {
        "heave_m": _peak(measured[:, 0]),
        "pitch_rad": _peak(measured[:, 1]),
        "root_bending_moment_nm": _peak(wrench[:, 3]),
        "lift_n": _peak(wrench[:, 2]),
        "target_heave_m": _peak(targets[:, 0]),
        "target_pitch_rad": _peak(targets[:, 1]),
        "setpoint_heave_m": _peak(setpoints[:, 0]),
        "setpoint_pitch_rad": _peak(setpoints[:, 1]),
    }
    assert set(figures) == set(expected["peaks"])
    for name, value in figures.items():
        assert value == pytest.approx(expected["peaks"][name], rel=1e-12, abs=0.0), name
    assert figures["root_bending_moment_nm"] > 0.1 and figures["heave_m"] > 1e-3
    assert found["commands"] == expected["setpoint_commands"]
    replay = expected["replay"]
    assert replay["passed"] and replay["max_rel_difference"] <= replay["tolerance_rel"] <= 1e-9
    assert expected["mode"] == bag["mode"] and expected["clock"] == "lockstep"


def test_bag_opens_with_mcap_reader_and_holds_its_provenance(bag: dict) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    expected = bag["expected"]
    mcap_files = sorted(bag["path"].glob("*.mcap"))
    assert len(mcap_files) == 1
    assert mcap_files[0].stat().st_size == expected["mcap_bytes"] < MAX_BAG_BYTES
    with mcap_files[0].open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        assert summary is not None and summary.statistics is not None
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        per_channel = summary.statistics.channel_message_counts
        counts = {summary.channels[i].topic: n for i, n in per_channel.items() if n}
        assert counts == expected["message_counts"]
        assert any(chunk.compression == "zstd" for chunk in summary.chunk_indexes)
        decoded = sum(1 for _ in reader.iter_decoded_messages(topics=[topics.MODEL_TARGET]))
        assert decoded == expected["message_counts"][topics.MODEL_TARGET]
        attachments = {a.name: a.data for a in reader.iter_attachments()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    config_text = attachments["config.yaml"].decode()
    digest = hashlib.sha256(config_text.encode()).hexdigest()
    assert digest == metadata["hybrid_tunnel"]["config_sha256"] == expected["config_sha256"]
    assert metadata["hybrid_tunnel"]["mode"] == expected["mode"]
    assert isinstance(run_config_from_mapping(yaml.safe_load(config_text)), RunConfig)


def test_replay_modules_do_not_load_rclpy() -> None:
    code = (
        "import sys, sim_core.studies.replay, msgs_py.bag.arrays\n"
        "sys.exit(1 if 'rclpy' in sys.modules else 0)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], timeout=60, check=False, cwd=REPO)
    assert result.returncode == 0, "sim_core.studies.replay / msgs_py.bag.arrays imported rclpy"


# --- (b) on ROS: the bag player feeds the live model node ------------------------------------


@pytest.mark.ros
def test_live_model_node_reproduces_recorded_targets(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from rclpy.parameter import Parameter

    from ros_nodes import names
    from ros_nodes.nodes.bag_player import BagPlayer
    from tests import ros_harness

    monkeypatch.setattr(ros_harness, "TEST_DOMAINS", (170, 189))
    path = BAGS / "feedback"
    arrays = read_bag_arrays(path)
    recorded = recorded_run(arrays)
    config_file = tmp_path / "config.yaml"
    config_file.write_text(arrays.config_text)
    nodes = ros_harness.NodeSet(tmp_path)
    player = None
    try:
        nodes.start(
            [names.MODEL],
            {
                "/**": {
                    "clock_mode": "lockstep",
                    "use_sim_time": True,
                    "config_file": str(config_file),  # the bag's own, compensation included
                }
            },
        )
        nodes.wait_for_nodes([names.MODEL], timeout_s=30.0)
        player = BagPlayer(
            arrays=arrays,
            context=nodes.observer().context,
            parameter_overrides=[
                Parameter("bag_path", value=str(path)),
                Parameter("step_timeout_s", value=10.0),
                Parameter("start_timeout_s", value=20.0),
            ],
        )
        nodes.executor.add_node(player)
        started = time.monotonic()
        nodes.wait_for(lambda: player.finished or player.stalled, 40.0, "the bag to play")
        elapsed_s = time.monotonic() - started
        assert not player.stalled, nodes.log(names.MODEL)[-2000:]
        received = player.received_targets()
    finally:
        if player is not None:
            nodes.executor.remove_node(player)
            player.destroy_node()
        nodes.close()
    assert nodes.processes[names.MODEL].returncode == 0, nodes.log(names.MODEL)
    assert len(player.received) == recorded.stamps_ns.size, "one target per played step"
    differences = motion_differences("target", received, recorded.targets)
    _check(differences, f"live model node fed by the bag player ({elapsed_s:.1f} s)")


@pytest.mark.ros
def test_bag_player_without_a_model_stalls_within_its_timeout(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from rclpy.parameter import Parameter

    from ros_nodes.nodes.bag_player import BagPlayer
    from tests import ros_harness

    monkeypatch.setattr(ros_harness, "TEST_DOMAINS", (170, 189))
    nodes = ros_harness.NodeSet(tmp_path)
    player = None
    try:
        player = BagPlayer(
            context=nodes.observer().context,
            parameter_overrides=[
                Parameter("bag_path", value=str(BAGS / "feedback")),
                Parameter("start_timeout_s", value=1.0),
            ],
        )
        nodes.executor.add_node(player)
        nodes.wait_for(lambda: player.stalled or player.finished, 15.0, "the player to give up")
        assert player.stalled and player.k == -1 and not player.received
    finally:
        if player is not None:
            nodes.executor.remove_node(player)
            player.destroy_node()
        nodes.close()
