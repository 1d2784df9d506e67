"""The model stage keeps the loop's time when inputs are lost (realtime, best-effort topics).

Reference: the same stage fed every tick. A stage that loses a third of its wrenches must, at the
ticks it does get, give the same targets: a stage that stepped once per message would run a
third slow against the gust and the wing. Its input is the gust and a ramp of the balance loads,
so the interpolated input of a lost tick is exact.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim_core.hybrid.builder import LoopBuilder
from sim_core.hybrid.model_stage import MAX_CATCH_UP_S
from sim_core.run_config import load_run_config


def _stage(compensated: bool):
    config = load_run_config()
    if not compensated:
        compensation = dataclasses.replace(config.compensation, enabled=False)
        config = dataclasses.replace(config, compensation=compensation)
    return LoopBuilder(config).model(), config.loop.period_s


@pytest.mark.parametrize("compensated", [True, False])
def test_lost_ticks_are_stepped_so_the_model_keeps_the_loops_time(compensated: bool) -> None:
    every, period_s = _stage(compensated)
    lossy, _ = _stage(compensated)
    measured = np.zeros((3, 2))
    worst, peak, received = 0.0, 0.0, 0
    for k in range(1500):
        t_s = k * period_s
        wrench = np.full(6, 0.05 * t_s)  # a ramp: the interpolated input of a lost tick is exact
        reference = every.step(t_s, (wrench, measured))[0].copy()
        peak = max(peak, float(np.abs(reference[0]).max()))
        if k % 3 == 1:
            continue  # lost
        received += 1
        target = lossy.step(t_s, (wrench, measured))[0]
        worst = max(worst, float(np.abs(target[0] - reference[0]).max()))
    assert peak > 1e-4, "the gust moved the model"
    assert worst <= 1e-9 * peak, f"targets off by {worst:.3g} of a peak {peak:.3g}"
    assert lossy.lost_ticks == 1500 - received  # each lost tick is followed by a received one


def test_a_gap_beyond_the_catch_up_bound_is_stepped_only_that_far() -> None:
    stage, period_s = _stage(False)
    wrench, measured = np.zeros(6), np.zeros((3, 2))
    bound = round(MAX_CATCH_UP_S / period_s)
    stage.step(0.0, (wrench, measured))
    stage.step(3 * period_s, (wrench, measured))  # two lost
    stage.step((bound + 54) * period_s, (wrench, measured))
    assert stage.lost_ticks == 2 + bound + 50
    assert stage.kernel_steps == 3 + 2 + bound
    assert stage.longest_gap_ticks == bound + 50
    assert stage.longest_gap_at_s == pytest.approx((bound + 54) * period_s)
    values = stage.values()
    assert values["longest_gap_s"] == pytest.approx((bound + 50) * period_s)
