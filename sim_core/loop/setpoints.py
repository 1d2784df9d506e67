"""Online jerk-limited setpoints for the heave-pitch platform, with a guaranteed envelope.

Once per loop period :meth:`SetpointGenerator.step` (a :class:`~sim_core.loop.tick.Stage`) takes
the latest target (a :data:`~sim_core.loop.tick.Motion`: position, velocity, acceleration per axis,
from the aeroelastic model or a profile) and returns the next platform setpoint (a ``Motion``) and
a :class:`SetpointStatus`. Each axis (``heave`` m, ``pitch`` rad, see
:data:`sim_core.loop.tick.AXES`) runs its own time-optimal ruckig trajectory (community edition,
position interface, one DoF each, which is ruckig's ``Synchronization.No`` on two DoFs: an error on
one axis cannot disturb the other).

The envelope (stroke, velocity, acceleration, jerk of
:class:`~sim_core.loop.platform_config.AxisLimits`) is
guaranteed by this module, not by ruckig, whatever the target:

1. *targets are sanitised*: a NaN or infinite component brakes both axes
   (``NONFINITE_INPUT``); finite targets are clipped to the velocity and acceleration limits, the
   target acceleration is reduced so that ``|v_t + a_t |a_t| / (2 J)| <= V`` (the target state must
   not need to exceed V later); a target state whose jerk-limited stop would leave the stroke is
   replaced by rest at the nearest stroke end (``CLAMPED``);
2. *every candidate next state is checked* before it is published: finite, ``|v| <= V``,
   ``|a| <= A``, ``|a_new - a| <= J dt`` and, because ruckig community does not enforce position
   limits, the jerk-limited stop from the candidate stays inside the stroke;
3. *fallbacks*: if ruckig raises (e.g. ``ErrorExecutionTimeCalculation`` -110 on tiny steps, which
   the Python binding raises as ``RuckigError``) the calculation is retried once with limits
   reduced by ``retry_limit_scale``; if that fails the previously accepted trajectory is continued;
   if that is not admissible either, the axis makes a jerk-limited stop
   (``RUCKIG_ERROR_RECOVERED``). A candidate refused by the stroke check is replaced by the
   jerk-limited stop from the current state (``STROKE_BRAKING``).

The invariant that makes the stop always safe: the accepted state's jerk-limited stop lies inside
the stroke (true at rest inside the stroke, checked for each accepted candidate, and inherited
along the stop itself, whose remainder is the stop from any later state on it).

The stop is computed in closed form (:mod:`sim_core.loop.stop`: time-optimal velocity control to
``v = a = 0``, jerk +-J, acceleration plateau at +-A when needed) and sampled exactly at the loop
period, so its finite-difference jerk is the mean jerk over a period.

Limits: ruckig and the stop use the limits scaled by ``1 - limit_margin`` (default 1e-6), so the
published setpoints satisfy the configured limits with margin despite round-off; published
positions, velocities and accelerations are never beyond the configured limits, and the
finite-difference jerk ``(a_k+1 - a_k) / dt`` is within ``J (1 + 1e-9)`` (:data:`ENVELOPE_RTOL`,
the tolerance the tests use).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from sim_core.config.schema import Validated, param
from sim_core.errors import ConfigError
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.stop import stop_duration, stop_range, stop_segments, stop_state_at
from sim_core.loop.tick import Motion, motion

ENVELOPE_RTOL = 1e-9
"""Relative tolerance of the envelope guarantee on the finite-difference jerk."""

Vector2 = Sequence[float] | NDArray[np.float64]
_ZERO2 = (0.0, 0.0)


@dataclass(frozen=True)
class SetpointConfig(Validated):
    """Setpoint generator: the guard's margins and the neutral move (the envelope is the
    platform's and the loop period the loop's, both given to :class:`SetpointGenerator`)."""

    limit_margin: float = param(
        1e-6, description="relative margin between configured and planned limits", ge=0, lt=0.1
    )
    retry_limit_scale: float = param(
        0.999, description="limit scale of the one retry after a ruckig error", gt=0.5, lt=1
    )
    neutral_limit_scale: float = param(
        0.1,
        description="fraction of the velocity, acceleration and jerk limits for the move to "
        "neutral after the stop (the stop itself uses the full limits): the wing is spared the "
        "full envelope's inertial load after every run",
        gt=0,
        le=1,
    )


class SetpointStatus(enum.IntEnum):
    """Outcome of one update; for two axes the larger (worse) value is reported."""

    OK = 0
    CLAMPED = 1
    """The target was changed to fit the envelope."""
    STROKE_BRAKING = 2
    """The stroke guard replaced the ruckig step by a jerk-limited stop."""
    RUCKIG_ERROR_RECOVERED = 3
    """Ruckig failed; a retry, the previous trajectory or a stop was published instead."""
    NONFINITE_INPUT = 4
    """The target had a NaN or infinite component: both axes make a jerk-limited stop."""
    BRAKING = 5
    """:meth:`SetpointGenerator.brake` mode: jerk-limited stop, then hold."""
    RETURNING_TO_NEUTRAL = 6
    """:meth:`SetpointGenerator.return_to_neutral` mode: stop, then a gentler jerk-limited move to
    0 (``neutral_limit_scale`` of the limits)."""


class SetpointCommand(enum.StrEnum):
    """The supervisor's commands to the setpoint publisher, and so the generator's mode (the last
    command applied, :attr:`SetpointGenerator.mode`): one vocabulary for both. A member equals its
    text, the ``std_msgs/String`` the supervisor publishes."""

    TRACK = "track"
    """Follow the targets (:meth:`SetpointGenerator.resume`)."""
    BRAKE = "brake"
    """Jerk-limited stop, then hold (:meth:`SetpointGenerator.brake`)."""
    RETURN_TO_NEUTRAL = "return_to_neutral"
    """Stop, then a gentle move to 0 (:meth:`SetpointGenerator.return_to_neutral`)."""


COMMANDS: tuple[str, ...] = tuple(SetpointCommand)
"""The command texts, for messages and parameter choices."""


# ---------------------------------------------------------------------------------------------
# One axis


class _Axis:
    """Guarded setpoint generation for one axis; scalar state ``(p, v, a)``."""

    def __init__(self, limits: AxisLimits, config: SetpointConfig, period_s: float) -> None:
        self.lim = limits
        self.period_s = period_s
        scale = 1.0 - config.limit_margin
        self.v_plan = limits.max_velocity * scale
        self.a_plan = limits.max_acceleration * scale
        self.j_plan = limits.max_jerk * scale
        # targets keep a further margin so that ruckig's target check never trips on round-off
        self.v_target = self.v_plan * (1.0 - 1e-9)
        self.a_target = self.a_plan * (1.0 - 1e-9)
        self.edge_margin = 1e-9 * (limits.stroke_max - limits.stroke_min)
        self.retry_scale = config.retry_limit_scale
        self.neutral_scale = config.neutral_limit_scale
        self.otg = Ruckig(1, self.period_s)
        self.inp = InputParameter(1)
        # A target is the state wanted one period ahead: reach it at t + dt, not earlier (an
        # earlier arrival would extrapolate past it), unless the limits need longer.
        self.inp.minimum_duration = self.period_s
        self._set_plan_limits(1.0)
        self.scratch = Trajectory(1)
        self.committed = Trajectory(1)
        self.committed_valid = False
        self.committed_time = 0.0
        self.p = self.v = self.a = 0.0
        self.neutral_stopped = False

    def _set_plan_limits(self, scale: float) -> None:
        self.inp.max_velocity = [self.v_plan * scale]
        self.inp.max_acceleration = [self.a_plan * scale]
        self.inp.max_jerk = [self.j_plan * scale]

    def reset(self, position: float) -> None:
        lim = self.lim
        self.p = min(max(position, lim.stroke_min), lim.stroke_max)
        self.v = self.a = 0.0
        self.committed_valid = False
        self.neutral_stopped = False

    @property
    def at_rest(self) -> bool:
        return self.v == 0.0 and self.a == 0.0

    # -- checks -----------------------------------------------------------------------------

    def admissible(self, p: float, v: float, a: float) -> bool:
        """Whether ``(p, v, a)`` may follow the current state (the envelope and stroke checks)."""
        lim = self.lim
        if not (math.isfinite(p) and math.isfinite(v) and math.isfinite(a)):
            return False
        if abs(v) > lim.max_velocity or abs(a) > lim.max_acceleration:
            return False
        if abs(a - self.a) > lim.max_jerk * self.period_s:
            return False
        if abs(v) + a * a / (2.0 * self.j_plan) > lim.max_velocity:
            return False  # the stop (or any motion) from here would exceed V
        lo, hi = stop_range(p, v, a, stop_segments(v, a, self.a_plan, self.j_plan))
        return lo >= lim.stroke_min and hi <= lim.stroke_max

    def sanitize(
        self, p_t: float, v_t: float, a_t: float, scale: float = 1.0
    ) -> tuple[float, float, float, bool]:
        """Clamp a finite target into the reachable envelope; returns it and whether it changed.

        ``scale`` shrinks the planning limits (the retry after a ruckig error).
        """
        lim = self.lim
        v_max = self.v_target * scale
        a_max = self.a_target * scale
        j_max = self.j_plan * scale
        v_c = min(max(v_t, -v_max), v_max)
        a_c = min(max(a_t, -a_max), a_max)
        # ruckig refuses targets reached from beyond V (|v_t - a_t |a_t| / 2J| > V), and the stop
        # from a target with |v_t + a_t |a_t| / 2J| > V would exceed V: keep |v| + a^2/2J <= V
        if abs(v_c) + a_c * a_c / (2.0 * j_max) > v_max:
            a_c = math.copysign(math.sqrt(max(2.0 * j_max * (v_max - abs(v_c)), 0.0)), a_c)
        segments = stop_segments(v_c, a_c, self.a_plan * scale, j_max)
        lo, hi = stop_range(0.0, v_c, a_c, segments)
        p_lo = lim.stroke_min + self.edge_margin - lo
        p_hi = lim.stroke_max - self.edge_margin - hi
        if p_lo <= p_t <= p_hi:
            p_c = p_t
        else:  # the target motion cannot be stopped inside the stroke: stop at the stroke edge
            p_c = min(
                max(p_t, lim.stroke_min + self.edge_margin), lim.stroke_max - self.edge_margin
            )
            v_c = a_c = 0.0
        changed = p_c != p_t or v_c != v_t or a_c != a_t
        return p_c, v_c, a_c, changed

    # -- steps ------------------------------------------------------------------------------

    def _accept(self, p: float, v: float, a: float) -> None:
        lim = self.lim
        self.p = min(max(p, lim.stroke_min), lim.stroke_max)
        self.v = min(max(v, -lim.max_velocity), lim.max_velocity)
        self.a = min(max(a, -lim.max_acceleration), lim.max_acceleration)

    def brake_step(self) -> None:
        """One period of the jerk-limited stop from the current state (safe by the invariant)."""
        segments = stop_segments(self.v, self.a, self.a_plan, self.j_plan)
        if stop_duration(segments) <= self.period_s:
            p, _, _ = stop_state_at(self.p, self.v, self.a, segments, math.inf)
            v = a = 0.0
        else:
            p, v, a = stop_state_at(self.p, self.v, self.a, segments, self.period_s)
        self._accept(p, v, a)
        self.committed_valid = False

    def _calculate(self, p_t: float, v_t: float, a_t: float) -> bool:
        inp = self.inp
        inp.current_position = [self.p]
        inp.current_velocity = [self.v]
        inp.current_acceleration = [self.a]
        inp.target_position = [p_t]
        inp.target_velocity = [v_t]
        inp.target_acceleration = [a_t]
        try:
            result = self.otg.calculate(inp, self.scratch)
        except (RuckigError, ValueError):
            # ValueError: the binding met a result code it has no enum value for (e.g. -101)
            return False
        return result in (Result.Working, Result.Finished)

    def neutral_step(self) -> None:
        """One period of the move to position 0 at rest, at the neutral limit scale."""
        self._set_plan_limits(self.neutral_scale)
        try:
            self.track_step(0.0, 0.0, 0.0)
        finally:
            self._set_plan_limits(1.0)

    def track_step(self, p_t: float, v_t: float, a_t: float) -> tuple[SetpointStatus, bool]:
        """One period towards a finite target, with the fallbacks of the module docstring.

        Returns the status and whether the target had to be clamped.
        """
        p_c, v_c, a_c, changed = self.sanitize(p_t, v_t, a_t)
        ok = self._calculate(p_c, v_c, a_c)
        error = not ok
        if error:
            self._set_plan_limits(self.retry_scale)
            p_c, v_c, a_c, _ = self.sanitize(p_t, v_t, a_t, self.retry_scale)
            ok = self._calculate(p_c, v_c, a_c)
            self._set_plan_limits(1.0)
        if ok:
            if v_c == 0.0 and a_c == 0.0 and self.scratch.duration <= self.period_s:
                p, v, a = p_c, 0.0, 0.0  # a rest target reached within the period: no round-off
            else:
                (p,), (v,), (a,) = self.scratch.at_time(self.period_s)[:3]
            if self.admissible(p, v, a):
                self._accept(p, v, a)
                self.scratch, self.committed = self.committed, self.scratch
                self.committed_valid = True
                self.committed_time = self.period_s
                if error:
                    return SetpointStatus.RUCKIG_ERROR_RECOVERED, changed
                return (SetpointStatus.CLAMPED if changed else SetpointStatus.OK), changed
            if not error:
                self.brake_step()
                return SetpointStatus.STROKE_BRAKING, changed
        if self.committed_valid:
            t = self.committed_time + self.period_s
            (p,), (v,), (a,) = self.committed.at_time(t)[:3]
            if self.admissible(p, v, a):
                self._accept(p, v, a)
                self.committed_time = t
                return SetpointStatus.RUCKIG_ERROR_RECOVERED, changed
        self.brake_step()
        return SetpointStatus.RUCKIG_ERROR_RECOVERED, changed


# ---------------------------------------------------------------------------------------------
# Two axes


class SetpointGenerator:
    """Guarded online setpoints for heave and pitch; one :meth:`step` per loop period.

    Built for the envelope of each axis (``limits`` in :data:`~sim_core.loop.tick.AXES` order,
    the platform's: :meth:`~sim_core.loop.platform_config.PlatformConfig.limits`) and one loop
    period ``period_s`` (s): ruckig's cycle and the stop's sampling use it.
    """

    def __init__(
        self, config: SetpointConfig, limits: tuple[AxisLimits, AxisLimits], period_s: float
    ) -> None:
        if not (math.isfinite(period_s) and period_s > 0):
            raise ConfigError(f"setpoint generator: period_s = {period_s!r}: expected > 0 s")
        self.config = config
        self.limits = limits
        self.period_s = period_s
        self._axes = (
            _Axis(limits[0], config, period_s),
            _Axis(limits[1], config, period_s),
        )
        self._mode = SetpointCommand.TRACK
        self._setpoint = motion()
        self.reset()

    @property
    def mode(self) -> SetpointCommand:
        """Current mode: the last command applied (TRACK after :meth:`reset`)."""
        return self._mode

    @property
    def at_rest(self) -> bool:
        """Both axes have zero velocity and acceleration."""
        return all(axis.at_rest for axis in self._axes)

    @property
    def at_neutral(self) -> bool:
        """Both axes at rest at position 0."""
        return self.at_rest and all(axis.p == 0.0 for axis in self._axes)

    def reset(self, position: Vector2 = _ZERO2) -> None:
        """Rest at ``position`` (clipped to the stroke; non-finite -> 0); mode TRACKING."""
        for i, axis in enumerate(self._axes):
            p = float(position[i])
            axis.reset(p if math.isfinite(p) else 0.0)
        self._mode = SetpointCommand.TRACK
        self._store_setpoint()

    def brake(self) -> None:
        """Jerk-limited stop of both axes, then hold, until :meth:`resume`."""
        self._mode = SetpointCommand.BRAKE

    def command(self, name: str) -> None:
        """Apply a :class:`SetpointCommand` (or its text); ``ValueError`` for any other name."""
        if name not in COMMANDS:
            raise ValueError(f"setpoint command {name!r}: expected one of {COMMANDS}")
        command = SetpointCommand(name)
        if command is SetpointCommand.TRACK:
            self.resume()
        elif command is SetpointCommand.BRAKE:
            self.brake()
        else:
            self.return_to_neutral()

    def return_to_neutral(self) -> None:
        """Jerk-limited stop, then a jerk-limited move to position 0 at ``neutral_limit_scale`` of
        the limits, until :meth:`resume`."""
        if self._mode is not SetpointCommand.RETURN_TO_NEUTRAL:
            for axis in self._axes:
                axis.neutral_stopped = False
        self._mode = SetpointCommand.RETURN_TO_NEUTRAL

    def resume(self) -> None:
        """Track the targets again (from the current state)."""
        self._mode = SetpointCommand.TRACK

    def step(self, t_s: float, inp: Motion) -> tuple[Motion, SetpointStatus]:
        """Advance one period towards the target ``inp``; the (reused) setpoint and the status.

        ``inp`` is a :data:`~sim_core.loop.tick.Motion` (rows position, velocity, acceleration;
        columns heave m, pitch rad); ``t_s`` (s) is the loop time, which the generator does not
        need (it steps one period whenever called). In BRAKING and RETURN_TO_NEUTRAL modes the
        target is ignored. The returned setpoint is overwritten by the next call: copy what you
        keep.
        """
        if self._mode is SetpointCommand.BRAKE:
            for axis in self._axes:
                axis.brake_step()
            status = SetpointStatus.BRAKING
        elif self._mode is SetpointCommand.RETURN_TO_NEUTRAL:
            for axis in self._axes:
                if not axis.neutral_stopped:
                    axis.brake_step()
                    axis.neutral_stopped = axis.at_rest
                else:
                    axis.neutral_step()
            status = SetpointStatus.RETURNING_TO_NEUTRAL
        else:
            status = self._track(inp)
        self._store_setpoint()
        return self._setpoint, status

    def _track(self, target: Motion) -> SetpointStatus:
        targets = [
            (float(target[0][i]), float(target[1][i]), float(target[2][i])) for i in range(2)
        ]
        if not all(math.isfinite(x) for axis_target in targets for x in axis_target):
            for axis in self._axes:
                axis.brake_step()
            return SetpointStatus.NONFINITE_INPUT
        worst = SetpointStatus.OK
        for axis, (p_t, v_t, a_t) in zip(self._axes, targets, strict=True):
            status, _ = axis.track_step(p_t, v_t, a_t)
            worst = max(worst, status)
        return worst

    def _store_setpoint(self) -> None:
        """Copy the axes' accepted states into the setpoint buffer."""
        sp = self._setpoint
        for i, axis in enumerate(self._axes):
            sp[0, i] = axis.p
            sp[1, i] = axis.v
            sp[2, i] = axis.a
