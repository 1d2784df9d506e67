"""The adaptive delay estimate between samples and at its bound (issue 20's surviving mutants).

The platform here is written out in closed form, not simulated: the command is a 1-3 Hz
multisine ``c(t)`` (position and velocity exact), and the measured position at ``t_k`` is
``c(t_k - tau)`` evaluated exactly, for a delay ``tau`` that is *not* a whole number of periods.
The truth the estimate must reach is that ``tau``; the estimator's model (``x_m = g c(t - tau)``,
the command read between samples by cubic Hermite interpolation) is then exact up to the
interpolation's O(h^4) error, so the estimate settles on ``tau`` to a small fraction of a period.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.loop.compensation.adaptive import AdaptiveEstimator, AdaptiveStatus

DT = 1e-3
LINES = ((1.0, 0.01), (1.7, 0.006), (2.9, 0.004))
"""(Hz, m) of the multisine: the motion of the existing adaptive tests."""


def _command(t: float) -> tuple[float, float]:
    x = v = 0.0
    for f_hz, amplitude in LINES:
        w = 2 * math.pi * f_hz
        x += amplitude * math.sin(w * t)
        v += amplitude * w * math.cos(w * t)
    return x, v


def _adapt(
    true_delay_s: tuple[float, float],
    start_delay_s: tuple[float, float],
    *,
    seconds: float = 3.0,
    max_delay_s: float = 0.05,
) -> tuple[np.ndarray, list[AdaptiveStatus]]:
    """Delay estimates per tick and statuses; the command of tick k is c(t_k), the measured
    position c(t_k - tau) per axis (the estimator reads the command sent at this tick as the one
    of delay 0)."""
    estimator = AdaptiveEstimator(DT, start_delay_s, max_delay_s=max_delay_s)
    command, measured = np.zeros((3, 2)), np.zeros((3, 2))
    history, statuses = [], []
    for k in range(round(seconds / DT)):
        t = k * DT
        for axis in range(2):
            command[0, axis], command[1, axis] = _command(t)
            measured[0, axis] = _command(t - true_delay_s[axis])[0]
        delay, status = estimator.step(t, (command, measured))
        history.append(delay.copy())
        statuses.append(status)
    return np.array(history), statuses


def test_a_delay_between_samples_is_estimated_to_a_fraction_of_a_period() -> None:
    """12.4 ms (heave) and 7.7 ms (pitch), started at 10 ms: after 1.5 s within 0.05 ms (a
    twentieth of a period). An interpolation read the wrong way between the two samples
    (fraction s taken as 1 - s) puts the delayed command (1 - 2 s) periods off, 0.2 and 0.4 ms
    at these delays, and the estimate with it."""
    true = (0.0124, 0.0077)
    history, _ = _adapt(true, (0.010, 0.010))
    settled = history[1500:]
    for axis, name in enumerate(("heave", "pitch")):
        error = np.max(np.abs(settled[:, axis] - true[axis]))
        assert error <= 5e-5, (
            f"{name}: delay estimates {1e3 * settled[:, axis].min():.4f}.."
            f"{1e3 * settled[:, axis].max():.4f} ms after 1.5 s, expected "
            f"{1e3 * true[axis]:g} +- 0.05 ms"
        )


def test_a_delay_beyond_the_maximum_holds_the_estimate_at_the_maximum() -> None:
    """A true delay of 57.3 ms against max_delay_s = 50 ms: the estimate climbs to 50 ms and is
    held there (never beyond: the command's history is kept for 50 ms only), and the status
    says an estimate sits at its bound."""
    history, statuses = _adapt((0.0573, 0.0573), (0.045, 0.045))
    assert np.max(history) <= 0.05, f"delay estimate reached {1e3 * np.max(history):.3f} ms"
    assert np.max(history[1500:]) == 0.05, "the estimate did not reach its bound"
    assert AdaptiveStatus.AT_BOUND in statuses[1500:]


@pytest.mark.parametrize("start_s", [0.08, -0.01])
def test_an_initial_delay_outside_the_bounds_starts_at_the_bound(start_s: float) -> None:
    estimator = AdaptiveEstimator(DT, (start_s, 0.02), max_delay_s=0.05)
    assert estimator.delay_s.tolist() == [min(max(start_s, 0.0), 0.05), 0.02]
