"""Linear stability of the hybrid loop: wing, balance, numerical substructure and platform.

The loop of :mod:`sim_core.loop.tick`, linearised: the platform-mounted wing (FOH at the loop
period), the model node's target map (:func:`sim_core.loop.substructure.target_model`), the
setpoint generator taken as a pass-through (exact while the limits are not reached: it reaches a
feasible target in one period) and the platform as the discrete linear system of
:func:`platform_model` (transport delay, second-order servo with feedforward, no saturation or
noise). The spectral radius of the closed
loop tells whether a run can stay bounded; sweeping an extra transport delay gives the delay at
which the loop goes unstable.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim_core.loop.platform_config import PlatformConfig, ServoAxisConfig, delay_periods
from sim_core.loop.simulated_platform import servo_discretization, servo_foh
from sim_core.loop.substructure import target_model
from sim_core.model.assembly import (
    ACCELERATIONS,
    GUST_TAIL,
    GUST_WING,
    MEASURED_ACC,
    MOTION,
    RATES,
    ROOT_LOADS,
    Parts,
    build_parts,
    numerical_substructure,
    platform_wing,
)
from sim_core.model.statespace import StateSpace, discretize
from sim_core.model.washout import heave_washout
from sim_core.run_config import RunConfig

FloatArray = NDArray[np.float64]
GROWTH_TOLERANCE = 1e-6
"""A spectral radius above 1 + this is unstable: the neutral heave mode sits at 1 up to the
eigensolver's rounding (1e-8 seen); 1e-6 per period is an e-fold time of 1000 s at 1 kHz."""
KINEMATICS = (*MOTION, *RATES, *ACCELERATIONS)


def _axis_model(
    servo: ServoAxisConfig, period_s: float, extra_delay_steps: int
) -> tuple[FloatArray, ...]:
    """One axis: commands (p, v, a) in, measured (p, v, a) out.

    States: servo (x, v), the command applied over the last period (3), the queue of delayed
    commands (3 each, newest first). The drive ramps from the previously applied command to the
    new one (``command_interpolation: linear``) or steps to it (``hold``), as
    :class:`sim_core.loop.simulated_platform.Platform` does. A delay of ``n + f`` periods
    (``0 < f < 1``) applies ``(1 - f)`` of the command ``n`` periods old plus ``f`` of the one
    ``n + 1`` periods old, the platform's linear interpolation between samples.
    """
    whole, fraction = delay_periods(servo.delay_s, period_s)
    n_delay = whole + extra_delay_steps
    n_queue = n_delay + (1 if fraction > 0.0 else 0)
    n = 5 + 3 * n_queue
    a = np.zeros((n, n))
    b = np.zeros((n, 3))
    c = np.zeros((3, n))
    applied = slice(2, 5)
    if n_queue:
        b[5:8] = np.eye(3)  # queue block j holds the command j + 1 periods old
        for j in range(1, n_queue):
            a[5 + 3 * j : 8 + 3 * j, 2 + 3 * j : 5 + 3 * j] = np.eye(3)
    # The command applied this period: the one n_delay periods old (the input itself if 0), and
    # with a fraction, that much of the one a period older.
    new_from_state = np.zeros((3, n))
    new_from_input = np.zeros((3, 3))
    if n_delay == 0:
        new_from_input = (1.0 - fraction) * np.eye(3)
    else:
        block = 5 + 3 * (n_delay - 1)
        new_from_state[:, block : block + 3] = (1.0 - fraction) * np.eye(3)
    if fraction > 0.0:
        block = 5 + 3 * n_delay
        new_from_state[:, block : block + 3] += fraction * np.eye(3)
    a[applied] = new_from_state
    b[applied] = new_from_input
    if servo.model == "ideal":
        c[:, applied] = np.eye(3)
        return a, b, c
    if servo.command_interpolation == "linear":
        ad, g0, g1 = servo_foh(servo, period_s)
        previous = np.zeros((3, n))
        previous[:, applied] = np.eye(3)
        a[0:2, 0:2] = ad
        a[0:2] += (g0 - g1) @ previous + g1 @ new_from_state
        b[0:2] += g1 @ new_from_input
    else:
        ad, bd = servo_discretization(servo, period_s)
        a[0:2, 0:2] = ad
        a[0:2] += bd @ new_from_state
        b[0:2] += bd @ new_from_input
    wn = 2 * np.pi * servo.natural_frequency_hz
    c_v = 2 * servo.damping_ratio * wn
    c[0, 0] = 1.0
    c[1, 1] = 1.0
    # a = wn^2 (x_c - x) + c_v (kv v_c - v) + ka a_c, at the end of the period (x_c = applied)
    c[2, 0], c[2, 1] = -(wn**2), -c_v
    c[2, 2] = wn**2
    c[2, 3] = c_v * servo.velocity_feedforward
    c[2, 4] = servo.acceleration_feedforward
    return a, b, c


