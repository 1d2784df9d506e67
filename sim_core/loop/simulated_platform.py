"""The simulated heave-pitch motion platform: the virtual transfer system of a hybrid test.

The model follows the error simulators of OpenFresco and the virtual transfer system of the RTHS
benchmark: each axis (``heave`` in m, positive up; ``pitch`` in rad, positive nose-up) is

1. a pure delay of ``delay_s / period_s`` loop periods (``period_s`` the loop's, given to
   :class:`Platform`) on the command (a ring buffer); a delay that is not a whole number of
   periods (2.5 ms at 1 kHz) reads the command between the two samples around it (linear
   interpolation), as a varying delay does;
2. a second-order servo from the delayed command ``(x_c, v_c, a_c)`` to the actuator state
   ``(x, v)``, natural frequency ``omega_n = 2 pi f_n`` (rad/s) and damping ratio ``zeta``::

       x'' = omega_n^2 (x_c - x) + 2 zeta omega_n (k_v v_c - v) + k_a a_c

   with velocity and acceleration feedforward gains ``k_v``, ``k_a`` (1 by default, as motion
   drives are tuned; 0 gives a pure position servo, whose step response is the classical one).
   Within a period the drive ramps linearly from the previously applied command to the new one
   (``command_interpolation: linear``, what interpolating drives do) or steps to it (``hold``);
   either is discretised exactly once, at configure time. Stepping makes the acceleration jump
   at every sample, inconsistent with the sampled position and velocity: fed back through the
   balance, that inconsistency destabilises the hybrid loop;
3. actuator saturation: if the exact step needs a mean acceleration beyond ``max_acceleration``
   the step is integrated at the saturated acceleration instead; then the velocity is clipped to
   ``max_velocity`` and the position to the stroke (a hard end stop: the velocity into the stop is
   zeroed);
4. measurement: position, velocity and acceleration (``a = x''`` from the equation above at the
   end of the step, or the saturated value) plus seeded gaussian noise
   (``numpy.random.default_rng(seed)``), then quantization to ``q * round(y / q)``.

The delay may vary (``delay_variation_s``, ``delay_jitter_s``): this tick's delay is ``delay_s +
delay_variation_s sin(2 pi t / delay_variation_period_s) + delay_jitter_s u_k`` with ``u_k``
uniform in [0, 1) from its own seeded stream, and the command is read between the two samples
around it (linear interpolation). Without them, and with a whole number of periods, the delay
line is the whole-period ring buffer.

This is the *true* platform of an offline or simulated run, a peer of a real drive behind the same
topics. Its configuration, the envelope and the presets are :mod:`sim_core.loop.platform_config`;
what a compensator believes of it is :mod:`sim_core.loop.assumed_platform`.
"""

from __future__ import annotations

import enum
import math

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from sim_core.loop.platform_config import (
    AxisLimits,
    PlatformConfig,
    ServoAxisConfig,
    delay_periods,
)
from sim_core.loop.tick import Motion, motion
from sim_core.model.statespace import zoh_matrices


class PlatformStatus(enum.IntEnum):
    """Outcome of one platform step; larger values are worse."""

    OK = 0
    SATURATED = 1
    """An axis hit its acceleration, velocity or stroke limit."""
    NONFINITE_COMMAND = 2
    """A command was NaN or infinite; that axis kept its last finite command."""


def extrapolate_command(
    setpoint: np.ndarray, dt_s: float, limits: tuple[AxisLimits, AxisLimits], out: np.ndarray
) -> np.ndarray:
    """A late setpoint carried ``dt_s`` further along its own motion, into ``out`` (3, 2).

    The realtime platform applies at tick ``k`` the answer to its state of tick ``k - 1``; when
    that answer is late, the newest setpoint answers an older state and, held, would add a period
    of transport delay for that tick. Its position, velocity and acceleration give the motion it
    was on: ``p + v dt + a dt^2 / 2``, ``v + a dt``, ``a`` (exact for the constant-acceleration
    segment, first order in the jerk), the position clamped to the stroke. ``setpoint`` rows are
    positions, velocities, accelerations; columns :data:`AXES`.
    """
    if not dt_s >= 0.0:
        raise ValueError(f"dt_s = {dt_s}: expected >= 0 s")
    position, velocity, acceleration = setpoint
    out[0] = position + velocity * dt_s + 0.5 * acceleration * dt_s * dt_s
    out[1] = velocity + acceleration * dt_s
    out[2] = acceleration
    for axis, axis_limits in enumerate(limits):
        out[0, axis] = min(max(out[0, axis], axis_limits.stroke_min), axis_limits.stroke_max)
    return out


