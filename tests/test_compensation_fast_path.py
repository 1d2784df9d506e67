"""The fast per-tick paths of the compensation against straightforward reference implementations.

The model-side prediction steps its two models as one block system (one matrix-vector product);
the reference below is the textbook form it replaced: the platform wing and the aircraft as two
``x <- A x + B u, y = C x + D u`` steppers, the load correction formed in between. Both run in the
same closed loop (the tunnel's wing as built, so the correction is not zero) and must agree to
1e-9 of each signal's peak at every tick.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim_core.aero.gusts import GustField
from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.compensation.prediction import PredictionStatus, PredictiveModel
from sim_core.loop.platform_config import PlatformConfig
from sim_core.model.assembly import ROOT_LOADS, WRENCH, build_parts
from sim_core.model.statespace import DiscreteStepper
from sim_core.run_config import RunConfig, load_run_config
from sim_core.studies.compensation_table import tunnel_parts
from sim_core.studies.hybrid_loop import HybridLoop

RTOL = 1e-9
TARGET_NAMES = ("heave_m", "pitch_rad", "heave_rate_m_s", "pitch_rate_rad_s")
TARGET_NAMES += ("heave_acc_m_s2", "pitch_acc_rad_s2")


class ReferencePrediction:
    """The model-side prediction written out step by step (module docstring of
    :mod:`sim_core.loop.compensation.prediction`), on the fast path's own discrete models."""

    def __init__(self, fast: PredictiveModel, config: RunConfig, tail_offset_m: float) -> None:
        self.aircraft = DiscreteStepper(fast.aircraft_model)
        self.wing = DiscreteStepper(fast.wing_model)
        self.gust = GustField(config.gust, config.flight.speed_m_s)
        self.horizon_s = fast.horizon_s
        self.tail_offset_m = tail_offset_m
        self.loads = fast.wing_model.output_index(ROOT_LOADS)
        self.picks = [WRENCH.index(name) for name in ROOT_LOADS]
        self.rows = fast.aircraft_model.output_index(TARGET_NAMES)
        self.target = np.zeros((3, 2))
        self.load_correction = np.zeros(2)  # what the fidelity estimator reads

    def reset(self) -> None:
        self.aircraft.reset()
        self.wing.reset()
        self.target[:] = 0.0

    def step(self, t_s: float, inp: tuple[np.ndarray, np.ndarray]):
        wrench, measured = inp
        u_wing = np.append(measured.reshape(-1), self.gust.velocity(t_s))
        assert self.wing.step(u_wing)
        pairs = zip(self.picks, self.loads, strict=True)
        correction = [wrench[m] - self.wing.output[e] for m, e in pairs]
        self.load_correction[:] = correction
        ahead = t_s + self.horizon_s
        gusts = [self.gust.velocity(ahead), self.gust.velocity(ahead, self.tail_offset_m)]
        assert self.aircraft.step(np.array(gusts + correction))
        self.target.reshape(-1)[:] = self.aircraft.output[self.rows]
        return self.target, PredictionStatus.OK


def _prediction(config: RunConfig, delay_periods: int) -> PredictiveModel:
    build = LoopBuilder(config)
    delays = (delay_periods, delay_periods)
    return PredictiveModel(build.parts, build.gust(), build.period_s, delays)


def _run(config: RunConfig, reference: bool) -> dict[str, np.ndarray]:
    parts = build_parts(config)
    loop = HybridLoop(config, parts, tunnel_parts=tunnel_parts(config))
    fast = loop.model.kernel
    assert isinstance(fast, PredictiveModel)
    if reference:
        tail = float(parts.tail.gust_offset_m)
        loop.model.kernel = ReferencePrediction(fast, config, tail)  # type: ignore[assignment]
    n = round(config.loop.duration_s / config.loop.period_s)
    out = {name: np.zeros((n, 2)) for name in ("target", "measured", "command")}
    for k in range(n):
        out["command"][k] = loop.tick(k * config.loop.period_s)[0]
        out["target"][k] = loop.target[0]
        out["measured"][k] = loop.measured[0]
    assert loop.first_fault is None
    return out


@pytest.mark.parametrize("preset", ["default", "servo_hydraulic"])
def test_fused_prediction_equals_the_two_steppers_in_the_closed_loop(preset: str) -> None:
    config = dataclasses.replace(load_run_config(), platform=PlatformConfig.preset(preset))
    if preset == "servo_hydraulic":
        assert LoopBuilder(config).delay_periods() == (12, 12)  # 12 ms, as stated
    fast, slow = _run(config, reference=False), _run(config, reference=True)
    for name in fast:
        scale = np.max(np.abs(slow[name]), axis=0)
        error = np.max(np.abs(fast[name] - slow[name]), axis=0)
        assert np.all(scale > 0), name
        assert np.all(error <= RTOL * scale), f"{name}: {error / scale} of the peak, > {RTOL}"


def test_prediction_states_never_reach_subnormal_numbers() -> None:
    """After the gust its aerodynamic lags decay towards zero; stepped as they are they reach
    subnormal numbers (below 2.2e-308), whose arithmetic costs a hundred times more. The fast
    path flushes them to zero instead."""
    config = load_run_config()
    model = _prediction(config, 12)
    wrench, measured = np.zeros(6), np.zeros((3, 2))
    tiny = np.finfo(float).tiny
    for k in range(12000):  # the gust is over after 0.3 s
        _, status = model.step(k * config.loop.period_s, (wrench, measured))
        assert status == PredictionStatus.OK
        for name, state in (("aircraft", model.state), ("wing", model.wing_state)):
            sub = (state != 0.0) & (np.abs(state) < tiny)
            assert not sub.any(), f"{name} state subnormal at tick {k}: {state[sub]}"


@pytest.mark.parametrize("where", ["wrench_x", "wrench_my", "measured_acc"])
def test_a_nonfinite_input_keeps_the_state(where: str) -> None:
    """A NaN anywhere in the inputs (also a wrench component the model does not use) is reported
    and the tick skipped: afterwards the model equals one that never saw that tick."""
    config = load_run_config()
    hit, clean = _prediction(config, 5), _prediction(config, 5)
    rng = np.random.default_rng(3)
    for k in range(120):
        t = 0.18 + k * config.loop.period_s  # inside the gust
        wrench, measured = rng.normal(0, 1e-2, 6), rng.normal(0, 1e-3, (3, 2))
        if k == 60:
            bad_wrench, bad_measured = wrench.copy(), measured.copy()
            if where == "measured_acc":
                bad_measured[2, 1] = np.inf
            else:
                bad_wrench[0 if where == "wrench_x" else 4] = np.nan
            before = hit.target.copy()
            target, status = hit.step(t, (bad_wrench, bad_measured))
            assert status == PredictionStatus.NONFINITE_INPUT
            assert np.array_equal(target, before)
            continue
        a, _ = hit.step(t, (wrench, measured))
        b, _ = clean.step(t, (wrench, measured))
        assert np.array_equal(a, b), k
    assert np.array_equal(hit.state, clean.state)
