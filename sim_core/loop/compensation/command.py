"""The command stage: setpoint in, platform command out (stage 5 of :mod:`sim_core.loop.tick`).

Per axis, with the assumed platform of :mod:`sim_core.loop.compensation.config` (delay ``tau``,
``omega_n``, ``zeta``, gain ``g``, feedforward gains ``k_v``, ``k_a``) and the setpoint's
position, velocity and acceleration ``(x, v, a)``:

1. *polynomial extrapolation over the delay* (Horiuchi et al. 1999, here with the derivatives
   the jerk-limited setpoint carries instead of a fit through past samples): the quadratic
   ``x + v tau + a tau^2 / 2``, ``v + a tau``, ``a``. It reproduces ``e^(i omega tau)`` with an
   amplitude error ``sqrt(1 + (omega tau)^4 / 4) - 1`` and a phase error
   ``atan2(omega tau, 1 - (omega tau)^2 / 2) - omega tau``: within 1 % and 2 deg for
   ``omega tau <= 0.5`` (8 Hz at 10 ms), which is what it claims;
2. *model-based feedforward* (Phillips and Spencer): the inverse of the assumed servo
   ``1 / G(s)`` to second order in ``s``, ``x_c = (x + b_1 v + b_2 a) / g``,
   ``v_c = (v + b_1 a) / g``, ``a_c = a / g`` with ``b_1 = 2 zeta (1 - k_v) / omega_n`` and
   ``b_2 = (1 - k_a - 4 zeta^2 k_v (1 - k_v)) / omega_n^2`` (exact for the servo of
   :mod:`sim_core.loop.simulated_platform` along a constant-acceleration segment);
3. the command's position clipped to the stroke (the platform's end stop would do it harder).

The motion asked for stays inside the platform's velocity and acceleration limits
(``config.platform.limits()``). What a real drive does with a command beyond them: it cannot
follow it. Its valve is at full flow or its motor at its current limit, so it saturates and falls
behind the command. The following error grows for as long as the command runs ahead, and the
drive trips when that error leaves its window. The simulated platform of
:mod:`sim_core.loop.simulated_platform` saturates the same way, and the following-error watchdog
trips. Such a command buys no motion. It also leaves the drive off the linear servo model that step
2 inverts until it has caught up. So step 1 holds the motion it extrapolates to the envelope: the
acceleration is clipped to ``a_max``. A velocity ``v + a tau`` beyond ``v_max`` is held at the
limit from the instant ``s = (v_max - v) / a`` at which the segment reaches it, giving
``x + s (v + a s / 2) + (tau - s) v_max``, ``v_max`` and ``0``. This is exact for what ruckig
plans at the limit: accelerate, then cruise. The guard's setpoints are inside the envelope
already, so without a delay term (``model_prediction``) nothing changes. The position *command*
of a position servo is not limited in rate. It leads the motion by ``b_1 v + b_2 a``. Through the
servo its acceleration demand ``omega_n^2 (x_c - x) - 2 zeta omega_n v`` is the setpoint's own,
so it may move faster than ``v_max`` while the motion stays inside. Clipping it would bring back
the servo lag in exactly the fast motion that needs the inverse.

Together, 1 and 2 are the quadratic of ``e^(s tau) / G(s)`` in ``s``; its remainder
``(tau^3 / 6 + b_1 tau^2 / 2 + b_2 tau) omega^3`` bounds the error (4 % at 5 Hz for 5 ms
before a 12 Hz position servo), so the pair is for slow motion; the servo inverse alone is exact.

The delay term is the scheme ``extrapolation`` (known delay); with ``model_prediction``
the numerical substructure already targets the delayed instant and this stage only inverts the
servo.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from sim_core.loop.assumed_platform import AssumedAxis, AssumedPlatform
from sim_core.loop.compensation.config import CompensationConfig
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.tick import FloatArray, Motion, motion


class CommandStatus(enum.IntEnum):
    OK = 0
    CLIPPED = 1
    """The motion asked for left the envelope (velocity, acceleration) or the command's position
    the stroke, and was held to it (module docstring)."""
    NONFINITE_INPUT = 2
    """The setpoint was not finite: the last command is repeated."""


def servo_inverse_coefficients(axis: AssumedAxis) -> tuple[float, float]:
    """``(b_1, b_2)`` of the inverse of the assumed position servo, ``(2 zeta / omega_n,
    1 / omega_n^2)`` (module docstring with ``k_v = k_a = 0``); ``(0, 0)`` for an axis without
    servo lag (``natural_frequency_hz: null``, a drive with full feedforward)."""
    if axis.natural_frequency_hz is None:
        return 0.0, 0.0
    wn = 2.0 * math.pi * axis.natural_frequency_hz
    return 2.0 * axis.damping_ratio / wn, 1.0 / wn**2


class CommandCompensator:
    """Setpoint (3, 2) in, platform command (3, 2) out; a :class:`sim_core.loop.tick.Stage`."""

    def __init__(
        self,
        config: CompensationConfig,
        assumed: AssumedPlatform,
        limits: tuple[AxisLimits, AxisLimits],
    ) -> None:
        on = config.enabled
        self.extrapolate = on and config.delay == "extrapolation"
        axes = assumed.axes()
        inverse = [servo_inverse_coefficients(a) for a in axes]
        self._delay = np.array([a.delay_s if self.extrapolate else 0.0 for a in axes])
        self._gain = np.array([a.gain if on and config.servo_inverse else 1.0 for a in axes])
        use_inverse = on and config.servo_inverse
        self._b1 = np.array([b[0] if use_inverse else 0.0 for b in inverse])
        self._b2 = np.array([b[1] if use_inverse else 0.0 for b in inverse])
        self._delay_list = self._delay.tolist()
        self._gain_list = self._gain.tolist()
        self._b12 = [(float(b1), float(b2)) for b1, b2 in zip(self._b1, self._b2, strict=True)]
        self._envelope = [
            (lim.stroke_min, lim.stroke_max, lim.max_velocity, lim.max_acceleration)
            for lim in limits
        ]
        self.command = motion()

    def reset(self) -> None:
        self.command[:] = 0.0

    def linear_map(self) -> FloatArray:
        """The stage as a (6, 6) matrix on flattened motions (rows pos, vel, acc; columns heave,
        pitch), without the stroke clip: what the linearised loop uses."""
        tau, gain = self._delay, self._gain
        out = np.zeros((6, 6))
        for axis in range(2):
            t, b1, b2 = float(tau[axis]), float(self._b1[axis]), float(self._b2[axis])
            extrapolation = np.array([[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
            inverse = np.array([[1.0, b1, b2], [0.0, 1.0, b1], [0.0, 0.0, 1.0]])
            block = inverse @ extrapolation / float(gain[axis])
            out[axis::2, axis::2] = block
        return out

    def step(self, t_s: float, inp: Motion) -> tuple[FloatArray, CommandStatus]:
        x0, x1, v0, v1, a0, a1 = inp.reshape(-1).tolist()  # scalar arithmetic: cheaper
        if not math.isfinite(x0 + x1 + v0 + v1 + a0 + a1) and not all(
            math.isfinite(value) for value in (x0, x1, v0, v1, a0, a1)
        ):  # a sum is finite if every term is; an overflow takes the exact check
            return self.command, CommandStatus.NONFINITE_INPUT
        tau, gain = self._delay_list, self._gain_list
        c = self.command
        status = CommandStatus.OK
        for axis, (x, v, a) in enumerate(((x0, v0, a0), (x1, v1, a1))):
            t, g = tau[axis], gain[axis]
            b1, b2 = self._b12[axis]
            low, high, v_max, a_max = self._envelope[axis]
            # 1. over the delay, inside the envelope (module docstring)
            ae = a
            if ae > a_max or ae < -a_max:
                ae = a_max if ae > 0.0 else -a_max
                status = CommandStatus.CLIPPED
            ve = v + t * ae
            if ve > v_max or ve < -v_max:
                v_lim = v_max if ve > 0.0 else -v_max
                reach = min(max((v_lim - v) / ae, 0.0), t) if ae != 0.0 else 0.0
                xe = x + reach * (v + 0.5 * reach * ae) + (t - reach) * v_lim
                ve, ae = v_lim, 0.0
                status = CommandStatus.CLIPPED
            else:
                xe = x + t * (v + 0.5 * t * ae)
            # 2. inverse of the servo: (x + b1 v + b2 a) / g, (v + b1 a) / g, a / g
            position = (xe + b1 * ve + b2 * ae) / g
            if position < low or position > high:  # 3. the stroke
                position = min(max(position, low), high)
                status = CommandStatus.CLIPPED
            c[0, axis] = position
            c[1, axis] = (ve + b1 * ae) / g
            c[2, axis] = ae / g
        return c, status