def platform_model(
    config: PlatformConfig, period_s: float, extra_delay_steps: int = 0
) -> StateSpace:
    """The platform as a discrete linear system at the loop period ``period_s`` (s): commands
    (pos, vel, acc of heave and pitch) in, measured state out, ``extra_delay_steps`` periods of
    transport delay added on each axis."""
    config.check_period(period_s)
    dt = period_s
    blocks = [_axis_model(s, dt, extra_delay_steps) for s in config.servos()]
    sizes = [blk[0].shape[0] for blk in blocks]
    n = sum(sizes)
    a = np.zeros((n, n))
    b = np.zeros((n, 6))
    c = np.zeros((6, n))
    start = 0
    for axis, ((a_i, b_i, c_i), size) in enumerate(zip(blocks, sizes, strict=True)):
        sl = slice(start, start + size)
        a[sl, sl] = a_i
        for j in range(3):  # (p, v, a) of this axis sit at 2j + axis in the 6-vectors
            b[sl, 2 * j + axis] = b_i[:, j]
            c[2 * j + axis, sl] = c_i[j]
        start += size
    names = tuple(f"platform{i}" for i in range(n))
    return StateSpace(
        a, b, c, np.zeros((6, 6)), KINEMATICS, KINEMATICS, names, dt, {"kind": "platform"}
    )


def closed_loop_matrix(
    parts: Parts, platform: StateSpace, *, inertia_compensation: bool | None = None
) -> FloatArray:
    """State matrix of the loop (wing, substructure, platform) with the gust set to zero."""
    dt = platform.period_s or parts.config.loop.period_s
    wing = discretize(platform_wing(parts), dt, method="foh")
    sub = target_model(
        numerical_substructure(parts, inertia_compensation=inertia_compensation),
        dt,
        heave_washout(parts),
    )
    w_motion = wing.input_index(KINEMATICS)
    w_loads = wing.output_index(ROOT_LOADS)
    s_loads = sub.input_index(ROOT_LOADS)
    s_acc = sub.input_index(MEASURED_ACC)
    s_out = sub.output_index(KINEMATICS)
    p_acc = [KINEMATICS.index(n) for n in ACCELERATIONS]
    _ = (GUST_WING, GUST_TAIL)  # gust inputs stay at zero
    nw, ns, npf = wing.n_states, sub.n_states, platform.n_states
    cp = platform.c
    # Signals: y_p = Cp s; W = Cw x_w + Dw y_p; u_s = [W; y_p,acc]; cmd = Cs x_s + Ds u_s.
    w_x = wing.c[w_loads]
    w_s = wing.d[np.ix_(w_loads, w_motion)] @ cp
    us_x = np.zeros((sub.b.shape[1], nw))
    us_s = np.zeros((sub.b.shape[1], npf))
    us_x[s_loads] = w_x
    us_s[s_loads] = w_s
    us_s[s_acc] = cp[p_acc]
    cmd_x = sub.d[s_out] @ us_x
    cmd_sub = sub.c[s_out]
    cmd_s = sub.d[s_out] @ us_s
    n = nw + ns + npf
    a = np.zeros((n, n))
    iw, isub, ip = slice(0, nw), slice(nw, nw + ns), slice(nw + ns, n)
    a[iw, iw] = wing.a
    a[iw, ip] = wing.b[:, w_motion] @ cp
    a[isub, iw] = sub.b @ us_x
    a[isub, isub] = sub.a
    a[isub, ip] = sub.b @ us_s
    a[ip, iw] = platform.b @ cmd_x
    a[ip, isub] = platform.b @ cmd_sub
    a[ip, ip] = platform.a + platform.b @ cmd_s
    return a


def _growth(a: FloatArray, dt: float) -> tuple[float, float]:
    """Largest |eigenvalue| and its frequency (Hz); the neutral heave mode (1 + 0j) ranks last."""
    eig = np.linalg.eigvals(a)
    eig = eig[np.abs(eig) > 0]
    j = int(np.argmax(np.abs(eig) + 1e-12 * np.abs(np.angle(eig))))
    return float(np.abs(eig[j])), float(abs(np.angle(eig[j])) / (2 * np.pi * dt))


def stability_vs_delay(
    config: RunConfig,
    parts: Parts | None = None,
    *,
    max_extra_delay_steps: int = 20,
    inertia_compensation: bool | None = None,
    platform: PlatformConfig | None = None,
) -> dict[str, Any]:
    """Spectral radius of the loop with the configured platform plus 0..N periods of extra delay.

    Returns the radii, the frequency of the fastest-growing mode, whether the configured loop is
    stable, and the smallest total transport delay (configured + extra) that is unstable.
    """
    parts = parts or build_parts(config)
    platform = platform or config.platform
    dt = config.loop.period_s
    base_delay = [round(s.delay_s / dt) for s in platform.servos()]
    radii, freqs = [], []
    first = None
    for extra in range(max_extra_delay_steps + 1):
        a = closed_loop_matrix(
            parts, platform_model(platform, dt, extra), inertia_compensation=inertia_compensation
        )
        radius, freq = _growth(a, dt)
        radii.append(radius)
        freqs.append(freq)
        if first is None and radius > 1.0 + GROWTH_TOLERANCE:
            first = extra
    return {
        "platform_delay_s": [d * dt for d in base_delay],
        "extra_delay_steps": list(range(max_extra_delay_steps + 1)),
        "spectral_radius": radii,
        "critical_frequency_hz": freqs,
        "stable_as_configured": radii[0] <= 1.0 + GROWTH_TOLERANCE,
        "unstable_from_extra_delay_s": None if first is None else first * dt,
        "unstable_from_total_delay_s": None if first is None else (first + max(base_delay)) * dt,
    }


def ideal_platform(config: PlatformConfig) -> PlatformConfig:
    """The same platform with ideal, delay-free, noise-free servos (for comparisons)."""
    return dataclasses.replace(
        config, heave_servo=ServoAxisConfig.ideal(), pitch_servo=ServoAxisConfig.ideal()
    )