def servo_matrices(servo: ServoAxisConfig) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Continuous ``(A, B)`` of the servo equation (module docstring): state ``(x, v)``, input
    ``(x_c, v_c, a_c)``."""
    wn = 2.0 * math.pi * servo.natural_frequency_hz
    z = servo.damping_ratio
    a = np.array([[0.0, 1.0], [-(wn**2), -2.0 * z * wn]])
    b = np.array(
        [
            [0.0, 0.0, 0.0],
            [wn**2, 2.0 * z * wn * servo.velocity_feedforward, servo.acceleration_feedforward],
        ]
    )
    return a, b


def servo_foh(
    servo: ServoAxisConfig, period_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Exact discretization ``(Ad, G0, G1)`` for a command ramping linearly over the period from
    ``c0`` to ``c1``: ``x+ = Ad x + G0 c0 + G1 (c1 - c0)``; state ``(x, v)``, input (x_c, v_c, a_c).
    """
    a, b = servo_matrices(servo)
    block = np.zeros((8, 8))
    block[0:2, 0:2] = a * period_s
    block[0:2, 2:5] = b * period_s
    block[2:5, 5:8] = np.eye(3)
    expm = scipy.linalg.expm(block)
    return expm[0:2, 0:2], expm[0:2, 2:5], expm[0:2, 5:8]


