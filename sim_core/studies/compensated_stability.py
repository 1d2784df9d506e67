"""Linear stability of the compensated hybrid loop, and its delay margin.

The loop of :func:`sim_core.studies.simulation.simulate_hybrid` with the compensation stages of
:mod:`sim_core.loop.compensation`, linearised as :mod:`sim_core.studies.loop_stability` does
(setpoints a pass-through, platform the linear model of
:func:`~sim_core.studies.loop_stability.platform_model`). With the model-side prediction the
states are the tunnel's wing, the model's wing, the model's aircraft and the platform::

    y_p = C_p s_p                              measured kinematics
    W   = C_w x_w + D_w y_p,   W^ = C_m x_m + D_m y_p,   dW = W - W^
    target = C_a x_a + D_a dW,  command = K target   (K: the command stage)

without it, the numerical substructure of
:func:`sim_core.loop.substructure.target_model` replaces the
aircraft model. The tunnel's wing may differ from the model's (``tunnel_parts``): with equal
wings ``dW`` vanishes and the predicted loop is as stable as free flight whatever the delay.

The delay margin is the largest total platform delay (whole periods) up to which every delay
scanned keeps the loop stable: *known* when the compensator is told each delay (assumed =
true, as identification within half a period gives it), *unknown* when it keeps the configured
assumption while the true delay grows.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from sim_core.config.run_config import RunConfig
from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.platform import PlatformConfig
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
from sim_core.structure.fit.blas_threads import single_blas_thread
from sim_core.studies.loop_stability import GROWTH_TOLERANCE, KINEMATICS, _growth, platform_model

FloatArray = np.ndarray


def _wing(parts: Parts, dt: float) -> tuple[StateSpace, list[int], list[int]]:
    wing = discretize(platform_wing(parts), dt, method="foh")
    return wing, list(wing.input_index(KINEMATICS)), list(wing.output_index(ROOT_LOADS))


def _blocks(config: RunConfig, parts: Parts, platform: PlatformConfig) -> tuple[Any, FloatArray]:
    """The model side as (A, B_y, C, D_y) from measured kinematics to the target, and K."""
    dt = config.loop.period_s
    build = LoopBuilder(dataclasses.replace(config, platform=platform), parts)
    k = build.command_stage().linear_map()
    wing, w_in, w_out = _wing(parts, dt)
    prediction = build.prediction()
    if prediction is not None:
        air = prediction.aircraft_model
        corr = list(air.input_index(ROOT_LOADS))
        rows = list(air.output_index(KINEMATICS))
        nm, na = wing.n_states, air.n_states
        a = np.zeros((nm + na, nm + na))
        a[:nm, :nm] = wing.a
        a[nm:, nm:] = air.a
        # dW = W_tunnel - (C_m x_m + D_m y): the model-wing part enters here, the tunnel's later
        a[nm:, :nm] = -air.b[:, corr] @ wing.c[w_out]
        b_y = np.vstack([wing.b[:, w_in], -air.b[:, corr] @ wing.d[np.ix_(w_out, w_in)]])
        c = np.hstack([-air.d[np.ix_(rows, corr)] @ wing.c[w_out], air.c[rows]])
        d_y = -air.d[np.ix_(rows, corr)] @ wing.d[np.ix_(w_out, w_in)]
        d_w = air.d[np.ix_(rows, corr)]  # target per tunnel root load
        b_w = np.vstack([np.zeros((nm, 2)), air.b[:, corr]])
        return (a, b_y, c, d_y, b_w, d_w), k
    washout = heave_washout(parts) if config.model.heave_washout_s else None
    sub = target_model(numerical_substructure(parts), dt, washout)
    loads, acc = list(sub.input_index(ROOT_LOADS)), list(sub.input_index(MEASURED_ACC))
    rows = list(sub.output_index(KINEMATICS))
    acc_rows = [KINEMATICS.index(n) for n in KINEMATICS[4:6]]
    b_y = np.zeros((sub.n_states, 6))
    b_y[:, acc_rows] = sub.b[:, acc]
    d_y = np.zeros((6, 6))
    d_y[:, acc_rows] = sub.d[np.ix_(rows, acc)]
    return (sub.a, b_y, sub.c[rows], d_y, sub.b[:, loads], sub.d[np.ix_(rows, loads)]), k


def compensated_loop_matrix(
    config: RunConfig,
    parts: Parts,
    *,
    true_platform: PlatformConfig,
    assumed_platform: PlatformConfig | None = None,
    tunnel_parts: Parts | None = None,
) -> FloatArray:
    """State matrix of the loop with gusts at zero (module docstring)."""
    dt = config.loop.period_s
    (am, bm_y, cm, dm_y, bm_w, dm_w), k = _blocks(config, parts, assumed_platform or true_platform)
    tunnel, t_in, t_out = _wing(tunnel_parts or parts, dt)
    plat = platform_model(true_platform, dt)
    cp = plat.c
    nt, nm, npf = tunnel.n_states, am.shape[0], plat.n_states
    # W = C_t x_t + D_t y, y = C_p s; target = C_m x_m + D_my y + D_mw W; s+ = A_p s + B_p K target
    w_x, w_s = tunnel.c[t_out], tunnel.d[np.ix_(t_out, t_in)] @ cp
    tgt_t, tgt_m, tgt_s = dm_w @ w_x, cm, dm_y @ cp + dm_w @ w_s
    n = nt + nm + npf
    a = np.zeros((n, n))
    it, im, ip = slice(0, nt), slice(nt, nt + nm), slice(nt + nm, n)
    a[it, it] = tunnel.a
    a[it, ip] = tunnel.b[:, t_in] @ cp
    a[im, it] = bm_w @ w_x
    a[im, im] = am
    a[im, ip] = bm_y @ cp + bm_w @ w_s
    bk = plat.b @ k
    a[ip, it], a[ip, im], a[ip, ip] = bk @ tgt_t, bk @ tgt_m, plat.a + bk @ tgt_s
    return a


def with_delay(platform: PlatformConfig, delay_s: float) -> PlatformConfig:
    """The platform with both axes' pure delay set to ``delay_s``."""
    return dataclasses.replace(
        platform,
        heave_servo=dataclasses.replace(platform.heave_servo, delay_s=delay_s),
        pitch_servo=dataclasses.replace(platform.pitch_servo, delay_s=delay_s),
    )


