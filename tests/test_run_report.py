"""The run summary and plots of ros_nodes.run_report / run_plots, on synthetic and shipped bags:
counts of every topic, one definition of a cycle, lockstep and realtime timing plots, the
feedforward labels, the free-flight contrast with its error trace, and the fault marker."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from msgs_py import topics
from msgs_py.bag.reader import mcap_file
from ros_nodes import names, run_plots, run_report

REPO = Path(__file__).resolve().parent.parent
PERIOD_S = 1e-3
MS = 1_000_000


def _entry(stamps: list[int], values: list | None = None, publish: list | None = None) -> dict:
    values = values if values is not None else [[0.0, 0.0]] * len(stamps)
    publish = publish if publish is not None else [None] * len(stamps)
    return {
        "stamp": stamps,
        "publish": publish,
        "value": values,
        "log": stamps,
        "count": len(stamps),
    }


@pytest.mark.parametrize("bag", ["feedback", "feedforward"])
def test_counts_are_every_message_the_bag_holds(bag: str) -> None:
    from mcap.reader import make_reader

    path = REPO / "bags" / bag
    with mcap_file(path).open("rb") as stream:
        raw = Counter(ch.topic for _, ch, _ in make_reader(stream).iter_messages())
    series = run_report.read_run(path)
    summary, _ = run_report.summarize(series, PERIOD_S, "lockstep", None)
    assert summary["counts"] == dict(raw), (summary["counts"], raw)
    for topic in (topics.DIAGNOSTICS, topics.ROSOUT, topics.CLOCK_TOPIC, topics.SETPOINT_COMMAND):
        assert summary["counts"][topic] > 0, topic


def _realtime_run() -> dict:
    """2.503 s of 1 ms ticks (the test and the stop), 9 of them (k = 100..108) missing."""
    stamps = [k * MS for k in range(2503) if not 100 <= k <= 108]
    return {topics.PLATFORM_MEASURED: _entry(stamps)}


def test_one_definition_of_a_cycle_throughout_the_summary() -> None:
    summary, _ = run_report.summarize(_realtime_run(), PERIOD_S, "realtime", None)
    assert summary["cycles"] == 2503  # slots from the first tick to the last, both included
    assert summary["cycles_recorded"] == 2494
    assert summary["cycles_missing_from_bag"] == 9
    assert summary["run_time_s"] == pytest.approx(2.503)
    assert summary["achieved_loop_rate_hz"] == pytest.approx(2494 / 2.503)
    jitter = summary["jitter"]
    # 2492 intervals of exactly 1 ms and one of 10 ms: the percentiles and the maximum agree
    assert jitter["p50_abs_us"] == pytest.approx(0.0, abs=1e-6)
    assert jitter["p99_abs_us"] == pytest.approx(0.0, abs=1e-6)
    assert jitter["max_interval_ms"] == pytest.approx(10.0)
    assert jitter["late_intervals"] == 1
    summary.update(
        mode="feedback",
        clock="realtime",
        final_state=names.DONE,
        reason="",
        bag="b",
        bag_finalised=True,
        test_time_s=2.0,
        wall_time_s=3.0,
        platform_timing={"ticks": 2503, "caught_up_ticks": 9, "late_ticks": 1, "late_setpoints": 0},
    )
    text = run_report.format_summary(summary)
    assert "2503 cycles of 1 ms over 2.503 s of loop time (the test 2.000 s, then the stop)" in text
    assert "2494 recorded, 9 missing from the bag" in text
    assert "2503 ticks, 9 of them caught up after a late timer call" in text, text
    assert "std" not in text, text
    assert "model:" not in text  # no figures from the model: no line
    # the model's own diagnostics (strings, as /diagnostics carries them) into the summary
    inputs = run_report.model_inputs(
        {"lost_ticks": "350", "longest_gap_s": "0.3", "longest_gap_at_s": "12.1"}
    )
    assert inputs == {"lost_ticks": 350, "longest_gap_s": 0.3, "longest_gap_at_s": 12.1}
    assert run_report.model_inputs({"steps": "10"}) is None
    text = run_report.format_summary({**summary, "model_inputs": inputs})
    assert "model: 350 ticks without their balance wrench (stepped on interpolated input), " in text
    assert "the longest gap 300 ms, to t = 12.100 s" in text, text


def test_lockstep_timing_shows_wall_time_per_step() -> None:
    wall_ms = [5.0] * 50
    wall_ms[20] = 50.0
    epoch_ns = 1_797_000_000 * 10**9  # publish times are wall clock, stamps sim time
    publish = [epoch_ns + round(sum(wall_ms[:k]) * MS) for k in range(51)]
    measured = _entry([k * MS for k in range(51)], publish=publish)
    figure = run_plots.timing_figure(
        {topics.PLATFORM_MEASURED: measured}, PERIOD_S, "feedback", "lockstep", {}
    )
    assert figure is not None
    steps = figure.panel("wall time per step")
    np.testing.assert_allclose(steps.curves[0].y, wall_ms)
    assert steps.xlabel == "step"
    (histogram,) = figure.panel("steps").histograms
    np.testing.assert_allclose(histogram.values, wall_ms)
    for panel in figure.panels:
        assert panel.xlabel and panel.ylabel, panel
        assert "latency" not in panel.xlabel + panel.ylabel


def test_realtime_latency_histogram_is_clipped_and_counts_the_outliers() -> None:
    stamps = [k * MS for k in range(1000)]
    latency_ns = [500_000] * 999 + [10_700_000]
    setpoint = _entry(stamps, publish=[s + d for s, d in zip(stamps, latency_ns, strict=True)])
    series = {topics.PLATFORM_MEASURED: _entry(stamps), topics.PLATFORM_SETPOINT: setpoint}
    figure = run_plots.timing_figure(series, PERIOD_S, "feedback", "realtime", {})
    assert figure is not None
    panel = figure.panel("setpoints")
    (histogram,) = panel.histograms
    _, high = histogram.value_range or (None, None)
    assert high is not None and high < 10_700.0 and high >= 500.0
    assert panel.yscale == "log" and "1 of 1000 beyond" in panel.note and "10700 us" in panel.note
    assert panel.xlabel == "balance stamp to setpoint publish [us]"
    assert figure.panel("tick interval").xlabel == "cycle"


def test_realtime_tick_intervals_are_those_of_the_send_times() -> None:
    """The stamps sit on the tick grid (a late timer call runs the ticks it missed, each at its
    own stamp); a late tick shows in the times the states were sent, as in the summary."""
    stamps = [k * MS for k in range(100)]
    sent = [s + 100_000 for s in stamps]
    sent[50] = sent[51] = sent[52]  # a timer call 2 ms late runs ticks 50 to 52 at once
    series = {topics.PLATFORM_MEASURED: _entry(stamps, publish=sent)}
    figure = run_plots.timing_figure(series, PERIOD_S, "feedback", "realtime", {})
    assert figure is not None
    (line, _period) = figure.panel("tick interval").curves
    assert max(line.y) == pytest.approx(3.0) and min(line.y) == pytest.approx(0.0)


def _signals() -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 1.0, 101)
    run = np.sin(2 * np.pi * t)
    signals = {"t_s": t, "stamp_ns": (t * 1e9).astype(np.int64), "moment_x_nm": run}
    signals["reference_moment_x_nm"] = 0.9 * run
    for axis, unit in (("heave", "m"), ("pitch", "rad")):
        for prefix in ("", "setpoint_", "target_", "reference_"):
            signals[f"{prefix}{axis}_{unit}"] = run
    return signals


def test_feedforward_plots_say_feedforward() -> None:
    signals = _signals()
    motion = run_plots.motion_figure(signals, "feedforward", "lockstep", {})
    loads = run_plots.loads_figure(signals, "feedforward", "lockstep", {})
    labels = motion.panel("heave").labels() + loads.panel("root bending").labels()
    assert "played profile (feedforward target)" in labels, labels
    assert "balance M_x (feedforward run)" in labels, labels
    assert not [label for label in labels if "model target" in label or "hybrid" in label]
    feedback = run_plots.motion_figure(signals, "feedback", "lockstep", {})
    assert "model target" in feedback.panel("heave").labels()


def test_loads_contrast_free_flight_and_show_the_error() -> None:
    signals = _signals()
    loads = run_plots.loads_figure(signals, "feedback", "lockstep", {})
    run_line, free_line = loads.panel("root bending").curves
    assert free_line.label == "free flight M_x"
    assert (run_line.style, run_line.color) == ("solid", "C0")
    assert (free_line.style, free_line.color) == ("dashed", "black")
    error = loads.panel("M_x error").curves[0]
    np.testing.assert_allclose(error.y, 0.1 * signals["moment_x_nm"], atol=1e-15)


def test_a_faulted_run_is_marked_on_every_time_history() -> None:
    signals = _signals()
    reason = "setpoint_publisher: envelope guard: heave target 0.2 m beyond the stroke 0.1 m"
    events = {"t0_ns": 0, "stop_ns": 600 * MS, "fault_ns": 600 * MS, "reason": reason}
    figures = run_plots.run_figures(
        signals, {}, period_s=PERIOD_S, mode="feedback", clock="lockstep", events=events
    )
    assert [f.file_name for f in figures] == ["motion.png", "loads.png"]
    for figure in figures:
        assert "FAULT" in figure.title
        for panel in figure.panels:
            (marker,) = panel.markers
            assert marker.x == pytest.approx(0.6) and marker.label.startswith("FAULT: setpoint")
    done = {"t0_ns": 0, "stop_ns": 800 * MS, "reason": ""}
    motion = run_plots.motion_figure(signals, "feedback", "lockstep", done)
    (marker,) = motion.panel("heave").markers
    assert marker.label == "end of the test" and marker.x == pytest.approx(0.8)
    assert "FAULT" not in motion.title


def test_the_supervisors_fault_time_comes_from_the_recorded_states() -> None:
    states = _entry([0, 0, 5 * MS, 7 * MS], values=["idle", "running", "fault", "done"])
    series = {topics.SUPERVISOR_STATE: states}
    assert run_plots.state_time_ns(series, "lockstep", (names.FAULT,)) == 5 * MS
    assert run_plots.state_time_ns(series, "lockstep", run_report.ENDED_TEST) == 5 * MS


class _Died:
    name = names.RECORDER
    returncode = -9


class _Run:
    def __init__(self, state: str, reason: str, reason_state: str, died: object = None) -> None:
        self.state, self.reason, self.reason_state, self.died = state, reason, reason_state, died


def test_a_fault_line_says_what_failed_not_which_run() -> None:
    # the recorder was killed: the supervisor's last reason is still the running state's
    run = _Run(names.FAULT, "feedback run, lockstep clock", names.RUNNING, _Died())
    reason = run_report.final_reason(run)
    assert "feedback run, lockstep clock" not in reason, reason
    assert reason == "node recorder exited with code -9 during the run", reason
    heartbeat = "recorder: no diagnostics for 3.1 s (heartbeat timeout 3.0 s): node dead or frozen"
    both = run_report.final_reason(_Run(names.FAULT, heartbeat, names.FAULT, _Died()))
    assert both.startswith(heartbeat) and both.endswith("exited with code -9 during the run")
    silent = run_report.final_reason(_Run(names.FAULT, "feedback run, lockstep clock", "running"))
    assert "did not arrive" in silent and "supervisor.log" in silent, silent
    assert run_report.final_reason(_Run(names.DONE, "stop requested", names.DONE)) == (
        "stop requested"
    )


def _loop_run(first_k: int, last_k: int, setpoint_from_k: int, origin_ns: int) -> tuple[dict, dict]:
    """A realtime run on the 1 ms grid from ``origin_ns`` whose bag holds ticks ``first_k`` to
    ``last_k`` (setpoints from ``setpoint_from_k``), every signal the free flight's at its loop
    time; and that free flight (an independent sine, not the code's output)."""
    times = np.arange(0, 3000) * PERIOD_S
    reference = {
        "times_s": times,
        "heave_m": 0.01 * np.sin(2 * np.pi * 1.5 * times),
        "pitch_rad": 0.002 * np.sin(2 * np.pi * 2.0 * times),
        "moment_x_nm": 0.2 * np.sin(2 * np.pi * 3.0 * times),
    }
    ks = list(range(first_k, last_k + 1))
    stamps = [origin_ns + k * MS for k in ks]

    def at(name: str, k: int) -> float:
        return float(reference[name][k])

    motion = [[at("heave_m", k), at("pitch_rad", k)] for k in ks]
    series = {
        topics.PLATFORM_MEASURED: _entry(stamps, motion),
        topics.MODEL_TARGET: _entry(stamps, motion),
        topics.BALANCE_WRENCH: _entry(stamps, [[0.0, at("moment_x_nm", k), 0.0] for k in ks]),
        topics.PLATFORM_SETPOINT: _entry(
            [s for s, k in zip(stamps, ks, strict=True) if k >= setpoint_from_k],
            [m for m, k in zip(motion, ks, strict=True) if k >= setpoint_from_k],
        ),
    }
    return series, reference


def test_a_lost_head_is_counted_and_the_comparison_aligns_on_the_stamps() -> None:
    """issue 20: a recorder that lost the first 0.9 s made the plots and J-metrics align the
    first recorded tick with t = 0 of the free flight (a 95 % 'error'), and the loss unseen."""
    origin = 1_700_000_000 * 1_000_000_000
    series, reference = _loop_run(900, 2499, 900, origin)
    summary, signals = run_report.summarize(series, PERIOD_S, "realtime", reference, 2500)
    assert summary["cycles_lost_at_head"] == 900 and summary["cycles"] == 2500, summary
    assert summary["cycles_missing_from_bag"] == 900
    assert summary["recording_starts_s"] == pytest.approx(0.9)
    assert signals["t_s"][0] == pytest.approx(0.9)
    for name in ("heave_m", "pitch_rad", "moment_x_nm"):
        error = summary["j_metrics"][f"vs_freeflight_{name}"]["normalized_rms_error"]
        assert error <= 1e-12, (name, error)
    summary.update(mode="feedback", clock="realtime", final_state=names.FAULT, reason="x")
    summary.update(bag="b", bag_finalised=True)
    text = run_report.format_summary(summary)
    assert "the bag lost the head of the run: its first 900 cycles (0.900 s)" in text, text
    assert "lacks the supervisor's final state fault" in text, text
    # without the platform's final count the start is not known, and the summary says so
    unknown, _ = run_report.summarize(series, PERIOD_S, "realtime", reference, None)
    assert unknown["cycles_lost_at_head"] is None and unknown["cycles"] == 1600
    unknown.update(mode="feedback", clock="realtime", final_state="done", reason="", bag="b")
    unknown.update(bag_finalised=True, supervisor_states=["done"])
    assert "first tick is not known from the bag" in run_report.format_summary(unknown)


def test_ticks_before_the_first_setpoint_do_not_shift_the_comparison() -> None:
    """A realtime platform ticks before the loop's first answer: the first common stamp is not
    loop time 0 (a realtime run printed a 93 % moment error for 1.7 %)."""
    series, reference = _loop_run(0, 1499, 36, 1_798_000_000 * 1_000_000_000)
    summary, signals = run_report.summarize(series, PERIOD_S, "realtime", reference, 1500)
    assert summary["cycles_lost_at_head"] == 0 and signals["t_s"][0] == pytest.approx(0.036)
    error = summary["j_metrics"]["vs_freeflight_moment_x_nm"]["normalized_rms_error"]
    assert error <= 1e-12, error


def test_the_wall_time_is_the_supervisors_running_to_its_end_as_published() -> None:
    """issue 20: 'wall 0.0 s' for a 0.83 s run (the launcher's view, which lagged the run)."""
    publish = [10 * MS, 20 * MS, 30 * MS, 30 * MS + 830 * MS]
    states = [names.IDLE, names.ARMED, names.RUNNING, names.FAULT]
    series = {topics.SUPERVISOR_STATE: _entry([0, 0, 0, 0], states, publish)}
    assert run_report.wall_time_s(series) == pytest.approx(0.83)
    series[topics.SUPERVISOR_STATE] = _entry([0, 0], [names.IDLE, names.ARMED], [0, 1])
    assert run_report.wall_time_s(series) is None


def _judged_summary(compensated: bool) -> dict:
    comparison = {"rms_error": 1e-3, "peak_error": 4e-3}
    comparison.update(normalized_rms_error=0.004, normalized_peak_error=0.016)
    tracking = {"J1_delay_s": 0.0167, "J2_normalized_rms_error": 0.25}
    tracking["J3_normalized_peak_error"] = 0.4
    j = {f"vs_freeflight_{n}": comparison for n in ("heave_m", "pitch_rad", "moment_x_nm")}
    j.update(tracking_heave=tracking, tracking_pitch=tracking)
    j.update(peak_root_bending_moment_nm=0.25, freeflight_peak_root_bending_moment_nm=0.247)
    summary, _ = run_report.summarize(_realtime_run(), PERIOD_S, "realtime", None)
    summary.update(mode="feedback", clock="lockstep", final_state=names.DONE, reason="", bag="b")
    summary.update(bag_finalised=True, j_metrics=j, j_metrics_window_s=0.5)
    summary["compensated"] = compensated
    return summary


def test_run_prints_the_j_metrics_and_what_j1_to_j3_mean_under_compensation() -> None:
    """issue 20: `run` did not print J1-J3 (README says it prints the J-metrics), and nothing
    said that under compensation the command leads the motion by design."""
    text = run_report.format_summary(_judged_summary(compensated=True))
    assert "tracking pitch: J1 delay 16.700 ms, J2 0.2500, J3 0.4000" in text, text
    assert "vs free flight over the test's 0.500 s (errors as % of the free-flight peak)" in text
    assert "moment_x_nm  RMS error 0.001 (0.40 %), peak error 0.004 (1.60 %)" in text, text
    assert "the test's quality is the error against free flight" in text, text
    bare = run_report.format_summary(_judged_summary(compensated=False))
    assert "tracking heave: J1" in bare and "test's quality" not in bare, bare
    assert "summary.json and plots inside it" in bare, bare


def test_an_unknown_final_state_is_said_not_left_empty() -> None:
    """issue 20: a run whose launcher never heard the supervisor printed 'ended  (node ...)'."""
    summary = _judged_summary(compensated=False)
    summary.update(final_state="", reason="node recorder exited with code 3 during the run")
    first = run_report.format_summary(summary).splitlines()[0]
    assert "ended  (" not in first and "never heard from the supervisor" in first, first


def test_setpoints_missing_counts_cycles_without_their_setpoint_never_negative() -> None:
    """More setpoints than states (a lockstep re-send repeats a stamp; setpoints after the
    last recorded state) once printed "-299 recorded cycles without their setpoint"; the count
    is of recorded cycles whose stamp has no setpoint: here ticks 0-4 of 100."""
    stamps = [k * MS for k in range(100)]
    setpoints = (
        [k * MS for k in range(5, 100)] + [50 * MS] * 300 + [k * MS for k in range(100, 400)]
    )
    run = {topics.PLATFORM_MEASURED: _entry(stamps), topics.PLATFORM_SETPOINT: _entry(setpoints)}
    summary, _ = run_report.summarize(run, PERIOD_S, "lockstep", None)
    assert summary["setpoints_missing"] == 5
