"""Offline runs of the model family: free flight, clamped wing, and the whole hybrid loop.

All three use the discrete models at the loop period and the same per-tick kernels as the ROS
nodes (:mod:`sim_core.loop.tick`); the hybrid run steps the very objects the nodes step, stages
and run policy alike (:mod:`sim_core.studies.hybrid_loop`), in the tick order of
:mod:`sim_core.loop.tick`. Results are plain arrays plus a JSON-ready summary; writing files is
the caller's business.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim_core.aero.gusts import TURBULENCE_KINDS, GustField
from sim_core.aero.stall import ALPHA_PREFIX
from sim_core.errors import ConfigError
from sim_core.model.assembly import (
    ACCELERATIONS,
    MOTION,
    RATES,
    TIP,
    WRENCH,
    Parts,
    build_parts,
    check_step,
    clamped_wing,
    free_flight,
)
from sim_core.model.stall_stepper import cut_stepper, run_stepper
from sim_core.model.statespace import StateSpace, discretize, simulate_lifted
from sim_core.model.washout import wash_out
from sim_core.run.fidelity import judged
from sim_core.run.policy import RunPolicy
from sim_core.run.states import RunState
from sim_core.run_config import RunConfig
from sim_core.studies import metrics
from sim_core.studies.hybrid_loop import HybridLoop

FloatArray = NDArray[np.float64]
Progress = Callable[[int, int], None]

PLATFORM_HEAVE = "platform_heave_m"
"""Free-flight column: the washed-out heave (``model.heave_washout_s`` > 0)."""


@dataclass
class RunResult:
    """Time histories (``columns``: name -> array, SI units in the names) and a summary."""

    kind: str
    times_s: FloatArray
    columns: dict[str, FloatArray]
    summary: dict[str, Any] = field(default_factory=dict)


def check_run_times(config: RunConfig, parts: Parts) -> None:
    """``ConfigError`` unless the step fits the modes and the gust fits the run's duration."""
    check_step(parts, config.loop.period_s)
    gust = config.gust
    if gust.kind == "one_minus_cosine":
        end = gust.start_s + 2 * gust.gradient_m / config.flight.speed_m_s
        if end > config.loop.duration_s:
            raise ConfigError(
                f"gust: the 1-cosine gust ends at {end:.3f} s (start_s + 2 H / V), after the run's "
                f"loop.duration_s = {config.loop.duration_s:g} s; expected a longer run or a "
                "shorter gust"
            )
    elif gust.start_s >= config.loop.duration_s:
        raise ConfigError(
            f"gust.start_s = {gust.start_s!r}: expected a start before the end of the run "
            f"(loop.duration_s = {config.loop.duration_s:g} s)"
        )
    if gust.kind in TURBULENCE_KINDS and gust.sample_period_s > config.loop.period_s * 1.0001:
        raise ConfigError(
            f"gust.sample_period_s = {gust.sample_period_s!r}: expected at most the loop period "
            f"{config.loop.period_s:g} s"
        )


def _times(config: RunConfig) -> FloatArray:
    return np.arange(config.n_steps, dtype=np.float64) * config.loop.period_s


def _gusts(config: RunConfig, parts: Parts, times: FloatArray) -> tuple[FloatArray, FloatArray]:
    field_ = GustField(config.gust, config.flight.speed_m_s)
    return field_.sample(times), field_.sample(times, parts.tail.gust_offset_m)


def _envelope(signal: FloatArray, dt: float) -> dict[str, float]:
    env = metrics.envelope(signal, dt)
    return {
        "max_abs": env.peak,
        "max_abs_rate": env.peak_rate,
        "max_abs_acceleration": env.peak_second_derivative,
        "max_abs_jerk": env.peak_jerk,
    }


def _run_open_loop(
    model: StateSpace, config: RunConfig, gusts: dict[str, FloatArray]
) -> dict[str, FloatArray]:
    """``model`` (continuous, inputs the gusts in order) discretized with a first-order hold at
    the loop period and run on ``gusts``; the gust columns followed by the model's outputs."""
    discrete = discretize(model, config.loop.period_s, method="foh")
    out = simulate_lifted(discrete, np.column_stack(list(gusts.values())))
    columns = dict(gusts)
    columns.update({name: out[:, i] for i, name in enumerate(discrete.output_names)})
    return columns


def simulate_freeflight(config: RunConfig, parts: Parts | None = None) -> RunResult:
    """The free-flying aircraft in the gust: the reference of every hybrid run."""
    parts = parts or build_parts(config)
    check_run_times(config, parts)
    times = _times(config)
    w_wing, w_tail = _gusts(config, parts, times)
    gusts = {"gust_wing_m_s": w_wing, "gust_tail_m_s": w_tail}
    stall: dict[str, float] = {}
    if parts.stall is None:
        columns = _run_open_loop(free_flight(parts), config, gusts)
    else:
        columns, stall = _run_stalled(parts, config, gusts)
    dt = config.loop.period_s
    tau = config.model.heave_washout_s
    if tau > 0:  # what the platform is asked to do: the washed-out heave
        columns[PLATFORM_HEAVE] = wash_out(columns["heave_m"], tau, dt)
    summary = {
        "peak_heave_m": float(np.max(np.abs(columns["heave_m"]))),
        "peak_pitch_rad": float(np.max(np.abs(columns["pitch_rad"]))),
        "peak_root_bending_moment_nm": float(np.max(np.abs(columns["moment_x_nm"]))),
        "peak_tip_deflection_m": float(np.max(np.abs(columns["tip_uz_m"]))),
        "platform_envelope": {
            "heave_m": _envelope(platform_heave(columns), dt),
            "pitch_rad": _envelope(columns["pitch_rad"], dt),
        },
        **stall,
    }
    return RunResult("freeflight", times, columns, summary)