def spectral_radius(
    config: RunConfig,
    parts: Parts,
    delay_s: float,
    *,
    known: bool = True,
    tunnel_parts: Parts | None = None,
) -> float:
    """Largest |eigenvalue| of the loop with a total platform delay ``delay_s`` on both axes;
    the compensator told that delay (``known``) or keeping the config's assumption."""
    true = with_delay(config.platform, delay_s)
    with single_blas_thread():  # a threaded BLAS on a shared machine is slower
        a = compensated_loop_matrix(
            config,
            parts,
            true_platform=true,
            assumed_platform=true if known else None,
            tunnel_parts=tunnel_parts,
        )
        return _growth(a, config.loop.period_s)[0]


def delay_margin(
    config: RunConfig,
    parts: Parts | None = None,
    *,
    known: bool = True,
    tunnel_parts: Parts | None = None,
    max_delay_s: float = 0.1,
    coarse_step_s: float = 0.005,
) -> dict[str, Any]:
    """The delay margin (module docstring): a coarse scan every ``coarse_step_s`` up to
    ``max_delay_s``, then bisection in whole periods between the last stable and the first
    unstable delay. ``delay_margin_s`` is ``max_delay_s`` when nothing scanned is unstable."""
    parts = parts or build_parts(config)
    dt = config.loop.period_s
    step = max(1, round(coarse_step_s / dt))
    checked: dict[int, float] = {}

    def unstable(periods: int) -> bool:
        if periods not in checked:
            checked[periods] = spectral_radius(
                config, parts, periods * dt, known=known, tunnel_parts=tunnel_parts
            )
        return checked[periods] > 1.0 + GROWTH_TOLERANCE

    last = round(max_delay_s / dt)
    scan = [*range(0, last, step), last]
    first = next((n for n in scan if unstable(n)), None)
    if first is not None:
        low = scan[scan.index(first) - 1] if first > 0 else -1
        while first - low > 1:  # low stable (or -1), first unstable
            mid = (low + first) // 2
            if unstable(mid):
                first = mid
            else:
                low = mid
    periods = sorted(checked)
    return {
        "known_delay": known,
        "delay_s": [n * dt for n in periods],
        "spectral_radius": [checked[n] for n in periods],
        "unstable_from_delay_s": None if first is None else first * dt,
        "delay_margin_s": (last if first is None else first - 1) * dt,
        "stable_over_scan": first is None,
    }
