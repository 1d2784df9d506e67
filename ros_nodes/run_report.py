"""What a run achieved, from its bag: cycles, loop rate, jitter, latency, J-metrics; summary.json
and plots (docs/run_summary.md describes every figure).

One definition of a *cycle*: one tick of the loop's clock, the motion platform, which publishes one
measured state stamped ``t_k`` (its wall timer in realtime, one ``/clock`` step in lockstep). A
run's cycles are the slots of the period grid from its first tick ``t_0`` (:func:`run_origin`) to
its last recorded one (the test and the stop after it), ``round((t_last - t_0) / T) + 1``; a head
the bag lost is missing cycles, said as such; each is *recorded* (its measured
state is in the bag) or *missing* from the bag (a tick the platform skipped, or a message the
recorder did not get). All figures below count those cycles:

- *run time*: cycles times T; *test time*: up to the supervisor leaving ``running``;
- *achieved loop rate*: recorded cycles per second of run time;
- *jitter*: ``|dt - T|`` of the intervals between consecutive recorded states (p50, p99, max
  interval, intervals longer than 1.5 T);
- *platform timing* (realtime): the platform's own final count of the same slots: ticks it ran,
  skipped by its timer, late (> 1.5 T), without the answer to the previous state;
- *latency* (realtime only; lockstep time is simulated): setpoint publish time (the sender's
  source timestamp, recorded as MCAP ``publish_time``) minus its stamp, which is the stamp of the
  measured state and of the balance wrench it answers: p50, p99, max;
- *J-metrics* over the test proper (up to the supervisor leaving ``running``: the stop's return
  to neutral is not the test; ``j_metrics_window_s``) against the offline free-flight reference
  (``sim_core.studies.simulation``), through
  ``sim_core.studies.simulation.hybrid_summary`` on the recorded signals, the reference
  interpolated onto the recorded stamps' loop time ``t_k - t_0`` (exact on the lockstep grid);
- *wall time*: the supervisor's ``running`` to its final state, from its publish times
  (:func:`wall_time_s`). The reference is computed
  in a child process with single-threaded BLAS (see :func:`reference_columns`);
- *counts*: the messages the bag holds per topic (every topic, decoded or not).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from msgs_py import topics
from msgs_py.bag.reader import is_finished, read_bag
from ros_nodes import names, run_plots
from ros_nodes.figures import render
from sim_core.run.fidelity import fidelity_summary, judged
from sim_core.run.modes import ClockMode
from sim_core.run.states import RunState
from sim_core.run.timebase import NS_PER_S, S_PER_NS, s_to_ns

ENDED_TEST = (names.STOPPING, *names.ENDED)
"""Supervisor states that end the test proper (the J-metrics window, the plots' marker)."""


def read_run(bag: Path) -> dict[str, Any]:
    """Per-topic arrays of a bag: stamps, positions, wrench moments, publish times."""
    series: dict[str, dict[str, list[Any]]] = {}

    def add(topic: str, stamp_ns: int, publish_ns: int, message: Any) -> None:
        entry = series.setdefault(
            topic, {"stamp": [], "publish": [], "value": [], "log": [], "count": 0}
        )
        entry["count"] += 1
        if topic in (topics.PLATFORM_MEASURED, topics.PLATFORM_SETPOINT, topics.MODEL_TARGET):
            point = message.points[0]
            entry["value"].append(list(point.positions))
        elif topic == topics.BALANCE_WRENCH:
            w = message.wrench
            entry["value"].append([w.force.z, w.torque.x, w.torque.y])
        elif topic == topics.SUPERVISOR_STATE:
            entry["value"].append(message.data)
        else:
            return
        header = getattr(message, "header", None)
        stamp = header.stamp.sec * NS_PER_S + header.stamp.nanosec if header else stamp_ns
        if header and entry["stamp"] and entry["stamp"][-1] == stamp:
            entry["value"].pop()  # a re-send of the same sample (lockstep retry), not a new one
            return
        entry["stamp"].append(stamp)
        entry["publish"].append(publish_ns)
        entry["log"].append(stamp_ns)

    for record in read_bag(bag):
        add(record.topic, record.stamp_ns, record.publish_ns, record.message)
    return series


def reference_columns(config_text: str, duration_s: float) -> dict[str, np.ndarray] | None:
    """Free-flight reference ``(times_s, heave_m, pitch_rad, moment_x_nm)`` for the run.

    Computed in a child process (``python -m ros_nodes.run_report --reference``) with one BLAS
    thread: in a process whose BLAS is threaded the eigen-solution takes seconds to minutes on 2
    cores. Returns None (with the reason printed) if the reference cannot be computed.
    """
    with tempfile.TemporaryDirectory() as work:
        config_path = Path(work) / "config.yaml"
        out_path = Path(work) / "reference.npz"
        config_path.write_text(config_text)
        env = dict(os.environ)
        for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            env[name] = "1"
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "ros_nodes.run_report",
                "--reference",
                str(config_path),
                str(duration_s),
                str(out_path),
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
            check=False,
        )
        if result.returncode != 0 or not out_path.exists():
            print(f"free-flight reference failed: {result.stderr.strip()[-500:]}", file=sys.stderr)
            return None
        with np.load(out_path) as data:
            return {key: data[key] for key in data.files}