def servo_discretization(
    servo: ServoAxisConfig, period_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ZOH discretization ``(Ad, Bd)``: state ``(x, v)``, input ``(x_c, v_c, a_c)``."""
    a, b = servo_matrices(servo)
    return zoh_matrices(np.asarray(a, dtype=float), np.asarray(b, dtype=float), period_s)


class _Axis:
    """One axis: delay line, servo, saturation and measurement (scalar arithmetic per step)."""

    def __init__(self, servo: ServoAxisConfig, limits: AxisLimits, period_s: float) -> None:
        self.ideal = servo.model == "ideal"
        self.period_s = period_s
        _, fraction = delay_periods(servo.delay_s, period_s)
        self.n_delay = round(servo.delay_s / period_s)
        self.varying = servo.delay_varies or fraction > 0.0  # read between the samples
        n_buffer = self.n_delay + 1
        if self.varying:  # room for the longest delay and the sample after it
            longest = servo.delay_s + servo.delay_variation_s + servo.delay_jitter_s
            n_buffer = math.ceil(longest / period_s) + 2
        self.buffer = np.zeros((n_buffer, 3))
        self.head = 0
        wn = 2.0 * math.pi * servo.natural_frequency_hz
        self.wn2 = wn * wn
        self.c_v = 2.0 * servo.damping_ratio * wn
        self.kv = servo.velocity_feedforward
        self.ka = servo.acceleration_feedforward
        self.linear = servo.command_interpolation == "linear"
        if self.linear:
            ad, g0, g1 = servo_foh(servo, period_s)
            bd, b1 = g0 - g1, g1  # x+ = Ad x + (G0 - G1) c_prev + G1 c_now
        else:
            ad, bd = servo_discretization(servo, period_s)
            b1 = np.zeros((2, 3))
        self.ad = tuple(tuple(float(x) for x in row) for row in ad)
        self.bd = tuple(tuple(float(x) for x in row) for row in bd)
        self.b1 = tuple(tuple(float(x) for x in row) for row in b1)
        self.limits = limits
        self.noise_std = (
            servo.position_noise_std,
            servo.velocity_noise_std,
            servo.acceleration_noise_std,
        )
        self.quantum = servo.position_quantum
        self.x = 0.0
        self.v = 0.0
        self.last_command = (0.0, 0.0, 0.0)
        self.applied = (0.0, 0.0, 0.0)

    def reset(self, position: float) -> None:
        self.x = position
        self.v = 0.0
        self.applied = (position, 0.0, 0.0)
        self.buffer[:, 0] = position
        self.buffer[:, 1:] = 0.0
        self.head = 0
        self.last_command = (position, 0.0, 0.0)

    def _read_fractional(self, delay_periods: float) -> tuple[float, float, float]:
        """The command ``delay_periods`` (>= 0, not whole) old, linear between the samples."""
        buf = self.buffer
        n = len(buf)
        whole = math.floor(delay_periods)
        frac = delay_periods - whole
        newer = buf[(self.head - whole) % n]
        older = buf[(self.head - whole - 1) % n]
        return (
            float(newer[0] + frac * (older[0] - newer[0])),
            float(newer[1] + frac * (older[1] - newer[1])),
            float(newer[2] + frac * (older[2] - newer[2])),
        )

    def step(
        self, xc: float, vc: float, ac: float, delay_periods: float = 0.0
    ) -> tuple[float, float, float, bool, bool]:
        """Advance one period; returns true (x, v, a), saturated flag and non-finite flag.

        ``delay_periods`` is this tick's delay in periods when the delay varies (else unused).
        """
        nonfinite = not (math.isfinite(xc) and math.isfinite(vc) and math.isfinite(ac))
        if nonfinite:
            xc, vc, ac = self.last_command
        else:
            self.last_command = (xc, vc, ac)
        xd, vd, ad_ = self._delayed(xc, vc, ac, delay_periods)
        if self.ideal:
            x, v, a = xd, vd, ad_
            saturated = False
        else:
            x, v, a, saturated = self._servo(xd, vd, ad_)
        lim = self.limits
        if x > lim.stroke_max or x < lim.stroke_min:
            x = min(max(x, lim.stroke_min), lim.stroke_max)
            if (x == lim.stroke_max and v > 0.0) or (x == lim.stroke_min and v < 0.0):
                v = 0.0
            a = 0.0
            saturated = True
        if not self.ideal:
            self.x, self.v = x, v
        return x, v, a, saturated, nonfinite

    def _delayed(
        self, xc: float, vc: float, ac: float, delay_periods: float
    ) -> tuple[float, float, float]:
        """The delay line: write the newest command, read the one ``n_delay`` periods old (or
        ``delay_periods`` old, between samples, when the delay varies)."""
        buf = self.buffer
        head = self.head
        buf[head, 0] = xc
        buf[head, 1] = vc
        buf[head, 2] = ac
        if self.varying:
            delayed = self._read_fractional(delay_periods)
            self.head = (head + 1) % len(buf)
            return delayed
        tail = (head + 1) % (self.n_delay + 1)
        self.head = tail
        return float(buf[tail, 0]), float(buf[tail, 1]), float(buf[tail, 2])

    def _servo(self, xd: float, vd: float, ad_: float) -> tuple[float, float, float, bool]:
        """One period of the discrete servo under the delayed command, then the acceleration and
        velocity limits; ``(x, v, a, saturated)`` from the state ``(self.x, self.v)``, which the
        caller updates once the stroke is applied."""
        (a00, a01), (a10, a11) = self.ad
        (b00, b01, b02), (b10, b11, b12) = self.bd
        x0, v0 = self.x, self.v
        if self.linear:  # the command ramps from the previously applied one
            (c00, c01, c02), (c10, c11, c12) = self.b1
            xp, vp, ap = self.applied
            x = a00 * x0 + a01 * v0 + b00 * xp + b01 * vp + b02 * ap
            x += c00 * xd + c01 * vd + c02 * ad_
            v = a10 * x0 + a11 * v0 + b10 * xp + b11 * vp + b12 * ap
            v += c10 * xd + c11 * vd + c12 * ad_
        else:
            x = a00 * x0 + a01 * v0 + b00 * xd + b01 * vd + b02 * ad_
            v = a10 * x0 + a11 * v0 + b10 * xd + b11 * vd + b12 * ad_
        self.applied = (xd, vd, ad_)
        a = self.wn2 * (xd - x) + self.c_v * (self.kv * vd - v) + self.ka * ad_
        saturated = False
        lim = self.limits
        dt = self.period_s  # the symbol of the equations below
        a_mean = (v - v0) / dt
        if abs(a_mean) > lim.max_acceleration:
            a = math.copysign(lim.max_acceleration, a_mean)
            v = v0 + a * dt
            x = x0 + v0 * dt + 0.5 * a * dt * dt
            saturated = True
        elif abs(a) > lim.max_acceleration:
            a = math.copysign(lim.max_acceleration, a)
        if abs(v) > lim.max_velocity:
            v_new = math.copysign(lim.max_velocity, v)
            x = x0 + 0.5 * (v0 + v_new) * dt
            a = (v_new - v0) / dt if abs(v_new - v0) > 0.0 else 0.0
            v = v_new
            saturated = True
        return x, v, a, saturated


class Platform:
    """The simulated platform, a :class:`~sim_core.loop.tick.Stage`: ``step(t_s, command) ->
    (measured, status)``, both :data:`~sim_core.loop.tick.Motion`, allocation-free.

    Build once from a :class:`PlatformConfig` and the loop period ``period_s`` (s; each servo delay
    must be a whole number of it): discretization and buffers happen here. Each :meth:`step`
    writes into and returns the same measured-state buffer; :attr:`saturated` says per axis
    whether it hit a limit in that step.
    """

    def __init__(self, config: PlatformConfig, period_s: float) -> None:
        config.check_period(period_s)
        self.config = config
        self.period_s = period_s
        self._axes = tuple(
            _Axis(servo, limits, period_s)
            for servo, limits in zip(config.servos(), config.limits(), strict=True)
        )
        self._noise_std = np.array([axis.noise_std for axis in self._axes])  # (2, 3)
        self._has_noise = bool(np.any(self._noise_std > 0.0))
        self._noise = np.zeros((2, 3))
        self._rng = np.random.default_rng(config.seed)
        self._servos = config.servos()
        self._varying = any(servo.delay_varies for servo in self._servos)
        self._jitter = np.zeros(2)
        self._delay_rng = np.random.default_rng((config.seed, 1))
        self._k = 0
        self._measured = motion()
        self.saturated = np.zeros(2, dtype=bool)
        """Per axis (:data:`AXES` order): the last step hit a limit."""
        self.reset()

    @property
    def delay_periods(self) -> tuple[int, int]:
        """Pure delay of each axis in loop periods, rounded to a whole number (a delay between
        two periods is read between them: :func:`sim_core.loop.platform_config.delay_periods`)."""
        return (self._axes[0].n_delay, self._axes[1].n_delay)

    def reset(self, position: ArrayLike = (0.0, 0.0)) -> None:
        """Put both axes at rest at ``position`` (clipped to the stroke) and restart the noise."""
        pos = np.asarray(position, dtype=float).reshape(2)
        for i, axis in enumerate(self._axes):
            lim = axis.limits
            p = float(pos[i]) if math.isfinite(float(pos[i])) else 0.0
            axis.reset(min(max(p, lim.stroke_min), lim.stroke_max))
        self._rng = np.random.default_rng(self.config.seed)
        self._delay_rng = np.random.default_rng((self.config.seed, 1))
        self._k = 0
        self._measured[:] = 0.0
        self._measured[0] = [axis.x for axis in self._axes]
        self.saturated[:] = False

    def step(self, t_s: float, inp: Motion) -> tuple[Motion, PlatformStatus]:
        """Advance one period under the command ``inp`` (3, 2); the (reused) measured state.

        ``inp`` rows are position, velocity, acceleration, columns :data:`AXES` (m and rad, and
        their derivatives); ``t_s`` (s) is the loop time, which the platform does not need (it
        steps one period whenever called). The returned array is overwritten by the next call:
        copy what you keep.
        """
        measured = self._measured
        if self._has_noise:
            self._rng.standard_normal(out=self._noise)
            np.multiply(self._noise, self._noise_std, out=self._noise)
        if self._varying:
            self._delay_rng.random(out=self._jitter)
        status = PlatformStatus.OK
        for i, axis in enumerate(self._axes):
            delay_periods = self._delay_periods(i) if axis.varying else 0.0
            x, v, a, saturated, nonfinite = axis.step(
                float(inp[0][i]), float(inp[1][i]), float(inp[2][i]), delay_periods
            )
            if self._has_noise:
                x += float(self._noise[i, 0])
                v += float(self._noise[i, 1])
                a += float(self._noise[i, 2])
            q = axis.quantum
            if q > 0.0:
                x = q * round(x / q)
            measured[0, i] = x
            measured[1, i] = v
            measured[2, i] = a
            self.saturated[i] = saturated
            if nonfinite:
                status = PlatformStatus.NONFINITE_COMMAND
            elif saturated and status == PlatformStatus.OK:
                status = PlatformStatus.SATURATED
        self._k += 1
        return measured, status

    def _delay_periods(self, axis: int) -> float:
        """This tick's delay of ``axis`` in periods: ``delay_s + delay_variation_s sin(2 pi t /
        delay_variation_period_s) + delay_jitter_s u`` over the period, ``t`` the time since the
        reset and ``u`` uniform in [0, 1) (drawn for both axes every tick)."""
        servo = self._servos[axis]
        dt = self._axes[axis].period_s
        phase = 2.0 * math.pi * self._k * dt / servo.delay_variation_period_s
        delay_s = (
            servo.delay_s
            + servo.delay_variation_s * math.sin(phase)
            + servo.delay_jitter_s * float(self._jitter[axis])
        )
        return max(delay_s, 0.0) / dt
