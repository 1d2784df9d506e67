"""The jerk-limited stop in closed form: time-optimal velocity control to ``v = a = 0``.

Kept apart from the setpoint generation (as ruckig keeps ``brake.hpp``): the setpoint generator's
brake and stroke guard (:mod:`sim_core.loop.setpoints`), the envelope guard's reasons
(:func:`sim_core.run.watchdog.target_violation`) and the platform's hold on stale setpoints
(:class:`StopTrajectory`, :mod:`sim_core.run.hold`) all use these functions.

Per axis, jerk ``J`` (m/s^3 or rad/s^3), acceleration limit ``A``: from ``(v0, a0)`` the stop ramps
the acceleration at ``-J`` down to a peak, holds it at ``-A`` when the peak would exceed ``A``,
and ramps it back to zero at ``+J`` (in the frame flipped by the sign of the velocity reached if
the acceleration were ramped to zero at once); the same profile as ruckig's velocity interface.
A stop is three ``(jerk, duration)`` pieces (:data:`Segments`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from sim_core.loop.platform_config import AxisLimits

Segments = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
"""Three (jerk, duration) pieces of a stop profile."""


def stop_segments(v0: float, a0: float, max_acc: float, max_jerk: float) -> Segments:
    """Time-optimal jerk-limited stop from ``(v0, a0)`` to ``v = a = 0``.

    Let ``v_f = v0 + a0 |a0| / (2J)`` (velocity if the acceleration is ramped to zero at once) and
    ``s = sign(v_f)``. In the frame flipped by ``s`` the stop ramps the acceleration at ``-J`` down
    to ``-a_p``, holds it, and ramps it at ``+J`` back to zero, with
    ``a_p = sqrt(J v0 + a0^2 / 2)``; if ``a_p > A`` the plateau at ``-A`` lasts
    ``t_2 = (v0 + (a0^2 - 2 A^2) / (2 J)) / A``. ``A`` is raised to ``|a0|`` if the start exceeds
    it.
    """
    jerk = max_jerk
    a_lim = max(max_acc, abs(a0))
    v_free = v0 + a0 * abs(a0) / (2.0 * jerk)
    if v_free == 0.0:
        return ((-math.copysign(jerk, a0), abs(a0) / jerk), (0.0, 0.0), (0.0, 0.0))
    s = 1.0 if v_free > 0.0 else -1.0
    v = s * v0
    a = s * a0
    peak = math.sqrt(max(jerk * v + 0.5 * a * a, 0.0))
    if peak <= a_lim:
        t1, t2, t3 = (a + peak) / jerk, 0.0, peak / jerk
    else:
        t1 = (a + a_lim) / jerk
        t2 = (v + (a * a - 2.0 * a_lim * a_lim) / (2.0 * jerk)) / a_lim
        t3 = a_lim / jerk
    return ((-s * jerk, max(t1, 0.0)), (0.0, max(t2, 0.0)), (s * jerk, max(t3, 0.0)))


def stop_duration(segments: Segments) -> float:
    """Total duration of a stop profile."""
    return segments[0][1] + segments[1][1] + segments[2][1]


def stop_state_at(
    p: float, v: float, a: float, segments: Segments, t: float
) -> tuple[float, float, float]:
    """State at time ``t`` along the stop from ``(p, v, a)``; at rest at the end after it."""
    remaining = t
    for jerk, duration in segments:
        tau = min(remaining, duration)
        if tau > 0.0:
            p += tau * (v + tau * (0.5 * a + tau * jerk / 6.0))
            v += tau * (a + 0.5 * jerk * tau)
            a += jerk * tau
        remaining -= duration
        if remaining <= 0.0:
            return p, v, a
    return p, 0.0, 0.0


def stop_range(p: float, v: float, a: float, segments: Segments) -> tuple[float, float]:
    """Lowest and highest position reached along the stop from ``(p, v, a)``.

    Extremes are the end points and the interior zero crossings of the velocity
    ``v + a tau + J tau^2 / 2`` in each piece.
    """
    lo = hi = p
    for jerk, duration in segments:
        if duration <= 0.0:
            continue
        for tau in _roots_in(0.5 * jerk, a, v, duration):
            q = p + tau * (v + tau * (0.5 * a + tau * jerk / 6.0))
            lo, hi = min(lo, q), max(hi, q)
        p += duration * (v + duration * (0.5 * a + duration * jerk / 6.0))
        v += duration * (a + 0.5 * jerk * duration)
        a += jerk * duration
        lo, hi = min(lo, p), max(hi, p)
    return lo, hi


def _roots_in(c2: float, c1: float, c0: float, t_max: float) -> tuple[float, ...]:
    """Real roots of ``c2 t^2 + c1 t + c0`` strictly inside ``(0, t_max)``."""
    if c2 == 0.0:
        roots: tuple[float, ...] = (-c0 / c1,) if c1 != 0.0 else ()
    else:
        disc = c1 * c1 - 4.0 * c2 * c0
        if disc < 0.0:
            return ()
        sq = math.sqrt(disc)
        q = -0.5 * (c1 + math.copysign(sq, c1))  # numerically stable pair
        roots = (q / c2, c0 / q) if q != 0.0 else (0.0,)
    return tuple(r for r in roots if 0.0 < r < t_max)


def worst_case_stop_s(limits: AxisLimits) -> float:
    """An upper bound of the jerk-limited stop duration from any state inside ``limits``.

    The stop from ``(v, a) = (V, A)`` (jerk ``J``) takes longest: both a larger velocity and an
    acceleration pointing the same way lengthen it, and admissible states have ``|v| <= V``,
    ``|a| <= A``.
    """
    return stop_duration(
        stop_segments(
            limits.max_velocity, limits.max_acceleration, limits.max_acceleration, limits.max_jerk
        )
    )


class StopTrajectory:
    """The jerk-limited stop of both axes from a commanded state, sampled on demand.

    The platform's hold reaction: when its setpoints stop coming it keeps decelerating the last
    commanded state along this stop instead of freezing a moving command. Every setpoint the
    generator accepts has its stop inside the stroke (:mod:`sim_core.loop.setpoints`), so this stop
    is inside the envelope.
    """

    def __init__(
        self,
        limits: Sequence[AxisLimits],
        position: Sequence[float],
        velocity: Sequence[float],
        acceleration: Sequence[float],
    ) -> None:
        self._start: list[tuple[float, float, float]] = []
        self._segments: list[Segments] = []
        for i, lim in enumerate(limits):
            p, v, a = float(position[i]), float(velocity[i]), float(acceleration[i])
            if not (math.isfinite(p) and math.isfinite(v) and math.isfinite(a)):
                p, v, a = (p if math.isfinite(p) else 0.0), 0.0, 0.0
            self._start.append((p, v, a))
            self._segments.append(stop_segments(v, a, lim.max_acceleration, lim.max_jerk))
        self.duration_s = max(stop_duration(s) for s in self._segments)

    def at(self, t_s: float, out: NDArray[np.float64]) -> NDArray[np.float64]:
        """Commanded (position, velocity, acceleration) x (heave, pitch) at ``t_s`` into ``out``."""
        for i, ((p, v, a), segments) in enumerate(zip(self._start, self._segments, strict=True)):
            if t_s >= stop_duration(segments):
                out[0, i], _, _ = stop_state_at(p, v, a, segments, math.inf)
                out[1, i] = out[2, i] = 0.0
            else:
                out[0, i], out[1, i], out[2, i] = stop_state_at(p, v, a, segments, t_s)
        return out
