r"""Heave washout: a first-order high-pass between the free-flight heave and the platform.

At constant airspeed the free-flying aircraft's heave is neutrally stable: nothing pulls it
back, so whatever disturbs the flight-path angle leaves a climb or descent. Free flight after the
default gust settles at a new height (37 mm); in the hybrid loop the platform's measurement noise
(fed back to the model with the measured state) drives the neutral heave as a random walk, which
on the default platform reaches the stroke end near 70 s (offline; with a noise-free or ideal
platform the heave holds its height). Over seconds that is inside the stroke; over
minutes it is not. As motion simulators do with their washout filters, the heave target is
passed through

.. math:: z_w = \frac{s}{s + \omega} z, \qquad \omega = 1/\tau ,

written with the low-passed offset :math:`e` (:math:`\dot e = \omega (z - e)`) as
:math:`z_w = z - e`, :math:`\dot z_w = \dot z - \omega z_w`,
:math:`\ddot z_w = \ddot z - \omega \dot z_w`. A steady climb :math:`\dot z = V\gamma` then holds
the platform at :math:`z_w = V\gamma\tau`, a settled height change at zero.

The loop must not see the difference as aerodynamics: the wing on the platform plunges at
:math:`\dot z_w`, not at the free-flight :math:`\dot z`, and fed back as measured, the missing
plunge damping makes the loop unstable (spectral radius 1.002-1.003 per period at tau = 1-5 s,
:mod:`sim_core.loop_stability`). The washout's own kinematics :math:`(e, \dot e, \ddot e)` are
slow against the wing's dynamics, so the wing's answer to them is its static gain
:math:`G_0` (root loads per heave, heave rate and heave acceleration, :func:`wing_static_gain`),
and the numerical substructure is given the loads of the free-flight motion,

.. math:: W = W_{measured} + G_0 (e, \dot e, \ddot e)^T, \qquad
          \ddot z_{measured} \leftarrow \ddot z_{measured} + \ddot e ,

the second for the inertia compensation. All three are functions of the model's own states, so
the loop keeps the free-flight dynamics and the platform only moves differently.

What it costs: the wing plunges at :math:`\dot z_w` and its loads are corrected by a static gain;
the error is the wing's dynamic response to :math:`\dot e = \omega z_w` beyond its static part, at
frequencies below :math:`1/(2\pi\tau)`. The heave position itself does not enter the
aerodynamics. Pitch is not washed out: it sets the angle of attack directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from sim_core.assembly import (
    ACCELERATIONS,
    MEASURED_ACC,
    MOTION,
    RATES,
    ROOT_LOADS,
    Parts,
    platform_wing,
)
from sim_core.errors import ConfigError
from sim_core.statespace import StateSpace

FloatArray = NDArray[np.float64]
STATE_NAME = "washout.heave_offset_m"
HEAVE_KINEMATICS = (MOTION[0], RATES[0], ACCELERATIONS[0])


@dataclass(frozen=True)
class HeaveWashout:
    """A washout of time constant ``time_constant_s`` and the wing's static gain ``load_gain``
    (rows ``ROOT_LOADS``, columns heave, heave rate, heave acceleration)."""

    time_constant_s: float
    load_gain: FloatArray

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_constant_s) and self.time_constant_s > 0):
            raise ConfigError(
                f"model.heave_washout_s = {self.time_constant_s!r}: expected > 0 s (or 0: none)"
            )
        if np.shape(self.load_gain) != (len(ROOT_LOADS), 3):
            raise ConfigError(f"washout load gain has shape {np.shape(self.load_gain)}")


def wing_static_gain(parts: Parts) -> FloatArray:
    """Root loads of the platform-mounted wing per unit heave, heave rate and heave acceleration,
    held constant (the DC gain :math:`D - C A^{-1} B`)."""
    wing = platform_wing(parts)
    rows = wing.output_index(ROOT_LOADS)
    cols = wing.input_index(HEAVE_KINEMATICS)
    gain = wing.d[np.ix_(rows, cols)] - wing.c[rows] @ np.linalg.solve(wing.a, wing.b[:, cols])
    return np.asarray(gain, dtype=float)


def heave_washout(parts: Parts) -> HeaveWashout | None:
    """The washout ``parts.config`` asks for (``model.heave_washout_s``), or None."""
    tau = parts.config.model.heave_washout_s
    return HeaveWashout(tau, wing_static_gain(parts)) if tau > 0 else None


def wash_out_heave(substructure: StateSpace, washout: HeaveWashout) -> StateSpace:
    """The continuous numerical substructure with its heave outputs washed out and its measured
    inputs corrected to the free-flight motion (module docstring); one state is appended."""
    sub = substructure
    if sub.period_s is not None:
        raise ConfigError("wash_out_heave() works on the continuous substructure")
    iz, izd, izdd = sub.output_index(HEAVE_KINEMATICS)
    if np.any(sub.d[[iz, izd]]):
        raise ConfigError("washout: the substructure's heave and heave rate must be states")
    omega = 1.0 / washout.time_constant_s
    n = sub.n_states
    # The offset's kinematics as rows over the augmented state (x, e).
    e0 = np.zeros(n + 1)
    e0[n] = 1.0
    e1 = omega * (np.append(sub.c[iz], 0.0) - e0)
    e2 = omega * np.append(sub.c[izd], 0.0) - omega * e1
    kinematics = np.vstack([e0, e1, e2])
    correction = np.zeros((sub.b.shape[1], n + 1))
    correction[sub.input_index(ROOT_LOADS)] = washout.load_gain @ kinematics
    correction[sub.input_index(MEASURED_ACC[:1])[0]] = e2
    a = np.zeros((n + 1, n + 1))
    a[:n, :n] = sub.a
    a[n, :n] = omega * sub.c[iz]
    a[n, n] = -omega
    b = np.vstack([sub.b, np.zeros((1, sub.b.shape[1]))])
    a += b @ correction
    c = np.hstack([sub.c, np.zeros((sub.c.shape[0], 1))]) + sub.d @ correction
    c[[iz, izd, izdd]] -= kinematics
    return StateSpace(
        a,
        b,
        c,
        sub.d.copy(),
        sub.input_names,
        sub.output_names,
        (*sub.state_names, STATE_NAME),
        None,
        {**sub.metadata, "heave_washout_s": washout.time_constant_s},
    )


def offset_gain(time_constant_s: float, period_s: float) -> float:
    """The per-period gain alpha of the offset's update ``e += alpha (z - e)``."""
    if not (time_constant_s > 0 and period_s > 0):
        raise ConfigError(f"washout: tau = {time_constant_s!r} s, T = {period_s!r} s; need > 0")
    return -math.expm1(-period_s / time_constant_s)


def wash_out(position: FloatArray, time_constant_s: float, period_s: float) -> FloatArray:
    """The washed-out position of a sampled signal (the platform's heave for a free-flight one)."""
    alpha = offset_gain(time_constant_s, period_s)
    z = np.asarray(position, dtype=float)
    offset = scipy.signal.lfilter([0.0, alpha], [1.0, alpha - 1.0], z)  # e_k from z_0..z_(k-1)
    return np.asarray(z - offset, dtype=float)
