"""Offline replay of a recorded run: re-run the kernels on the recorded inputs, compare outputs.

A hybrid run records, per loop period k (stamp ``t_k``), the balance wrench ``w_k``, the measured
platform motion ``m_k`` (positions, velocities, accelerations), the model's target ``r_k`` and the
platform setpoint ``s_k`` (both ``(3, 2)``: rows position, velocity, acceleration; columns heave
in m, pitch in rad). The nodes are deterministic functions of these, so, on the same
:class:`~sim_core.run_config.RunConfig`:

- *model*: a fresh model stage (:meth:`~sim_core.hybrid.builder.LoopBuilder.model`, the
  node's) stepped with
  ``(t_k, (w_k, a_k))``, ``a_k`` the measured acceleration row of ``m_k`` and ``t_k`` counted
  from the first wrench, reproduces ``r_k`` (what :mod:`ros_nodes.nodes.aeroelastic_model` does
  on each wrench);
  with the config's model-side prediction, that stage replaces the kernel and takes all of
  ``m_k``, as in the node;
- *setpoints*: a fresh setpoint stage (:meth:`~sim_core.hybrid.builder.LoopBuilder.setpoints`:
  the envelope guard, then the config's command stage watching ``m_k``) stepped with ``r_k``,
  given the supervisor's mode commands (``track``, ``brake``, ``return_to_neutral``) before the
  targets they preceded, reproduces ``s_k`` (what :mod:`ros_nodes.nodes.setpoint_publisher` does);
- *profile* (feedforward): the motion profile sampled as the profile player samples it, at ``t_k``
  counted from the first measured state and played ahead by the config's lead
  (:meth:`~sim_core.hybrid.builder.LoopBuilder.profile_lead_s`, per axis), reproduces ``r_k``.

Differences are reported per signal (``target_heave_m``, ``setpoint_pitch_rate_rad_s``, ...): the
largest absolute difference ``max_k |x_k - x_rec,k|`` in the signal's unit and the same divided by
the recorded signal's peak ``max_k |x_rec,k|`` (relative). Everything here is pure: arrays in,
arrays and numbers out; reading bags is :mod:`msgs_py.bag.arrays`' business.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_core.errors import DataError
from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.setpoints import COMMANDS, SetpointConfig
from sim_core.loop.tick import KernelStatus
from sim_core.model.assembly import ACCELERATIONS, MOTION, RATES, Parts
from sim_core.run.guard import GuardStatus
from sim_core.run_config import RunConfig
from sim_core.studies.profile import Profile

FloatArray = NDArray[np.float64]
MOTION_SIGNALS: Final = (MOTION, RATES, ACCELERATIONS)
"""Signal names of a ``(3, 2)`` motion array: ``MOTION_SIGNALS[row][column]``."""


@dataclass(frozen=True)
class SignalDifference:
    """Largest difference between a replayed and a recorded signal."""

    name: str
    max_abs: float
    """``max_k |replayed_k - recorded_k|``, in the signal's unit."""
    peak: float
    """``max_k |recorded_k|``."""
    max_rel: float
    """``max_abs / peak``; 0 if both are 0, infinite if only the peak is."""
    index: int
    """Sample of the largest absolute difference."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "max_abs": self.max_abs,
            "peak": self.peak,
            "max_rel": self.max_rel,
            "index": self.index,
        }


def signal_difference(name: str, replayed: ArrayLike, recorded: ArrayLike) -> SignalDifference:
    """:class:`SignalDifference` of two equally long 1-D signals (NaN counts as infinite)."""
    a = np.asarray(replayed, dtype=np.float64)
    b = np.asarray(recorded, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise DataError(
            f"{name}: replayed and recorded signals must be 1-D of one length, got shapes "
            f"{a.shape} and {b.shape}"
        )
    if a.size == 0:
        return SignalDifference(name, 0.0, 0.0, 0.0, -1)
    diff = np.abs(a - b)
    diff[~np.isfinite(diff)] = np.inf
    index = int(np.argmax(diff))
    max_abs = float(diff[index])
    peak = float(np.max(np.abs(b)))
    if max_abs == 0.0:
        rel = 0.0
    else:
        rel = max_abs / peak if peak > 0.0 else math.inf
    return SignalDifference(name, max_abs, peak, rel, index)


def motion_differences(
    prefix: str, replayed: ArrayLike, recorded: ArrayLike
) -> dict[str, SignalDifference]:
    """Per-signal differences of two ``(n, 3, 2)`` motion arrays, named ``{prefix}_{signal}``."""
    a = _motion_array(replayed, f"{prefix} (replayed)")
    b = _motion_array(recorded, f"{prefix} (recorded)")
    if a.shape != b.shape:
        raise DataError(f"{prefix}: {a.shape[0]} replayed samples but {b.shape[0]} recorded")
    found = {}
    for row, names in enumerate(MOTION_SIGNALS):
        for column, signal in enumerate(names):
            name = f"{prefix}_{signal}"
            found[name] = signal_difference(name, a[:, row, column], b[:, row, column])
    return found


def worst_difference(prefix: str, replayed: ArrayLike, recorded: ArrayLike) -> SignalDifference:
    """The largest of :func:`motion_differences`: by relative, then absolute difference."""
    differences = motion_differences(prefix, replayed, recorded).values()
    return max(differences, key=lambda d: (d.max_rel, d.max_abs))


def motions_at(found: Mapping[int, ArrayLike], stamps_ns: ArrayLike) -> FloatArray:
    """``(n, 3, 2)``: the motion ``found`` holds for each stamp, NaN where it holds none."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    motions = np.full((stamps.size, 3, 2), np.nan)
    for k, stamp in enumerate(stamps):
        motion = found.get(int(stamp))
        if motion is not None:
            motions[k] = motion
    return motions