def _write_reference(config_path: str, duration_s: float, out_path: str) -> None:
    from sim_core.run_config import load_run_config, with_changes
    from sim_core.studies import simulation

    config = with_changes(load_run_config(config_path), loop={"duration_s": duration_s})
    result = simulation.freeflight_reference(config)
    np.savez(
        out_path,
        times_s=result.times_s,
        heave_m=simulation.platform_heave(result.columns),
        pitch_rad=result.columns["pitch_rad"],
        moment_x_nm=result.columns["moment_x_nm"],
    )


def _percentiles(values: np.ndarray) -> dict[str, float] | None:
    if values.size == 0:
        return None
    return {
        "p50_us": float(np.percentile(values, 50) * 1e6),
        "p99_us": float(np.percentile(values, 99) * 1e6),
        "max_us": float(np.max(values) * 1e6),
    }


def run_origin(
    series: dict[str, Any], clock: str, period_s: float, platform_ticks: int | None = None
) -> tuple[int, int | None]:
    """The stamp of the run's first tick (its loop time 0, the free flight's t = 0) and how many
    ticks before the first recorded one the bag lost (``None``: not known).

    Lockstep: sim time starts at 0 (the lockstep clock's first step). Realtime: the platform's
    ticks lie on a fixed grid and its final report counts them, so the first is ``t_last -
    (ticks - 1) T``; without that count (a run that did not end ``done``) the start is not
    known, and the first recorded tick (measured state or the balance wrench answering it) is
    taken as loop time 0, said as such."""
    period_ns = s_to_ns(period_s)
    measured = series[topics.PLATFORM_MEASURED]["stamp"]
    wrench = series.get(topics.BALANCE_WRENCH, {}).get("stamp") or measured
    first = min(int(measured[0]), int(wrench[0]))
    if clock == ClockMode.LOCKSTEP:
        origin = 0
    elif platform_ticks:
        origin = int(measured[-1]) - (platform_ticks - 1) * period_ns
    else:
        return first, None
    lost = int(np.rint((first - origin) / period_ns))
    if lost < 0:  # the count does not fit the recorded stamps (the tail lost?): not known
        return first, None
    return origin, lost


def cycle_figures(
    stamps_ns: np.ndarray,
    period_s: float,
    sent_ns: np.ndarray | None = None,
    origin_ns: int | None = None,
) -> dict[str, Any]:
    """Cycles, run time, loop rate and jitter of the recorded tick stamps (module doc).

    ``sent_ns``, the times the platform sent each state (realtime), gives the jitter of the ticks
    as they ran, and how late each state went out after its stamp (``tick_lateness``); without
    it (lockstep) the jitter is that of the stamps. ``origin_ns``, the run's first tick
    (:func:`run_origin`), counts the cycles from there: a head the bag lost is missing cycles."""
    period_ns = s_to_ns(period_s)
    start = int(stamps_ns[0]) if origin_ns is None else min(origin_ns, int(stamps_ns[0]))
    cycles = int(np.rint((stamps_ns[-1] - start) / period_ns)) + 1
    recorded = int(stamps_ns.size)
    run_time_s = cycles * period_s
    times_ns = stamps_ns if sent_ns is None else sent_ns
    dt = np.diff(times_ns) * S_PER_NS
    deviation = np.abs(dt - period_s)
    figures: dict[str, Any] = {
        "cycles": cycles,
        "cycles_recorded": recorded,
        "cycles_missing_from_bag": max(cycles - recorded, 0),
        "run_time_s": run_time_s,
        "loop_rate_hz": 1.0 / period_s,
        "achieved_loop_rate_hz": recorded / run_time_s,
        "jitter": {
            "p50_abs_us": float(np.percentile(deviation, 50) * 1e6),
            "p99_abs_us": float(np.percentile(deviation, 99) * 1e6),
            "max_interval_ms": float(np.max(dt) * 1e3),
            "late_intervals": int(np.count_nonzero(dt > 1.5 * period_s)),
        },
    }
    if sent_ns is not None:
        figures["tick_lateness"] = _percentiles((sent_ns - stamps_ns) * S_PER_NS)
    return figures