def _run_stalled(
    parts: Parts, config: RunConfig, gusts: dict[str, FloatArray]
) -> tuple[dict[str, FloatArray], dict[str, float]]:
    """The free flight of a wing with stall (:mod:`sim_core.aero.stall`), stepped with it closed:
    the columns of :func:`_run_open_loop` and the summary's stall figures (the largest angle of
    attack any strip reached, trim included, and how long any strip was beyond its stall)."""
    assert parts.stall is not None
    stepper = cut_stepper(parts, free_flight, config.loop.period_s)
    names = stepper.model.output_names
    alphas = [i for i, name in enumerate(names) if name.startswith(ALPHA_PREFIX)]
    out = run_stepper(stepper, np.column_stack(list(gusts.values())))
    columns = dict(gusts)
    columns.update({name: out[:, i] for i, name in enumerate(names) if i not in alphas})
    total = parts.stall.trim_angle_rad + out[:, alphas]
    beyond = np.any(np.abs(total) > parts.stall.angle_rad, axis=1)
    return columns, {
        "peak_angle_of_attack_deg": float(np.degrees(np.max(np.abs(total)))),
        "stall_angle_deg": float(np.degrees(parts.stall.angle_rad)),
        "stalled_s": float(np.count_nonzero(beyond) * config.loop.period_s),
    }


def platform_heave(freeflight: Mapping[str, FloatArray]) -> FloatArray:
    """The platform heave a free-flight run asks for: its heave, washed out if configured."""
    return freeflight.get(PLATFORM_HEAVE, freeflight["heave_m"])


def freeflight_reference(config: RunConfig) -> RunResult:
    """The offline free-flight run every hybrid run (offline or on ROS) is judged against: the
    free flight of the specimen, the wing in the tunnel (:mod:`sim_core.config.specimen`)."""
    from sim_core.hybrid.specimen import specimen_parts

    return simulate_freeflight(config, specimen_parts(config))


def simulate_clamped(config: RunConfig, parts: Parts | None = None) -> RunResult:
    """The clamped wing in the gust (the classical tunnel test), compared with free flight."""
    parts = parts or build_parts(config)
    check_run_times(config, parts)
    times = _times(config)
    w_wing, _ = _gusts(config, parts, times)
    columns = _run_open_loop(clamped_wing(parts), config, {"gust_wing_m_s": w_wing})
    reference = simulate_freeflight(config, parts)
    peak = float(np.max(np.abs(columns["moment_x_nm"])))
    peak_ff = reference.summary["peak_root_bending_moment_nm"]
    summary = {
        "peak_root_bending_moment_nm": peak,
        "peak_tip_deflection_m": float(np.max(np.abs(columns["tip_uz_m"]))),
        "freeflight_peak_root_bending_moment_nm": peak_ff,
        "root_bending_moment_overestimate": metrics.peak_overestimate(
            columns["moment_x_nm"], reference.columns["moment_x_nm"]
        ),
    }
    return RunResult("clamped", times, columns, summary)


SETPOINT_COLUMNS = (
    "setpoint_heave_m",
    "setpoint_pitch_rad",
    "setpoint_heave_rate_m_s",
    "setpoint_pitch_rate_rad_s",
    "setpoint_heave_acc_m_s2",
    "setpoint_pitch_acc_rad_s2",
)
"""The recorded setpoint, rows of a :data:`~sim_core.loop.tick.Motion` flattened (pos, vel, acc)."""