def _motion_array(values: ArrayLike, what: str) -> FloatArray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 3 or array.shape[1:] != (3, 2):
        raise DataError(
            f"{what}: expected (n, 3, 2) [position, velocity, acceleration] x [heave, pitch], "
            f"got shape {array.shape}"
        )
    return array


# --- the three replays ---------------------------------------------------------------------


def replay_model(
    config: RunConfig,
    times_s: ArrayLike,
    wrench: ArrayLike,
    measured: ArrayLike,
    *,
    artifact_path: str | Path | None = None,
    parts: Parts | None = None,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Targets ``(n, 3, 2)`` and kernel statuses ``(n,)`` of a fresh model on recorded inputs.

    ``times_s`` (n,) run time of each step in s (from the first wrench), ``wrench`` (n, 6)
    ``[Fx, Fy, Fz, Mx, My, Mz]`` in N and N m, ``measured`` (n, 3, 2) the measured platform
    motion of the same stamps (the bare model takes its accelerations, the model-side
    prediction all of it).
    """
    times = np.asarray(times_s, dtype=np.float64)
    loads = np.asarray(wrench, dtype=np.float64)
    motions = _motion_array(measured, "measured")
    n = times.shape[0]
    if times.ndim != 1 or loads.shape != (n, 6) or motions.shape[0] != n:
        raise DataError(
            f"model replay: expected times (n,), wrench (n, 6), measured (n, 3, 2); got "
            f"{times.shape}, {loads.shape}, {motions.shape}"
        )
    stage = LoopBuilder(config, parts).model(None if artifact_path is None else str(artifact_path))
    targets = np.empty((n, 3, 2))
    statuses = np.empty(n, dtype=np.int64)
    for k in range(n):
        target, status = stage.step(float(times[k]), (loads[k], motions[k]))
        targets[k] = target
        statuses[k] = status
    return targets, statuses


def replay_setpoints(
    config: RunConfig,
    targets: ArrayLike,
    *,
    commands: Sequence[tuple[int, str]] = (),
    setpoint_config: SetpointConfig | None = None,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Setpoints ``(n, 3, 2)`` and guard statuses ``(n,)`` (:class:`GuardStatus`) of a fresh
    setpoint stage on recorded targets: the envelope guard, then the config's command stage.

    ``commands``: ``(k, command)`` pairs, the mode command given before the update with target
    ``k`` (``track``, ``brake`` or ``return_to_neutral``), in the order received.
    ``setpoint_config`` defaults to the defaults (as the node's); the envelope is the platform's,
    the guard the config's and the period the loop's, from ``config``.
    """
    goals = _motion_array(targets, "targets")
    build = LoopBuilder(config)
    dt = build.period_s
    stage = build.setpoints(setpoint_config)
    pending = sorted(((int(k), i, c) for i, (k, c) in enumerate(commands)))
    for _, _, command in pending:
        if command not in COMMANDS:
            raise DataError(f"setpoint command {command!r}: expected one of {COMMANDS}")
    n = goals.shape[0]
    setpoints = np.empty((n, 3, 2))
    statuses = np.empty(n, dtype=np.int64)
    next_command = 0
    for k in range(n):
        while next_command < len(pending) and pending[next_command][0] <= k:
            stage.command(pending[next_command][2])
            next_command += 1
        setpoints[k], status = stage.step(k * dt, (goals[k], ""))
        statuses[k] = status
    return setpoints, statuses


def replay_profile(
    profile: Profile, times_s: ArrayLike, lead_s: tuple[float, float] = (0.0, 0.0)
) -> FloatArray:
    """Targets ``(n, 3, 2)`` the profile player publishes at run times ``times_s`` (from the first
    measured state): each axis of the profile sampled at ``start_s + t`` plus its lead
    (``lead_s``, heave and pitch: how far ahead the config's compensation plays it,
    :meth:`~sim_core.hybrid.builder.LoopBuilder.profile_lead_s`); after its end the last played
    position at rest (the player's behaviour without ``loop``)."""
    times = np.asarray(times_s, dtype=np.float64)
    targets = np.empty((times.shape[0], 3, 2))
    motion = np.zeros((3, 2))
    hold = np.zeros((3, 2))
    playing = True
    for k, t_s in enumerate(times):
        target = hold
        if playing and t_s > profile.duration_s:
            playing = False
            hold[0] = motion[0]
        if playing:
            profile.sample_ahead(profile.start_s + float(t_s), lead_s, motion)
            target = motion
        targets[k] = target
    return targets


# --- a whole run ---------------------------------------------------------------------------


@dataclass
class ReplayReport:
    """What a replay found: per-signal differences and the replayed kernels' status counts."""

    n_steps: int
    differences: dict[str, SignalDifference] = field(default_factory=dict)
    model_status_counts: dict[str, int] = field(default_factory=dict)
    setpoint_status_counts: dict[str, int] = field(default_factory=dict)
    replayed: dict[str, FloatArray] = field(default_factory=dict)
    """``targets`` / ``setpoints`` / ``profile_targets``: the replayed ``(n, 3, 2)`` arrays."""

    def worst(self) -> SignalDifference | None:
        """The signal with the largest relative difference (None if nothing was compared)."""
        if not self.differences:
            return None
        return max(self.differences.values(), key=lambda d: (d.max_rel, d.max_abs))

    @property
    def max_abs(self) -> float:
        return max((d.max_abs for d in self.differences.values()), default=0.0)

    @property
    def max_rel(self) -> float:
        return max((d.max_rel for d in self.differences.values()), default=0.0)

    def to_dict(self) -> dict[str, Any]:
        worst = self.worst()
        return {
            "n_steps": self.n_steps,
            "max_abs_difference": self.max_abs,
            "max_rel_difference": self.max_rel,
            "worst_signal": worst.name if worst else None,
            "signals": {name: d.to_dict() for name, d in self.differences.items()},
            "model_status_counts": self.model_status_counts,
            "setpoint_status_counts": self.setpoint_status_counts,
        }


def _counts(statuses: NDArray[np.int64], kind: type[KernelStatus] | type[GuardStatus]) -> dict:
    return {s.name: int(np.count_nonzero(statuses == s)) for s in kind}


def replay_run(
    config: RunConfig,
    *,
    times_s: ArrayLike,
    targets: ArrayLike,
    setpoints: ArrayLike,
    measured: ArrayLike | None = None,
    wrench: ArrayLike | None = None,
    commands: Sequence[tuple[int, str]] = (),
    profile: Profile | None = None,
    profile_times_s: ArrayLike | None = None,
    artifact_path: str | Path | None = None,
) -> ReplayReport:
    """Replay one recorded run (n aligned steps) and compare with what was recorded.

    With ``wrench`` (feedback; needs ``measured``, the measured motion of each step) the model is
    replayed against ``targets``; the setpoints are always replayed from the *recorded* targets
    against ``setpoints``; with ``profile`` (feedforward) the profile player is replayed against
    ``targets`` at ``profile_times_s`` (default ``times_s``), ahead by the config's lead.
    """
    goals = _motion_array(targets, "recorded targets")
    report = ReplayReport(n_steps=int(goals.shape[0]))
    if wrench is not None:
        if measured is None:
            raise DataError("model replay needs the measured motion beside the wrench")
        replayed, statuses = replay_model(
            config, times_s, wrench, measured, artifact_path=artifact_path
        )
        report.differences.update(motion_differences("target", replayed, goals))
        report.model_status_counts = _counts(statuses, KernelStatus)
        report.replayed["targets"] = replayed
    if profile is not None:
        times = times_s if profile_times_s is None else profile_times_s
        played = replay_profile(profile, times, LoopBuilder(config).profile_lead_s())
        report.differences.update(motion_differences("profile_target", played, goals))
        report.replayed["profile_targets"] = played
    commanded, set_statuses = replay_setpoints(config, goals, commands=commands)
    report.differences.update(motion_differences("setpoint", commanded, setpoints))
    report.setpoint_status_counts = _counts(set_statuses, GuardStatus)
    report.replayed["setpoints"] = commanded
    return report


def differences_table(differences: Mapping[str, SignalDifference]) -> list[str]:
    """Human-readable lines, one per signal: largest absolute and relative difference."""
    width = max((len(name) for name in differences), default=0)
    return [
        f"{name:<{width}}  max |diff| {d.max_abs:.3e}  relative {d.max_rel:.3e}  "
        f"(peak {d.peak:.4g}; largest difference at sample {d.index})"
        for name, d in differences.items()
    ]