def summarize(
    series: dict[str, Any],
    period_s: float,
    clock: str,
    reference: dict[str, np.ndarray] | None,
    platform_ticks: int | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The summary mapping and the aligned signals used for the plots. ``platform_ticks``: the
    platform's final tick count (realtime), which places the run's first tick
    (:func:`run_origin`)."""
    summary: dict[str, Any] = {"counts": {t: v["count"] for t, v in series.items()}}
    measured = series.get(topics.PLATFORM_MEASURED)
    if not measured or len(measured["stamp"]) < 2:
        summary["error"] = "fewer than 2 measured platform states recorded"
        return summary, {}
    stamps = np.asarray(measured["stamp"], dtype=np.int64)
    origin_ns, lost = run_origin(series, clock, period_s, platform_ticks)
    summary.update(_timing(series, stamps, period_s, clock, origin_ns))
    summary["cycles_lost_at_head"] = lost
    summary["recording_starts_s"] = (int(stamps[0]) - origin_ns) * S_PER_NS
    states = series.get(topics.SUPERVISOR_STATE, {"value": []})["value"]
    summary["supervisor_states"] = list(dict.fromkeys(states))
    common, signals = _aligned_signals(series, origin_ns)
    if len(common) < 2:
        return summary, signals
    summary["j_metrics"] = None
    if reference is not None:
        summary.update(
            _judge(series, clock, period_s, common=common, signals=signals, reference=reference)
        )
    return summary, signals


def _timing(
    series: dict[str, Any], stamps: np.ndarray, period_s: float, clock: str, origin_ns: int
) -> dict[str, Any]:
    """Cycles, rate, jitter, missing setpoints and (realtime) the loop's latency."""
    measured = series[topics.PLATFORM_MEASURED]
    sent = None
    if clock == ClockMode.REALTIME and None not in measured["publish"]:
        sent = np.asarray(measured["publish"], dtype=np.int64)
    timing = cycle_figures(stamps, period_s, sent, origin_ns)
    setpoint = series.get(topics.PLATFORM_SETPOINT, {"stamp": [], "publish": [], "value": []})
    # recorded cycles (measured stamps) with no setpoint of their stamp: never negative (a
    # lockstep re-send repeats a setpoint's stamp; setpoints after the last state add none)
    answered = np.isin(stamps, np.asarray(setpoint["stamp"], dtype=np.int64))
    timing["setpoints_missing"] = int(np.count_nonzero(~answered))
    timing["latency_balance_stamp_to_setpoint_publish"] = None
    if clock == ClockMode.REALTIME and setpoint["stamp"] and setpoint["publish"][0] is not None:
        latency = (
            np.asarray(setpoint["publish"], dtype=np.int64)
            - np.asarray(setpoint["stamp"], dtype=np.int64)
        ) * S_PER_NS
        timing["latency_balance_stamp_to_setpoint_publish"] = _percentiles(latency)
    return timing


def _aligned_signals(
    series: dict[str, Any], origin_ns: int
) -> tuple[list[int], dict[str, np.ndarray]]:
    """The stamps every loop topic has, and the plotted signals at them (none if under 2), on
    the run's loop time ``t_s`` (from ``origin_ns``, its first tick, not the first one recorded:
    the free flight is compared at the same loop time)."""

    def by_stamp(topic: str) -> dict[int, list[float]]:
        entry = series.get(topic, {"stamp": [], "value": []})
        return dict(zip(entry["stamp"], entry["value"], strict=True))

    meas, sp, tg, wr = (
        by_stamp(t)
        for t in (
            topics.PLATFORM_MEASURED,
            topics.PLATFORM_SETPOINT,
            topics.MODEL_TARGET,
            topics.BALANCE_WRENCH,
        )
    )
    common = sorted(set(meas) & set(sp) & set(wr) & set(tg))
    signals: dict[str, np.ndarray] = {}
    if len(common) < 2:
        return common, signals
    signals["stamp_ns"] = np.asarray(common, dtype=np.int64)
    signals["t_s"] = (signals["stamp_ns"] - origin_ns) * S_PER_NS
    for name, source, index in (
        ("heave_m", meas, 0),
        ("pitch_rad", meas, 1),
        ("setpoint_heave_m", sp, 0),
        ("setpoint_pitch_rad", sp, 1),
        ("target_heave_m", tg, 0),
        ("target_pitch_rad", tg, 1),
        ("force_z_n", wr, 0),
        ("moment_x_nm", wr, 1),
    ):
        signals[name] = np.array([source[s][index] for s in common])
    return common, signals


def _judge(
    series: dict[str, Any],
    clock: str,
    period_s: float,
    *,
    common: list[int],
    signals: dict[str, np.ndarray],
    reference: dict[str, np.ndarray],
) -> dict[str, Any]:
    """J-metrics against the free-flight ``reference`` (its signals are added to ``signals``),
    up to the supervisor leaving ``running``: they judge the test, not the stop."""
    from sim_core.studies.simulation import hybrid_summary

    columns = {
        name: np.interp(signals["t_s"], reference["times_s"], reference[name])
        for name in ("heave_m", "pitch_rad", "moment_x_nm")
    }
    for name, values in columns.items():
        signals[f"reference_{name}"] = values
    ref = SimpleNamespace(
        columns=columns,
        summary={"peak_root_bending_moment_nm": float(np.max(np.abs(reference["moment_x_nm"])))},
    )
    stop_ns = run_plots.state_time_ns(series, clock, ENDED_TEST)
    window = np.asarray(common, dtype=np.int64) < (stop_ns if stop_ns is not None else 2**62)
    if window.sum() < 2:
        return {"j_metrics": None}
    judged = {name: values[window] for name, values in signals.items()}
    ref.columns = {name: values[window] for name, values in columns.items()}
    return {
        "j_metrics": hybrid_summary(judged["t_s"], judged, ref, period_s),
        "j_metrics_window_s": float(judged["t_s"][-1]),
    }


def _compensated(run: Any) -> bool:
    """Whether the run's delay compensation was on (its config, unless the launcher's parameters
    turned it off: ``run --no-compensation``)."""
    comp = run.config.compensation
    overrides = getattr(run.options, "extra_params", {}).get("/**", {})
    enabled = bool(overrides.get("compensation.enabled", comp.enabled))
    if not enabled or comp.delay == "none" or run.options.mode != "feedback":
        return False
    assumed = comp.assumed(run.config.platform).axes()  # a lead only if it assumes a lag
    return any(a.delay_s > 0 or a.natural_frequency_hz is not None for a in assumed)


def model_inputs(values: dict[str, Any]) -> dict[str, float | int] | None:
    """The model's lost inputs from its last diagnostics (``None``: not reported): ticks whose
    wrench never came, the longest gap (s) and the time of the tick that ended it
    (:class:`sim_core.hybrid.model_stage.ModelStage`)."""
    if "lost_ticks" not in values:
        return None
    return {
        "lost_ticks": int(float(values["lost_ticks"])),
        "longest_gap_s": float(values.get("longest_gap_s", 0.0)),
        "longest_gap_at_s": float(values.get("longest_gap_at_s", 0.0)),
    }


def wall_time_s(series: dict[str, Any]) -> float | None:
    """Wall-clock seconds from the supervisor entering ``running`` to its final state, from the
    supervisor's own publish times of the two states in the bag (the same wall clock in both
    modes: in lockstep it is how long the simulated run took); None when the bag lacks either."""
    states = series.get(topics.SUPERVISOR_STATE, {"value": [], "publish": []})
    published = dict(zip(states["value"], states["publish"], strict=True))
    ended = [published[state] for state in names.ENDED if published.get(state) is not None]
    start = published.get(names.RUNNING)
    if start is None or not ended:
        return None
    return (min(ended) - start) * S_PER_NS


INTERRUPTS = {"SIGINT": "interrupted (Ctrl-C)", "SIGTERM": "interrupted (SIGTERM)"}
"""What a signal to the launcher is called in the run's reason."""


def final_reason(run: Any) -> str:
    """Why the run ended as it did, naming what failed and where: the supervisor's reason for the
    final state (not an older one: the reason arrives on /diagnostics after the state), and a node
    that died during the run."""
    reason = run.reason if run.reason_state == run.state else ""
    interrupt = INTERRUPTS.get(getattr(run, "interrupt_signal", ""), "")
    if interrupt:  # the launcher stopped the run for a signal: that is why it ended
        reason = f"{interrupt}: {reason}" if reason else interrupt
    died = getattr(run, "died", None)
    if died is not None:
        what = f"node {died.name} exited with code {died.returncode} during the run"
        reason = f"{reason}; {what}" if reason else what
    if not reason and run.state == names.FAULT:
        reason = "the supervisor's reason for the fault did not arrive (see logs/supervisor.log)"
    return reason


def _platform_timing(run: Any) -> dict[str, Any] | None:
    """The realtime platform's own tick counts (its last diagnostics), or None."""
    platform = getattr(run, "node_values", {}).get(names.PLATFORM, {})
    if run.options.clock != ClockMode.REALTIME or "ticks" not in platform:
        return None
    timing: dict[str, Any] = {
        key: int(platform[key])
        for key in ("ticks", "caught_up_ticks", "late_ticks", "late_setpoints")
        if key in platform
    }
    # final with its deactivation after done; else its last report during the run
    timing["final"] = platform.get("lifecycle") == "inactive"
    return timing


def test_point(config: Any) -> dict[str, Any]:
    """What a test matrix varies, as the run had it: the airspeed and the gust."""
    gust = config.gust
    return {
        "speed_m_s": config.flight.speed_m_s,
        "gust": {
            "kind": str(gust.kind),
            "amplitude_m_s": gust.amplitude_m_s,
            "gradient_m": gust.gradient_m,
        },
    }


def report(run: Any, printer: Any = print) -> dict[str, Any] | None:
    """Summary of a finished :class:`ros_nodes.launcher.Launch`: printed, summary.json, plots."""
    from sim_core.run_config import run_config_text

    bag = Path(run.bag)
    try:
        series = read_run(bag)
    except Exception as error:
        printer(f"cannot read the bag {bag}: {error}")
        return None
    period_s = run.config.loop.period_s
    reference = reference_columns(run_config_text(run.config), run.duration_s)
    timing = _platform_timing(run)
    ticks = timing.get("ticks") if timing is not None and timing.get("final") else None
    summary, signals = summarize(series, period_s, run.options.clock, reference, ticks)
    summary = {
        "mode": run.options.mode,
        "clock": run.options.clock,
        "requested_duration_s": run.duration_s,
        "test_point": test_point(run.config),
        "wall_time_s": wall_time_s(series),
        "final_state": run.state,
        "reason": final_reason(run),
        "interrupted": bool(getattr(run, "interrupt_signal", "")),
        "compensated": _compensated(run),
        "nodes": list(run.nodes),
        "exit_codes": run.exit_codes,
        "bag": str(bag),
        "bag_finalised": is_finished(bag),
        **summary,
    }
    if timing is not None:
        summary["platform_timing"] = timing
    node_values = getattr(run, "node_values", {})
    fidelity = fidelity_summary(node_values.get(names.MODEL, {}))
    if fidelity is not None:  # the model stage's own estimate (sim_core.run.fidelity)
        summary["fidelity"] = judged(fidelity, str(run.state))
    inputs = model_inputs(node_values.get(names.MODEL, {}))
    if inputs is not None:
        summary["model_inputs"] = inputs
    summary["test_time_s"] = summary.get("j_metrics_window_s")
    events = {
        "t0_ns": int(signals["stamp_ns"][0] - s_to_ns(float(signals["t_s"][0]))) if signals else 0,
        "stop_ns": run_plots.state_time_ns(series, run.options.clock, ENDED_TEST),
        "fault_ns": run_plots.state_time_ns(series, run.options.clock, (names.FAULT,)),
        "reason": summary["reason"],
    }
    if run.state == names.FAULT and events["fault_ns"] is None:  # the bag missed the state
        events["fault_ns"] = events["stop_ns"] or (
            int(signals["stamp_ns"][-1]) if signals else None
        )
    figures = run_plots.run_figures(
        signals,
        series,
        period_s=period_s,
        mode=run.options.mode,
        clock=run.options.clock,
        events=events,
    )
    summary["plots"] = [render(figure, bag).name for figure in figures]
    (bag / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    printer(format_summary(summary))
    return summary


def _head_lines(summary: dict[str, Any]) -> list[str]:
    """What the bag lost at the head of the run, and the supervisor states it lacks."""
    lines = []
    lost = summary.get("cycles_lost_at_head", 0)
    if lost is None:
        lines.append(
            "  the run's first tick is not known from the bag (no final count of the platform's "
            "ticks): cycles, loop time and the comparison with free flight start at the first "
            "recorded tick"
        )
    elif lost:
        lines.append(
            f"  the bag lost the head of the run: its first {lost} cycles "
            f"({summary.get('recording_starts_s', 0.0):.3f} s); they count as missing, and the "
            "comparison with free flight is at the recorded stamps' loop time"
        )
    final, states = summary.get("final_state"), summary.get("supervisor_states")
    if final and states is not None and final not in states:
        lines.append(
            f"  the bag lacks the supervisor's final state {final} (states recorded: "
            f"{', '.join(states) or 'none'})"
        )
    return lines


def _cycle_lines(summary: dict[str, Any]) -> list[str]:
    """Cycles, rate, jitter and the platform's own count, one definition of a cycle throughout."""
    period_ms = 1e3 / summary["loop_rate_hz"]
    test = summary.get("test_time_s")
    span = f"{summary['run_time_s']:.3f} s of loop time" + (
        f" (the test {test:.3f} s, then the stop)" if test is not None else ""
    )
    wall = f", wall {summary['wall_time_s']:.1f} s" if summary.get("wall_time_s") else ""
    jitter = summary["jitter"]
    lines = [
        f"  {summary['cycles']} cycles of {period_ms:g} ms over {span}{wall}: "
        f"{summary['cycles_recorded']} recorded, {summary['cycles_missing_from_bag']} missing "
        "from the bag",
        *_head_lines(summary),
        f"  loop rate {summary['achieved_loop_rate_hz']:.1f} Hz of recorded cycles (target "
        f"{summary['loop_rate_hz']:.0f} Hz); jitter |dt - T|: p50 {jitter['p50_abs_us']:.1f} us, "
        f"p99 {jitter['p99_abs_us']:.1f} us, max interval {jitter['max_interval_ms']:.2f} ms, "
        f"{jitter['late_intervals']} intervals > 1.5 T",
    ]
    if summary.get("setpoints_missing"):
        lines.append(f"  {summary['setpoints_missing']} recorded cycles without their setpoint")
    timing = summary.get("platform_timing")
    if timing:
        which = "own count" if timing.get("final", True) else "last report during the run"
        lines.append(
            f"  platform's {which}: {timing.get('ticks', 0)} ticks, "
            f"{timing.get('caught_up_ticks', 0)} of them caught up after a late timer call, "
            f"{timing.get('late_ticks', 0)} timer calls late (> 1.5 T), "
            f"{timing.get('late_setpoints', 0)} ticks without the answer to the previous state"
        )
    inputs = summary.get("model_inputs")
    if inputs and inputs["lost_ticks"]:
        lines.append(
            f"  model: {inputs['lost_ticks']} ticks without their balance wrench (stepped on "
            f"interpolated input), the longest gap {1e3 * inputs['longest_gap_s']:.0f} ms, "
            f"to t = {inputs['longest_gap_at_s']:.3f} s"
        )
    lateness = summary.get("tick_lateness")
    if lateness:
        lines.append(
            f"  states sent after their stamp: p50 {lateness['p50_us']:.0f} us, "
            f"p99 {lateness['p99_us']:.0f} us, max {lateness['max_us']:.0f} us"
        )
    return lines


def _percent(fraction: float | None) -> str:
    return "n/a" if fraction is None else f"{100 * fraction:.2f} %"


TRACKING_LEAD_NOTE = (
    "    J1-J3 compare the command sent to the platform with its measured motion. The delay",
    "    compensation sends the command ahead of the wanted motion by design (the assumed delay,",
    "    the servo inverse), so J1 is about the platform's delay and J2, J3 measure that lead,",
    "    not an error: the test's quality is the error against free flight.",
)
"""Printed beside J1-J3 of a compensated run (docs/run_summary.md, "J-metrics")."""


def tracking_lines(j: dict[str, Any], compensated: bool) -> list[str]:
    """J1-J3 of the platform's tracking per axis, and what they mean under compensation."""
    lines = []
    for axis in ("heave", "pitch"):
        t = j.get(f"tracking_{axis}")
        if t:
            lines.append(
                f"  tracking {axis}: J1 delay {1000 * t['J1_delay_s']:.3f} ms, "
                f"J2 {t['J2_normalized_rms_error']:.4f}, J3 {t['J3_normalized_peak_error']:.4f}"
            )
    if lines and compensated:
        lines += TRACKING_LEAD_NOTE
    return lines


def format_summary(summary: dict[str, Any]) -> str:
    lines = [
        f"run: {summary['mode']} on the {summary['clock']} clock, ended "
        + (summary["final_state"] or "in a state the launcher never heard from the supervisor")
        + (f" ({summary['reason']})" if summary.get("reason") else ""),
    ]
    fidelity = summary.get("fidelity")
    if fidelity:
        est = fidelity["estimated_error"]
        if not fidelity["within_tolerance"] and summary["final_state"] == RunState.DONE:
            lines.append(
                f"  OUT OF TOLERANCE: the run's own estimate of its root-moment error is "
                f"{100 * est['moment_x_nm']:.1f} %, beyond the tolerance of "
                f"{100 * fidelity['tolerance']:g} %"
            )
        lines.append(
            f"  fidelity (the run's own estimate): root moment {100 * est['moment_x_nm']:.2f} %, "
            f"heave {100 * est['heave_m']:.2f} %, pitch {100 * est['pitch_rad']:.2f} %: "
            f"{fidelity['verdict']} (tolerance {100 * fidelity['tolerance']:g} %)"
        )
    if "cycles" in summary:
        lines += _cycle_lines(summary)
        latency = summary.get("latency_balance_stamp_to_setpoint_publish")
        if latency:
            lines.append(
                f"  latency balance stamp -> setpoint publish: p50 {latency['p50_us']:.0f} us, "
                f"p99 {latency['p99_us']:.0f} us, max {latency['max_us']:.0f} us"
            )
        j = summary.get("j_metrics")
        if j:
            window = summary.get("j_metrics_window_s")
            lines.append(
                "  vs free flight"
                + (f" over the test's {window:.3f} s" if window is not None else "")
                + " (errors as % of the free-flight peak):"
            )
            for name in ("heave_m", "pitch_rad", "moment_x_nm"):
                c = j[f"vs_freeflight_{name}"]
                lines.append(
                    f"    {name:12s} RMS error {c['rms_error']:.3g} "
                    f"({_percent(c['normalized_rms_error'])}), "
                    f"peak error {c['peak_error']:.3g} ({_percent(c['normalized_peak_error'])})"
                )
            lines.append(
                f"  peak root bending moment {j['peak_root_bending_moment_nm']:.4g} N m "
                f"(free flight {j['freeflight_peak_root_bending_moment_nm']:.4g} N m)"
            )
            lines += tracking_lines(j, bool(summary.get("compensated")))
    lines.append(
        f"  bag: {summary['bag']} ({'finalised' if summary['bag_finalised'] else 'NOT finalised'})"
        ", summary.json and plots inside it"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="internal: free-flight reference for a run")
    parser.add_argument("--reference", nargs=3, metavar=("CONFIG", "DURATION_S", "OUT_NPZ"))
    args = parser.parse_args(argv)
    if args.reference:
        config, duration, out = args.reference
        _write_reference(config, float(duration), out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
