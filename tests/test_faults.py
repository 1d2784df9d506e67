"""Fault injection on real node processes: kill -9, SIGSTOP, NaN wrenches, estop, a bad profile.

Each test starts the whole feedback graph (one process per node) in its own ROS domain, starts a
run through the supervisor's services, injects one fault, and checks three things:

1. the supervisor ends in ``fault`` with the reason naming what failed (``estopped`` for an estop);
2. the platform's own recorded state (``/platform/measured`` in the bag) stays inside the
   envelope at every sample (plus the measurement noise of the simulated encoders), and so does
   every recorded setpoint (exactly; jerk checked between consecutive lockstep steps);
3. the bag opens: finalised by SIGINT, or, when the recorder was killed, after
   ``hybrid-tunnel bag recover``.

Realtime runs exercise the reactions that work without the data flow (the setpoint publisher and
the platform stepping a jerk-limited stop on their own timers); lockstep runs are deterministic
(the NaN burst and the estop happen at a known sim time). Every wait is bounded.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from msgs_py import qos, topics
from msgs_py.bag.reader import is_finished, read_bag
from ros_nodes import launcher, names
from sim_core.loop.platform_config import PlatformConfig
from sim_core.loop.setpoints import ENVELOPE_RTOL
from sim_core.run_config import load_run_config
from tests.ros_harness import IDEAL_SERVO, NodeSet, run_cli, write_profile

pytestmark = pytest.mark.ros

FAULT_DOMAINS = (190, 219)
"""Domain ids of these tests (inside the tests' range of :mod:`tests.ros_harness`)."""
NOISE_SIGMAS = 6.0
REALTIME_GUST_START_S = 600.0
ESTOP_AT_S = 0.25
"""Sim time of the estop: in the default 1-cosine gust (0.2 to 0.3 s)."""


class FaultNodes(NodeSet):
    """A :class:`NodeSet` whose domain comes from :data:`FAULT_DOMAINS`."""

    def __init__(self, work_dir: Path) -> None:
        self.work_dir = work_dir
        self.lease = launcher.reserve_domain_id(None, *FAULT_DOMAINS)
        self.domain_id = self.lease.domain_id
        self.env = launcher.node_environment(self.domain_id)
        self.env["OPENBLAS_NUM_THREADS"] = "1"
        self.processes: dict[str, launcher.NodeProcess] = {}
        self._context: Any = None
        self.node: Any = None


class Rig:
    """One run (feedback unless ``mode``) of real node processes, driven through the supervisor's
    services."""

    def __init__(
        self,
        tmp_path: Path,
        clock: str,
        extra: dict[str, dict[str, Any]] | None = None,
        mode: str = "feedback",
    ):
        self.clock = clock
        self.bag = tmp_path / "bag"
        self.nodes = FaultNodes(tmp_path)
        self.names = names.required_nodes(mode, clock)
        common: dict[str, Any] = {"clock_mode": clock, "use_sim_time": clock == "lockstep"}
        if clock == "realtime":
            # no gust in the realtime runs: on a loaded 2-core machine the realtime loop's
            # latency can exceed its ~2 ms stability margin, and a gust then drives the model's
            # targets past the envelope, which (rightly) faults the run before the injected fault
            common["gust.start_s"] = REALTIME_GUST_START_S
            # and an ideal, noise-free platform, as the realtime runs of test_ros_runs: these
            # runs check how a fault is handled, the loop's physics is checked in lockstep
            for axis in ("heave_servo", "pitch_servo"):
                for key, value in IDEAL_SERVO.items():
                    common[f"platform.{axis}.{key}"] = value
        self.params: dict[str, dict[str, Any]] = {
            "/**": common,
            names.RECORDER: {"bag_path": str(self.bag), "mode": mode},
            names.SUPERVISOR: {"mode": mode},
            names.LOCKSTEP: {"use_sim_time": False, "lockstep.run_until_done": True},
        }
        for node, values in (extra or {}).items():
            self.params.setdefault(node, {}).update(values)
        self.supervisor: dict[str, str] = {}
        self.values: dict[str, dict[str, str]] = {}
        self.setpoints = 0
        self.last_stamp_ns = -1
        self.killed: set[str] = set()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.nodes.close()

    def start(self) -> None:
        """Start every node, arm, start, and wait until running and measured states flow."""
        from diagnostic_msgs.msg import DiagnosticArray
        from trajectory_msgs.msg import JointTrajectory

        from msgs_py import convert

        self.nodes.start(self.names, self.params)
        self.nodes.wait_for_nodes(self.names, timeout_s=90.0)
        node = self.nodes.observer()

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                record = convert.diagnostic_from_msg(status)
                self.values[status.name] = {**record.values, "message": record.message}
                if status.name == names.SUPERVISOR:
                    self.supervisor = record.values

        def on_setpoint(msg: JointTrajectory) -> None:
            self.setpoints += 1
            self.last_stamp_ns = convert.header_stamp_ns(msg)

        node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, qos.to_rclpy(qos.DIAGNOSTICS)
        )
        node.create_subscription(
            JointTrajectory,
            topics.PLATFORM_SETPOINT,
            on_setpoint,
            qos.to_rclpy(qos.control_qos(self.clock)),
        )
        answers: list[str] = []

        def armed() -> bool:
            ok, message = self.nodes.call_trigger(topics.SUPERVISOR_ARM)
            answers.append(message)
            return ok

        self.wait_for(armed, 60.0, "arming")
        ok, message = self.nodes.call_trigger(topics.SUPERVISOR_START)
        assert ok, message
        self.wait_state((names.RUNNING,), 30.0)

    def state(self) -> str:
        return self.supervisor.get("state", "")

    def wait_for(self, done: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Spin the observer until ``done()``; fail on timeout or when a node not killed on
        purpose has exited (naming it, with the supervisor's last status and the node logs)."""
        nodes = self.nodes
        deadline = time.monotonic() + timeout_s
        while not done():
            dead = {
                n: p.returncode
                for n, p in nodes.processes.items()
                if p.returncode is not None and n not in self.killed
            }
            if time.monotonic() > deadline or dead:
                logs = "\n".join(f"--- {n}\n{nodes.log(n)[-1200:]}" for n in nodes.processes)
                raise AssertionError(
                    f"waiting {timeout_s} s for {what}: exited {dead}; supervisor "
                    f"{self.supervisor}\n{logs}"
                )
            nodes.executor.spin_once(timeout_sec=0.05)

    def wait_state(self, states: tuple[str, ...], timeout_s: float) -> None:
        self.wait_for(lambda: self.state() in states, timeout_s, f"supervisor state in {states}")

    def wait_setpoints(self, count: int, timeout_s: float = 60.0) -> None:
        target = self.setpoints + count
        self.wait_for(lambda: self.setpoints >= target, timeout_s, f"{count} setpoints")

    def wait_sim_time(self, t_s: float, timeout_s: float = 60.0) -> None:
        self.wait_for(lambda: self.last_stamp_ns >= t_s * 1e9, timeout_s, f"sim time {t_s} s")

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        if sig == signal.SIGKILL:
            self.killed.add(name)
        os.kill(self.nodes.processes[name].popen.pid, sig)

    def finish(self) -> dict[str, int]:
        """SIGINT every live node (the recorder last, so the bag holds everything)."""
        others = [p for n, p in self.nodes.processes.items() if n != names.RECORDER]
        recorder = [p for n, p in self.nodes.processes.items() if n == names.RECORDER]
        codes = launcher.stop_nodes(others, timeout_s=15.0)
        codes.update(launcher.stop_nodes(recorder, timeout_s=20.0))
        return codes


# --- envelope checks on the bag ------------------------------------------------------------


def _series(bag: Path) -> dict[str, list[np.ndarray]]:
    """``/platform/measured`` and ``/platform/setpoint`` as (stamp_ns, p, v, a) rows."""
    from msgs_py import convert

    found: dict[str, list[np.ndarray]] = {
        topics.PLATFORM_MEASURED: [],
        topics.PLATFORM_SETPOINT: [],
    }
    for record in read_bag(bag):
        if record.topic in found:
            motion = np.array(
                [
                    list(record.message.points[0].positions),
                    list(record.message.points[0].velocities),
                    list(record.message.points[0].accelerations),
                ]
            )
            stamp = convert.header_stamp_ns(record.message)
            found[record.topic].append(np.concatenate([[stamp], motion.reshape(-1)]))
    return found


def check_envelope(bag: Path, period_s: float = 0.001) -> dict[str, int]:
    """Every recorded measured state inside the envelope (+ noise), every setpoint exactly."""
    platform: PlatformConfig = load_run_config().platform
    series = _series(bag)
    measured = np.array(series[topics.PLATFORM_MEASURED])
    setpoints = np.array(series[topics.PLATFORM_SETPOINT])
    assert len(measured) > 50, f"only {len(measured)} measured states in {bag}"
    for i, (lim, servo) in enumerate(zip(platform.limits(), platform.servos(), strict=True)):
        axis = ("heave", "pitch")[i]
        tol_p = NOISE_SIGMAS * servo.position_noise_std + servo.position_quantum
        tol_v = NOISE_SIGMAS * servo.velocity_noise_std
        tol_a = NOISE_SIGMAS * servo.acceleration_noise_std
        p, v, a = measured[:, 1 + i], measured[:, 3 + i], measured[:, 5 + i]
        worst = int(np.argmax(np.abs(p)))
        assert np.all(np.isfinite(measured[:, 1:])), f"non-finite measured state in {bag}"
        assert np.all((p >= lim.stroke_min - tol_p) & (p <= lim.stroke_max + tol_p)), (
            f"measured {axis} {p[worst]} at stamp {measured[worst, 0] * 1e-9:.4f} s outside the "
            f"stroke [{lim.stroke_min}, {lim.stroke_max}]"
        )
        assert np.max(np.abs(v)) <= lim.max_velocity + tol_v, f"measured {axis} velocity"
        assert np.max(np.abs(a)) <= lim.max_acceleration + tol_a, f"measured {axis} acceleration"
        if len(setpoints):
            sp, sv, sa = setpoints[:, 1 + i], setpoints[:, 3 + i], setpoints[:, 5 + i]
            assert np.all((sp >= lim.stroke_min) & (sp <= lim.stroke_max)), f"setpoint {axis}"
            assert np.max(np.abs(sv)) <= lim.max_velocity, f"setpoint {axis} velocity"
            assert np.max(np.abs(sa)) <= lim.max_acceleration, f"setpoint {axis} acceleration"
            stamps = setpoints[:, 0]
            consecutive = np.isclose(np.diff(stamps), period_s * 1e9)
            jerk = np.abs(np.diff(sa))[consecutive] / period_s
            if jerk.size:
                assert np.max(jerk) <= lim.max_jerk * (1 + ENVELOPE_RTOL), (
                    f"setpoint {axis} jerk {np.max(jerk)} beyond {lim.max_jerk}"
                )
    return {"measured": len(measured), "setpoints": len(setpoints)}


def open_bag(bag: Path, killed: bool, tmp_path: Path) -> Path:
    """The bag to read: as is when finalised, else the copy ``hybrid-tunnel bag recover`` wrote."""
    if not killed:
        assert is_finished(bag), f"{bag} was not finalised"
        return bag
    assert not is_finished(bag)
    check = run_cli(["bag", "check", str(bag)], timeout_s=60)
    assert check.returncode == 1, check.stdout + check.stderr
    copy = tmp_path / "recovered"
    result = run_cli(["bag", "recover", str(bag), "--out", str(copy)], timeout_s=60)
    assert result.returncode == 1, result.stdout + result.stderr
    assert is_finished(copy)
    return copy


def _reason(rig: Rig) -> str:
    return f"{rig.state()}: {rig.supervisor.get('reason', '')}"


# --- the faults ------------------------------------------------------------------------------


@pytest.mark.timeout(150)
def test_kill_load_source_mid_run(tmp_path: Path) -> None:
    with Rig(tmp_path, "realtime") as rig:
        rig.start()
        rig.wait_setpoints(300)
        rig.kill(names.LOAD_SOURCE)
        rig.wait_state((names.FAULT,), 20.0)
        # Both watchdogs see the dead load source, 0.5 s (supervisor: no wrench) and 0.75 s
        # (setpoint publisher: no target, since the model waits for wrenches) after the kill;
        # on a loaded machine either can report first.
        reason = _reason(rig)
        assert "balance wrench stale" in reason or "target stale" in reason, reason
        codes = rig.finish()
    assert codes[names.RECORDER] == 0
    check_envelope(open_bag(rig.bag, False, tmp_path))


@pytest.mark.timeout(150)
def test_kill_model_mid_run(tmp_path: Path) -> None:
    with Rig(tmp_path, "realtime") as rig:
        rig.start()
        rig.wait_setpoints(300)
        rig.kill(names.MODEL)
        rig.wait_state((names.FAULT,), 20.0)
        reason = _reason(rig)
        # Either watchdog may see it first: the targets stop at once, and the killed model's
        # readers stay matched in DDS until their lease ends, which can hold up the load
        # source's delivery too, so the wrench may go stale as well.
        assert (
            names.SETPOINT in reason and "target stale" in reason and topics.MODEL_TARGET in reason
        ) or "balance wrench stale" in reason, reason
        # the setpoint publisher finished the stop on its own timer: the command is at rest
        rig.wait_for(lambda: _setpoint_at_rest(rig), 20.0, "setpoint command at rest")
        rig.finish()
    counts = check_envelope(open_bag(rig.bag, False, tmp_path))
    last = _series(rig.bag)[topics.PLATFORM_SETPOINT][-1]
    assert np.all(last[3:] == 0.0), f"last setpoint not at rest: {last}; {counts}"


def _setpoint_at_rest(rig: Rig) -> bool:
    return rig.values.get(names.SETPOINT, {}).get("at_rest") == "True"


@pytest.mark.timeout(150)
def test_kill_recorder_mid_run(tmp_path: Path) -> None:
    with Rig(tmp_path, "lockstep") as rig:
        rig.start()
        rig.wait_sim_time(0.3)
        rig.kill(names.RECORDER)
        rig.wait_state((names.FAULT,), 20.0)
        reason = _reason(rig)
        assert names.RECORDER in reason and "no diagnostics" in reason, reason
        rig.finish()
    check_envelope(open_bag(rig.bag, True, tmp_path))


@pytest.mark.timeout(150)
def test_frozen_setpoint_publisher(tmp_path: Path) -> None:
    """SIGSTOP the setpoint publisher: the platform holds (jerk-limited stop) on its own.

    The supervisor's stale-wrench and heartbeat watchdogs are raised (as in the overrun test):
    they watch other things (test_kill_load_source_mid_run, test_kill_recorder_mid_run), and on a
    loaded machine the 0.5 s wrench watchdog could trip on a starved loop before the platform's
    own 1 s hold, which is what this test is about."""
    extra = {
        names.SUPERVISOR: {
            "supervisor.wrench_timeout_s": 5.0,
            "supervisor.heartbeat_timeout_s": 10.0,
        }
    }
    with Rig(tmp_path, "realtime", extra) as rig:
        rig.start()
        rig.wait_setpoints(300)
        rig.kill(names.SETPOINT, signal.SIGSTOP)
        try:
            rig.wait_state((names.FAULT,), 20.0)
            reason = _reason(rig)
        finally:
            rig.kill(names.SETPOINT, signal.SIGCONT)
        # The platform's own stale-setpoint watchdog, or the model's synchronisation monitor
        # (the platform holds while the target moves on) when that trips first; either way the
        # platform's commands stay inside the envelope (the bag, below).
        platform_reason = names.PLATFORM in reason and topics.PLATFORM_SETPOINT in reason
        assert (platform_reason and "holding" in reason) or "out of sync" in reason, reason
        rig.finish()
    check_envelope(open_bag(rig.bag, False, tmp_path))


@pytest.mark.timeout(150)
def test_lockstep_feedforward_waits_for_a_late_load_source(tmp_path: Path) -> None:
    """Feedforward: nothing downstream of the balance wrench waits for it, so a lockstep clock that
    advanced on the setpoint alone ran on without a late load source (and the supervisor saw a
    stale wrench in sim time). Frozen, the load source stalls the clock instead, named."""
    profile = write_profile(tmp_path / "profile.csv", duration_s=1.0)
    extra = {
        names.PROFILE_PLAYER: {"profile_file": str(profile)},
        names.LOCKSTEP: {
            "lockstep.step_timeout_s": 1.0
        },  # below the 3 s heartbeat: the stall reports
    }
    with Rig(tmp_path, "lockstep", extra, mode="feedforward") as rig:
        rig.start()
        rig.wait_setpoints(50)
        rig.kill(names.LOAD_SOURCE, signal.SIGSTOP)
        try:
            rig.wait_state((names.FAULT,), 30.0)
            reason = _reason(rig)
        finally:
            rig.kill(names.LOAD_SOURCE, signal.SIGCONT)
        assert "balance wrench stale" not in reason, reason
        assert "lockstep stalled" in reason and topics.BALANCE_WRENCH in reason, reason
        # (the setpoint of the stalled step is missing too: in lockstep it waits for the
        # supervisor's verdict of that step, which steps on the wrench)
        rig.finish()
    check_envelope(open_bag(rig.bag, False, tmp_path))


@pytest.mark.timeout(150)
def test_nan_wrench_burst(tmp_path: Path) -> None:
    extra = {names.LOAD_SOURCE: {"faults.nan_wrench_at_s": 0.1, "faults.nan_wrench_count": 20}}
    with Rig(tmp_path, "lockstep", extra) as rig:
        rig.start()
        rig.wait_state((names.FAULT,), 60.0)
        reason = _reason(rig)
        assert "non-finite" in reason and "0.100" in reason, reason
        rig.wait_sim_time(0.35)
        rig.finish()
    bag = open_bag(rig.bag, False, tmp_path)
    check_envelope(bag)
    setpoints = np.array(_series(bag)[topics.PLATFORM_SETPOINT])
    after = setpoints[setpoints[:, 0] >= 0.1e9 + 0.15e9]  # the stop is over 0.15 s after
    assert len(after) and np.all(after[:, 3:] == 0.0), "the platform command is not at rest"


@pytest.mark.timeout(150)
def test_estop_mid_gust(tmp_path: Path) -> None:
    """Lockstep: estop in the gust (0.2 to 0.3 s); the command is at rest within the stopping
    time (0.15 s of sim time after the brake command)."""
    with Rig(tmp_path, "lockstep") as rig:
        rig.start()
        rig.wait_sim_time(ESTOP_AT_S)
        ok, message = rig.nodes.call_trigger(topics.SUPERVISOR_ESTOP)
        assert ok, message
        rig.wait_state((names.ESTOPPED, names.FAULT), 60.0)
        reason = _reason(rig)
        assert reason.startswith(names.ESTOPPED) and "estop by /test_observer" in reason, reason
        rig.finish()
    bag = open_bag(rig.bag, False, tmp_path)
    check_envelope(bag)
    setpoints = np.array(_series(bag)[topics.PLATFORM_SETPOINT])
    command_ns = _brake_command_time(bag)
    before = setpoints[(setpoints[:, 0] < command_ns) & (setpoints[:, 0] > command_ns - 0.01e9)]
    assert np.max(np.abs(before[:, 3])) > 0.01, "the platform was not moving at the estop"
    moving = setpoints[np.any(setpoints[:, 3:] != 0.0, axis=1)]
    stop_s = (moving[:, 0].max() - command_ns) * 1e-9 + 0.001
    assert stop_s <= 0.15, f"stopped {stop_s:.4f} s after the estop (stopping time 0.15 s)"


def _brake_command_time(bag: Path) -> int:
    for record in read_bag(bag):
        if record.topic == topics.SETPOINT_COMMAND and record.message.data == "brake":
            return record.stamp_ns
    raise AssertionError("no brake command in the bag")


def test_stopping_time_shorter_than_the_envelope_needs_is_refused(tmp_path: Path) -> None:
    nodes = FaultNodes(tmp_path)
    try:
        nodes.start([names.SETPOINT], {names.SETPOINT: {"guard.stopping_time_s": 0.05}})
        code = nodes.wait_exit(names.SETPOINT, timeout_s=60.0)
        log = nodes.log(names.SETPOINT)
    finally:
        nodes.close()
    assert code == 2 and "guard.stopping_time_s = 0.05 s" in log and "0.1000 s" in log, (code, log)
    assert "Traceback" not in log, log


def test_profile_beyond_stroke_is_refused_before_anything_moves(tmp_path: Path) -> None:
    profile = write_profile(tmp_path / "beyond.csv", duration_s=0.5, amplitude_m=0.15)
    bag = tmp_path / "bag"
    result = run_cli(
        ["run", "feedforward", "--profile", str(profile), "--out", str(bag)], timeout_s=60
    )
    output = result.stdout + result.stderr
    assert result.returncode != 0, output
    assert "beyond.csv" in output and "stroke" in output, output
    assert "Traceback" not in output, output
    assert not list(bag.glob("*/metadata.yaml")) and not (bag / "metadata.yaml").exists(), (
        "a bag was created: the run got past the profile check"
    )
    # the profile player itself (ros2 run / a hand-made launch) refuses the same file
    nodes = FaultNodes(tmp_path)
    try:
        nodes.start([names.PROFILE_PLAYER], {names.PROFILE_PLAYER: {"profile_file": str(profile)}})
        code = nodes.wait_exit(names.PROFILE_PLAYER, timeout_s=60.0)
        log = nodes.log(names.PROFILE_PLAYER)
    finally:
        nodes.close()
    assert code != 0 and "stroke" in log and "Traceback" not in log, (code, log)


@pytest.mark.parametrize("axis, field, value", [(0, 0, 0.1001), (1, 1, 3.5), (0, 2, -25.0)])
def test_envelope_check_catches_a_recorded_sample_outside(
    tmp_path: Path, axis: int, field: int, value: float
) -> None:
    """The bag check itself: one measured sample beyond the envelope (plus noise) fails it."""
    from msgs_py import convert
    from msgs_py.bag.writer import BagWriter

    bag = tmp_path / "bag"
    with BagWriter(bag) as writer:
        writer.add_topic(topics.PLATFORM_MEASURED, topics.JOINT_TRAJECTORY, qos.CONTROL)
        for k in range(100):
            motion = np.zeros((3, 2))
            if k == 60:
                motion[field, axis] = value
            msg = convert.joint_trajectory_to_msg(motion[0], motion[1], motion[2], k * 1_000_000)
            writer.write_message(topics.PLATFORM_MEASURED, k * 1_000_000, msg)
    with pytest.raises(AssertionError, match="measured"):
        check_envelope(bag)


def test_tracking_error_beyond_its_bound_faults(tmp_path: Path) -> None:
    """Lockstep, default platform: its 1 ms transport delay alone puts |command - measured| at
    about v T (0.13 m/s x 1 ms = 1.3e-4 m) in the gust; a bound of 2e-5 m must trip."""
    extra = {
        names.PLATFORM: {
            "tracking.tracking_error_heave_m": 2e-5,
            "tracking.tracking_n_consecutive": 5,
        }
    }
    with Rig(tmp_path, "lockstep", extra) as rig:
        rig.start()
        rig.wait_state((names.FAULT,), 60.0)
        reason = _reason(rig)
        rig.finish()
    assert "heave tracking" in reason and "beyond 2e-05 m" in reason, reason
    check_envelope(open_bag(rig.bag, False, tmp_path))


def test_loop_overrun_beyond_its_budget_faults(tmp_path: Path) -> None:
    """Realtime: the platform frozen for 1.2 s; its next cycle is longer than the 0.5 s budget.
    (The stale-data timeouts downstream are raised so that the overrun is what is reported.)"""
    extra = {
        names.SUPERVISOR: {
            "supervisor.wrench_timeout_s": 30.0,
            "supervisor.heartbeat_timeout_s": 30.0,
        },
        names.SETPOINT: {"guard.target_timeout_s": 30.0},
        names.PLATFORM: {"hold.setpoint_timeout_s": 30.0},
    }
    with Rig(tmp_path, "realtime", extra) as rig:
        rig.start()
        rig.wait_setpoints(200)
        rig.kill(names.PLATFORM, signal.SIGSTOP)
        time.sleep(1.2)  # the fault itself: the platform's process is frozen this long
        rig.kill(names.PLATFORM, signal.SIGCONT)
        rig.wait_state((names.FAULT,), 20.0)
        reason = _reason(rig)
        rig.finish()
    assert names.PLATFORM in reason and "budget 500 ms" in reason, reason
    check_envelope(open_bag(rig.bag, False, tmp_path))
