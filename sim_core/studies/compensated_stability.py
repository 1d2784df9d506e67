"""Linear stability of the compensated hybrid loop, and its delay margin.

The loop of :func:`sim_core.studies.simulation.simulate_hybrid` with the compensation stages of
:mod:`sim_core.loop.compensation`, linearised as :mod:`sim_core.studies.loop_stability` does
(setpoints a pass-through, platform the linear model of
:func:`~sim_core.studies.loop_stability.platform_model`). It holds three things apart:

- the *true* platform (per axis its delay and servo: what the rig does), in the platform block;
- the *assumed* platform (per axis the delay and servo the compensator is told:
  :class:`~sim_core.loop.assumed_platform.AssumedPlatform`), in the command stage ``K`` (servo
  inverse, and the extrapolation over the assumed delay) and in the prediction's horizon;
- the *specimen* (``tunnel_parts``: the tunnel's wing as it really is) against the model's
  wing (``parts``).

With the model-side prediction the states are the tunnel's wing, the model's wing, the model's
aircraft, the prediction's target delay lines and the platform::

    y_p = C_p s_p                              measured kinematics
    W   = C_w x_w + D_w y_p,   W^ = C_m x_m + D_m y_p,   dW = W - W^
    r   = C_a x_a + D_a dW                     the aircraft's target, H_max ahead
    target_i = r_i delayed by H_max - H_i periods      (axis i's own horizon H_i)
    command = K target                         (K: the command stage)

``H_i`` is the prediction's horizon of axis ``i`` in loop periods (the assumed delay in periods
plus the tick's own period). The aircraft model runs the longest horizon ahead (its gust input
is the gust at ``t + H_max``); an axis with a shorter horizon takes the target ``H_max - H_i``
periods later, from a delay line. With both horizons equal the delay lines are empty, and the
autonomous loop (gust at zero) does not depend on the assumed delay at all: the correction
``dW`` compares the measured load with the model wing's load *for the measured motion*, so no
model of the delay enters the loop; the horizon only sets which gust the aircraft sees, and
with it the error, not the stability (the error margin of :mod:`sim_core.studies.margin_map`
comes from direct runs). The delay the compensator is not told moves the stability through the
command stage's extrapolation (``extrapolation``), the axes' horizons (unequal assumed delays)
and the servo inverse (an assumed servo that is not the true one).

Without the prediction, the numerical substructure of
:func:`sim_core.loop.substructure.target_model` replaces the aircraft model. With equal wings
``dW`` vanishes and the predicted loop is as stable as free flight whatever the delay.

A delay scan (:func:`delay_scan`) sets the total delay of one axis or both; *known* when the
compensator is told each delay (the assumed platform's delays set to the true ones, its servo
kept), *unknown* when it keeps its assumption while the true delay changes. With a wrong model
or a wrong specimen the stable delays need not form one interval: the scan reports the stable
regions, each end found by bisection in whole periods. The delay margin is the end of the
region that starts at the first delay scanned.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.loop.platform_config import PlatformConfig
from sim_core.loop.substructure import target_model
from sim_core.model.assembly import (
    MEASURED_ACC,
    ROOT_LOADS,
    Parts,
    build_parts,
    numerical_substructure,
    platform_wing,
)
from sim_core.model.statespace import StateSpace, discretize
from sim_core.model.washout import heave_washout
from sim_core.run_config import RunConfig
from sim_core.structure.fit.blas_threads import single_blas_thread
from sim_core.studies.loop_stability import GROWTH_TOLERANCE, KINEMATICS, _growth, platform_model

FloatArray = np.ndarray
Axes = Literal["both", "heave", "pitch"]
AXIS_SETS: dict[str, tuple[int, ...]] = {"both": (0, 1), "heave": (0,), "pitch": (1,)}
"""Which platform axes (columns of :data:`sim_core.loop.tick.AXES`) a scan changes."""

__all__ = [
    "GROWTH_TOLERANCE",
    "LinearLoop",
    "compensated_loop",
    "compensated_loop_matrix",
    "delay_margin",
    "delay_scan",
    "spectral_radius",
    "with_delay",
    "with_delays",
]


def _wing(parts: Parts, dt: float) -> tuple[StateSpace, list[int], list[int]]:
    wing = discretize(platform_wing(parts), dt, method="foh")
    return wing, list(wing.input_index(KINEMATICS)), list(wing.output_index(ROOT_LOADS))


def target_delay_lines(periods: Sequence[int]) -> tuple[FloatArray, ...]:
    """``(A, B, C, D)`` of the delay lines on the target (6-vectors in :data:`KINEMATICS`
    order, ``2 j + axis``): axis ``i``'s position, velocity and acceleration ``periods[i]``
    periods late (``D`` passes an axis with 0 straight through)."""
    channels = [int(periods[c % 2]) for c in range(6)]
    n = sum(channels)
    a, b, c, d = np.zeros((n, n)), np.zeros((n, 6)), np.zeros((6, n)), np.zeros((6, 6))
    start = 0
    for ch, m in enumerate(channels):
        if m == 0:
            d[ch, ch] = 1.0
            continue
        b[start, ch] = 1.0  # q_1+ = u, q_j+ = q_(j-1), y = q_m
        for j in range(1, m):
            a[start + j, start + j - 1] = 1.0
        c[ch, start + m - 1] = 1.0
        start += m
    return a, b, c, d


@dataclass(frozen=True)
class _ModelSide:
    """The model side, measured kinematics ``y`` and tunnel root loads ``W`` in, target out:
    ``x+ = A x + B_y y + B_w W``, ``target = C x + D_y y + D_w W`` (gusts at zero)."""

    a: FloatArray
    b_y: FloatArray
    c: FloatArray
    d_y: FloatArray
    b_w: FloatArray
    d_w: FloatArray


def _predicted_side(parts: Parts, air: StateSpace, dt: float) -> _ModelSide:
    wing = discretize(platform_wing(parts), dt, method="foh")
    w_in, w_out = list(wing.input_index(KINEMATICS)), list(wing.output_index(ROOT_LOADS))
    corr = list(air.input_index(ROOT_LOADS))
    rows = list(air.output_index(KINEMATICS))
    nm, na = wing.n_states, air.n_states
    a = np.zeros((nm + na, nm + na))
    a[:nm, :nm] = wing.a
    a[nm:, nm:] = air.a
    # dW = W_tunnel - (C_m x_m + D_m u_m): the model-wing part enters here, the tunnel's later
    a[nm:, :nm] = -air.b[:, corr] @ wing.c[w_out]
    b_y = np.vstack([wing.b[:, w_in], -air.b[:, corr] @ wing.d[np.ix_(w_out, w_in)]])
    c = np.hstack([-air.d[np.ix_(rows, corr)] @ wing.c[w_out], air.c[rows]])
    d_y = -air.d[np.ix_(rows, corr)] @ wing.d[np.ix_(w_out, w_in)]
    d_w = air.d[np.ix_(rows, corr)]  # target per tunnel root load
    b_w = np.vstack([np.zeros((nm, 2)), air.b[:, corr]])
    return _ModelSide(a, b_y, c, d_y, b_w, d_w)


def _substructure_side(config: RunConfig, parts: Parts, dt: float) -> _ModelSide:
    washout = heave_washout(parts) if config.model.heave_washout_s else None
    sub = target_model(numerical_substructure(parts), dt, washout)
    loads, acc = list(sub.input_index(ROOT_LOADS)), list(sub.input_index(MEASURED_ACC))
    rows = list(sub.output_index(KINEMATICS))
    acc_rows = [KINEMATICS.index(n) for n in KINEMATICS[4:6]]
    b_y = np.zeros((sub.n_states, 6))
    b_y[:, acc_rows] = sub.b[:, acc]
    d_y = np.zeros((6, 6))
    d_y[:, acc_rows] = sub.d[np.ix_(rows, acc)]
    return _ModelSide(sub.a, b_y, sub.c[rows], d_y, sub.b[:, loads], sub.d[np.ix_(rows, loads)])


def _delayed(side: _ModelSide, periods: Sequence[int]) -> _ModelSide:
    """``side`` in series with :func:`target_delay_lines` of ``periods``."""
    if not any(periods):
        return side
    ad, bd, cd, dd = target_delay_lines(periods)
    n, nq = side.a.shape[0], ad.shape[0]
    a = np.zeros((n + nq, n + nq))
    a[:n, :n] = side.a
    a[n:, :n] = bd @ side.c
    a[n:, n:] = ad
    return _ModelSide(
        a,
        np.vstack([side.b_y, bd @ side.d_y]),
        np.hstack([dd @ side.c, cd]),
        dd @ side.d_y,
        np.vstack([side.b_w, bd @ side.d_w]),
        dd @ side.d_w,
    )


@dataclass(frozen=True)
class LinearLoop:
    """The linearised loop ``z+ = a z`` (gusts at zero) and the prediction's horizon per axis
    in periods (None without the prediction)."""

    a: FloatArray
    horizon_periods: FloatArray | None


def _model_side(
    config: RunConfig,
    parts: Parts,
    assumed: AssumedPlatform,
    horizon_periods: Sequence[float] | None,
) -> tuple[_ModelSide, FloatArray, FloatArray | None]:
    dt = config.loop.period_s
    comp = dataclasses.replace(config.compensation, assumed_platform=assumed)
    build = LoopBuilder(dataclasses.replace(config, compensation=comp), parts)
    k = build.command_stage().linear_map()
    prediction = build.prediction()
    if prediction is None:
        return _substructure_side(config, parts, dt), k, None
    if horizon_periods is None:
        built = np.asarray(prediction.horizons_s, dtype=float)
        horizon = np.round(np.broadcast_to(built, (2,)) / dt)
    else:
        horizon = np.round(np.asarray(horizon_periods, dtype=float).reshape(2))
        if horizon.min() < 1:
            raise ValueError(f"horizon_periods = {list(horizon_periods)}: expected >= 1 each")
    side = _predicted_side(parts, prediction.aircraft_model, dt)
    lines = [int(horizon.max() - h) for h in horizon]
    return _delayed(side, lines), k, horizon


def compensated_loop(
    config: RunConfig,
    parts: Parts,
    *,
    true_platform: PlatformConfig | None = None,
    assumed: AssumedPlatform | None = None,
    tunnel_parts: Parts | None = None,
    horizon_periods: Sequence[float] | None = None,
) -> LinearLoop:
    """The loop of the module docstring: the rig ``true_platform`` (default: the config's),
    the compensator told ``assumed`` (default: the config's assumed platform), the specimen
    ``tunnel_parts`` (default: the model's own wing), and the prediction's horizon per axis in
    periods (default: what the prediction built from ``assumed`` uses)."""
    dt = config.loop.period_s
    true_platform = true_platform or config.platform
    assumed = assumed or config.compensation.assumed(config.platform)
    side, k, horizon = _model_side(config, parts, assumed, horizon_periods)
    tunnel, t_in, t_out = _wing(tunnel_parts or parts, dt)
    plat = platform_model(true_platform, dt)
    cp = plat.c
    nt, nm, npf = tunnel.n_states, side.a.shape[0], plat.n_states
    # W = C_t x_t + D_t y, y = C_p s; target = C x_m + D_y y + D_w W; s+ = A_p s + B_p K target
    w_x, w_s = tunnel.c[t_out], tunnel.d[np.ix_(t_out, t_in)] @ cp
    tgt_t, tgt_m, tgt_s = side.d_w @ w_x, side.c, side.d_y @ cp + side.d_w @ w_s
    n = nt + nm + npf
    a = np.zeros((n, n))
    it, im, ip = slice(0, nt), slice(nt, nt + nm), slice(nt + nm, n)
    a[it, it] = tunnel.a
    a[it, ip] = tunnel.b[:, t_in] @ cp
    a[im, it] = side.b_w @ w_x
    a[im, im] = side.a
    a[im, ip] = side.b_y @ cp + side.b_w @ w_s
    bk = plat.b @ k
    a[ip, it], a[ip, im], a[ip, ip] = bk @ tgt_t, bk @ tgt_m, plat.a + bk @ tgt_s
    return LinearLoop(a, horizon)


def compensated_loop_matrix(
    config: RunConfig,
    parts: Parts,
    *,
    true_platform: PlatformConfig,
    assumed_platform: AssumedPlatform | None = None,
    tunnel_parts: Parts | None = None,
    horizon_periods: Sequence[float] | None = None,
) -> FloatArray:
    """State matrix of the loop with gusts at zero (:func:`compensated_loop`)."""
    return compensated_loop(
        config,
        parts,
        true_platform=true_platform,
        assumed=assumed_platform,
        tunnel_parts=tunnel_parts,
        horizon_periods=horizon_periods,
    ).a


def with_delays(platform: PlatformConfig, delays_s: Sequence[float | None]) -> PlatformConfig:
    """The platform with each axis's pure delay set (heave, pitch; None keeps an axis's). A
    delay below an axis's ``delay_variation_s`` takes the variation down with it (the delay
    stays >= 0): the linearised loop uses the mean delay and no variation."""
    servos = [
        servo
        if delay is None
        else dataclasses.replace(
            servo, delay_s=delay, delay_variation_s=min(servo.delay_variation_s, delay)
        )
        for servo, delay in zip(platform.servos(), delays_s, strict=True)
    ]
    return dataclasses.replace(platform, heave_servo=servos[0], pitch_servo=servos[1])


def with_delay(platform: PlatformConfig, delay_s: float) -> PlatformConfig:
    """The platform with both axes' pure delay set to ``delay_s`` (:func:`with_delays`)."""
    return with_delays(platform, (delay_s, delay_s))


def told(assumed: AssumedPlatform, platform: PlatformConfig) -> AssumedPlatform:
    """``assumed`` with each axis's delay set to ``platform``'s (the delay known: what
    identification within half a period gives), its servo model kept."""
    axes = [
        dataclasses.replace(axis, delay_s=servo.delay_s)
        for axis, servo in zip(assumed.axes(), platform.servos(), strict=True)
    ]
    return dataclasses.replace(assumed, heave=axes[0], pitch=axes[1])


def spectral_radius(
    config: RunConfig,
    parts: Parts,
    delay_s: float | Sequence[float | None],
    *,
    known: bool = True,
    tunnel_parts: Parts | None = None,
) -> float:
    """Largest |eigenvalue| of the loop with the platform's total delay ``delay_s`` (one for
    both axes, or per axis with None keeping the config's); the compensator told that delay
    (``known``) or keeping the config's assumption."""
    delays = (delay_s, delay_s) if isinstance(delay_s, int | float) else tuple(delay_s)
    true = with_delays(config.platform, delays)
    assumed = config.compensation.assumed(config.platform)
    with single_blas_thread():  # a threaded BLAS on a shared machine is slower
        a = compensated_loop_matrix(
            config,
            parts,
            true_platform=true,
            assumed_platform=told(assumed, true) if known else assumed,
            tunnel_parts=tunnel_parts,
        )
        return _growth(a, config.loop.period_s)[0]


def stable_regions(periods: Sequence[int], stable: Sequence[bool]) -> list[tuple[int, int]]:
    """The runs of consecutive stable entries of a scan as ``(first, last)`` of ``periods``
    (sorted, every period between two neighbours' boundaries decided by bisection)."""
    regions: list[tuple[int, int]] = []
    start: int | None = None
    for i, (n, ok) in enumerate(zip(periods, stable, strict=True)):
        if ok and start is None:
            start = n
        if start is not None and (not ok or i == len(periods) - 1):
            regions.append((start, n if ok else periods[i - 1]))
            start = None
    return regions


def delay_scan(
    config: RunConfig,
    parts: Parts | None = None,
    *,
    axes: Axes = "both",
    known: bool = True,
    tunnel_parts: Parts | None = None,
    max_delay_s: float = 0.1,
    coarse_step_s: float = 0.005,
    extra: bool = False,
) -> dict[str, Any]:
    """Stability over the total delay of ``axes`` (the other axis keeps the config's delay),
    or with ``extra`` over the delay added to the configured one (every delay reported is then
    the extra delay):
    a coarse scan every ``coarse_step_s`` from 0 to ``max_delay_s``, then bisection in whole
    periods between every two neighbours that differ (a stable or unstable stretch narrower
    than the coarse step between two neighbours that agree is not seen). Returns the radii
    checked, the stable regions (``[first, last]`` stable delay, s) and the delay margin: the
    last delay of the region that starts at 0 (``-period`` when 0 is unstable;
    ``max_delay_s`` when nothing scanned is unstable)."""
    parts = parts or build_parts(config)
    dt = config.loop.period_s
    step = max(1, round(coarse_step_s / dt))
    checked: dict[int, float] = {}
    scanned = AXIS_SETS[axes]
    base = [s.delay_s if extra else 0.0 for s in config.platform.servos()]

    def radius(periods: int) -> float:
        if periods not in checked:
            delays = [base[i] + periods * dt if i in scanned else None for i in range(2)]
            checked[periods] = spectral_radius(
                config, parts, delays, known=known, tunnel_parts=tunnel_parts
            )
        return checked[periods]

    def stable(periods: int) -> bool:
        return radius(periods) <= 1.0 + GROWTH_TOLERANCE

    last = round(max_delay_s / dt)
    scan = sorted({*range(0, last, step), last})
    states = [stable(n) for n in scan]
    for i in range(len(scan) - 1):
        low, high = scan[i], scan[i + 1]
        while states[i] != states[i + 1] and high - low > 1:  # the boundary between them
            mid = (low + high) // 2
            if stable(mid) == states[i]:
                low = mid
            else:
                high = mid
    periods = sorted(checked)
    flags = [checked[n] <= 1.0 + GROWTH_TOLERANCE for n in periods]
    regions = stable_regions(periods, flags)
    first_unstable = next((n for n, ok in zip(periods, flags, strict=True) if not ok), None)
    return {
        "axes": axes,
        "known_delay": known,
        "extra_delay": extra,
        "delay_s": [n * dt for n in periods],
        "spectral_radius": [checked[n] for n in periods],
        "stable_regions_s": [[lo * dt, hi * dt] for lo, hi in regions],
        "unstable_from_delay_s": None if first_unstable is None else first_unstable * dt,
        "delay_margin_s": (last if first_unstable is None else first_unstable - 1) * dt,
        "stable_over_scan": first_unstable is None,
        "scan_max_s": last * dt,
    }


def delay_margin(
    config: RunConfig,
    parts: Parts | None = None,
    *,
    known: bool = True,
    tunnel_parts: Parts | None = None,
    max_delay_s: float = 0.1,
    coarse_step_s: float = 0.005,
) -> dict[str, Any]:
    """:func:`delay_scan` of both axes (the delay margin and the stable regions)."""
    return delay_scan(
        config,
        parts,
        axes="both",
        known=known,
        tunnel_parts=tunnel_parts,
        max_delay_s=max_delay_s,
        coarse_step_s=coarse_step_s,
    )