def simulate_hybrid(
    config: RunConfig,
    parts: Parts | None = None,
    *,
    progress: Progress | None = None,
    reference: RunResult | None = None,
    policy: RunPolicy | None = None,
    tunnel_parts: Parts | None = None,
) -> RunResult:
    """The whole loop offline: wing, balance, numerical substructure, ruckig, compensation,
    platform, and the rules of a run (:class:`~sim_core.studies.hybrid_loop.HybridLoop`): a fault
    brakes, a stop stops, the supervisor's states are in the summary, as in a lockstep ROS run of
    the config. ``tunnel_parts``: the simulated tunnel's wing when it differs from the model's
    (the reference is then that wing's free flight)."""
    parts = parts or build_parts(config)
    check_run_times(config, parts)
    times = _times(config)
    loop = HybridLoop(config, parts, policy, tunnel_parts=tunnel_parts)
    n = times.size
    names = (*MOTION, *RATES, *ACCELERATIONS, *WRENCH, *TIP, "target_heave_m", "target_pitch_rad")
    rec = {name: np.zeros(n) for name in (*names, *SETPOINT_COLUMNS)}
    step_report = max(1, n // 20)
    for k in range(n):
        t = float(times[k])
        measured = loop.measured
        rec["heave_m"][k], rec["pitch_rad"][k] = measured[0]
        rec["heave_rate_m_s"][k], rec["pitch_rate_rad_s"][k] = measured[1]
        rec["heave_acc_m_s2"][k], rec["pitch_acc_rad_s2"][k] = measured[2]
        setpoint = loop.tick(t)
        for i, name in enumerate(WRENCH):
            rec[name][k] = loop.load_wrench[i]  # the physics; injected NaNs are not recorded
        rec["tip_uz_m"][k], rec["tip_twist_rad"][k] = loop.load.tip
        rec["target_heave_m"][k], rec["target_pitch_rad"][k] = loop.target[0]
        for i, name in enumerate(SETPOINT_COLUMNS):
            rec[name][k] = setpoint.flat[i]
        if progress is not None and (k % step_report == 0 or k == n - 1):
            progress(k + 1, n)
    # The reference is the free flight of the wing in the tunnel, not of its model.
    reference = reference or simulate_freeflight(config, loop.builder.specimen_parts)
    summary = hybrid_summary(times, rec, reference, dt=config.loop.period_s)
    summary.update(_run_summary(loop))
    summary["compensation"] = compensation_summary(config, loop)
    if loop.model.fidelity is not None:
        summary["fidelity"] = judged(loop.model.fidelity.summary(), summary["final_state"])
    return RunResult("hybrid", times, rec, summary)


def _run_summary(loop: HybridLoop) -> dict[str, Any]:
    """What the run policy did: statuses, the supervisor's states, the stop."""
    platform = sum(loop.platform.counts.values())
    statuses = dict(loop.statuses, setpoints=loop.non_ok_setpoints(), platform=platform)
    supervisor = loop.supervisor
    return {
        "non_ok_steps": statuses,
        # the run's fault: a kernel's first, else the supervisor's (out of sync, the guard...)
        "fault": loop.first_fault
        or (supervisor.reason if supervisor.state == RunState.FAULT else None),
        "states": [str(state) for state, _ in supervisor.history],
        "final_state": str(supervisor.state),
        "reason": supervisor.reason,
        "guard_fault": loop.guard.fault,
        "last_stop_s": loop.guard.last_stop_s,
        "holding": loop.platform.hold.holding,
    }


def compensation_summary(config: RunConfig, loop: HybridLoop) -> dict[str, Any]:
    """What compensated the run: scheme, assumed platform, the synchronisation watchdog."""
    comp = config.compensation
    assumed = loop.builder.assumed
    axes = assumed.axes()
    summary: dict[str, Any] = {
        "enabled": comp.enabled,
        "delay": comp.delay if comp.enabled else "none",
        "servo_inverse": comp.enabled and comp.servo_inverse,
        "assumed_delay_s": [a.delay_s for a in axes],
        "assumed_natural_frequency_hz": [a.natural_frequency_hz for a in axes],
        "assumed_source": assumed.source,
    }
    monitor = loop.model.watchdog
    summary["sync_monitor"] = {
        "tracking_indicator": [float(v) for v in monitor.tracking_indicator],
        "last_window_rms_error": [float(v) for v in monitor.rms_error],
        "out_of_sync_from_s": monitor.out_of_sync_at_s,
        "energy_growth_from_s": monitor.energy_growth_at_s,
        "energy_lag": [float(v) for v in monitor.energy_lag],
        "reason": monitor.reason() or None,
    }
    return summary


def hybrid_summary(
    times: FloatArray, rec: dict[str, FloatArray], reference: RunResult, dt: float
) -> dict[str, Any]:
    """J1-J3 (commanded vs measured platform motion) and J4-J9 analogues (hybrid vs free flight)."""
    summary: dict[str, Any] = {}
    for axis, unit in (("heave", "m"), ("pitch", "rad")):
        # The setpoint of tick k is the state wanted at t_(k+1): compare it with that sample.
        command = rec[f"setpoint_{axis}_{unit}"][:-1]
        measured = rec[f"{axis}_{unit}"][1:]
        if np.ptp(command) > 0:
            indices = metrics.tracking_indices(command, measured, dt)
            summary[f"tracking_{axis}"] = {
                "J1_delay_s": indices.delay_s,
                "J2_normalized_rms_error": indices.normalized_rms_error,
                "J3_normalized_peak_error": indices.normalized_peak_error,
            }
    for name in ("heave_m", "pitch_rad", "moment_x_nm"):
        hybrid = rec[name]
        ref = platform_heave(reference.columns) if name == "heave_m" else reference.columns[name]
        summary[f"vs_freeflight_{name}"] = dataclasses.asdict(metrics.compare(hybrid, ref))
    summary["peak_root_bending_moment_nm"] = float(np.max(np.abs(rec["moment_x_nm"])))
    summary["freeflight_peak_root_bending_moment_nm"] = reference.summary[
        "peak_root_bending_moment_nm"
    ]
    return summary
