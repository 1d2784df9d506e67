"""Model-side prediction: the numerical substructure runs the platform's delay ahead.

A Smith predictor for the hybrid loop (the model-based compensation of real-time hybrid
simulation that carries a model of the physical substructure). The model node keeps

- the free-flying aircraft of :func:`sim_core.model.assembly.free_flight` (its own model of the
  wing, the rest of the aircraft and the tail), FOH-discretised at the loop period, running
  ``H = (n + 1) period_s`` ahead of the loop time, with ``n`` the larger axis's assumed delay in
  periods (the one period more is the tick's own measure-then-act step, see
  :mod:`sim_core.loop.tick`); an axis whose own delay ``n_a`` is shorter takes the target the
  model gave ``n - n_a`` ticks earlier, for ``t + (n_a + 1) period_s``, so that each axis arrives
  on time through its own delay; it is
  driven by the gust at ``t + H`` (the gust a tunnel's gust generator is commanded to make is
  known in advance) and by the load correction below; its root heave and pitch (with rates and
  accelerations) at ``t + H`` are the target, which the platform realises ``H`` later, so the
  real wing moves on time;
- the platform-mounted wing of :func:`sim_core.model.assembly.platform_wing`, driven by the
  *measured* platform motion and the gust at ``t``: the root loads the model expects the
  balance to read now. The difference ``dW = W_measured - W_expected`` (force F_z and moment M_y)
  is what the real wing does that the model does not; it enters the aircraft model as a load on
  the rest of the aircraft at the root.

With a wing equal to its model ``dW`` vanishes and the hybrid run is the free-flight run
whatever the delay; with a real wing the measured difference closes the loop through the delay,
with a loop gain of the size of the model error instead of the wing's whole mass (the
added-mass problem). The inertial correction of :class:`sim_core.loop.substructure.ModelKernel` is
implicit: both loads are those of the motion the balance sampled.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from sim_core.aero.gusts import GustField
from sim_core.errors import ConfigError
from sim_core.loop.tick import FloatArray, Motion
from sim_core.model.assembly import (
    ACCELERATIONS,
    GUST_TAIL,
    GUST_WING,
    MOTION,
    RATES,
    ROOT_LOADS,
    WRENCH,
    Parts,
    free_flight,
    platform_wing,
)
from sim_core.model.statespace import FLUSH_PERIOD, StateSpace, discretize, flush_tiny
from sim_core.model.washout import wash_out_heave_outputs

TARGET = (*MOTION, *RATES, *ACCELERATIONS)
WING_INPUTS = (*TARGET, GUST_WING)
"""Inputs of the platform wing: the measured motion as a flattened (3, 2) motion, the gust."""


class PredictionStatus(enum.IntEnum):
    OK = 0
    NONFINITE_INPUT = 1
    """An input was NaN or infinite; the state was kept and the last target repeated."""
    DIVERGED = 2
    """A state became non-finite or left its bound."""


class PredictiveModel:
    """Wrench and measured motion in, heave/pitch target ``H`` ahead out; a
    :class:`sim_core.loop.tick.Stage` with input ``(wrench (6,), measured motion (3, 2))``.

    The two models are stepped as one block system, ``z <- M z`` (:func:`fused_step_matrix`),
    between two preallocated buffers: one matrix-vector product per tick and nothing allocated
    (one BLAS call beats row blocks that skip the zero block of the wing's rows, measured)."""

    def __init__(
        self,
        parts: Parts,
        gust: GustField,
        period_s: float,
        delay_periods: tuple[int, int],
        *,
        heave_washout_s: float = 0.0,
        state_bound: float = 1.0e3,
    ) -> None:
        """``parts``: the model's own wing and aircraft; ``gust``: the gust the tunnel is
        commanded to make; ``delay_periods``: the assumed delay of each axis (heave, pitch) in
        loop periods; ``heave_washout_s``: the washout's time constant (0: none)."""
        delays = tuple(int(d) for d in delay_periods)
        if len(delays) != 2 or min(delays) < 0:
            raise ConfigError(f"assumed delay = {delay_periods} periods: expected >= 0 per axis")
        dt = period_s
        longest = max(delays)
        self.delay_periods = delays
        self.horizon_s = (longest + 1) * dt
        """How far ahead the aircraft model runs: the larger axis's delay plus one period."""
        self.horizons_s = tuple((d + 1) * dt for d in delays)
        """Each axis's horizon (heave, pitch)."""
        self._lags = [longest - d for d in delays]  # ticks an axis's target waits
        self._history = np.zeros((max(self._lags) + 1, 3, 2))  # the last targets, a ring
        self._shifted = np.zeros((3, 2))
        aircraft = free_flight(parts, root_load_inputs=True)
        if heave_washout_s > 0:
            aircraft = wash_out_heave_outputs(aircraft, heave_washout_s)
        aircraft = discretize(aircraft, dt, method="foh")
        self.aircraft_model = aircraft
        """The discrete aircraft model (inputs: gusts, then the root-load correction)."""
        wing = discretize(platform_wing(parts), dt, method="foh")
        self.wing_model = wing
        """The discrete platform-mounted wing the balance is compared with."""
        self._gust = gust
        self._tail_offset_m = float(parts.tail.gust_offset_m)
        self._bound = state_bound
        n_a, n_s = aircraft.n_states, aircraft.n_states + wing.n_states
        self._air = slice(OUTPUTS, OUTPUTS + n_a)
        self._wing = slice(OUTPUTS + n_a, OUTPUTS + n_s)
        self._states = slice(OUTPUTS, OUTPUTS + n_s)
        i = self._in = OUTPUTS + n_s  # measured (6), gust now, gusts at t + H (2), wrench (6)
        matrix = fused_step_matrix(aircraft, wing)
        self._buffers = (np.zeros(matrix.shape[1]), np.zeros(matrix.shape[1]))
        self._matrix = np.ascontiguousarray(matrix)
        self._outs = tuple(z[: matrix.shape[0]] for z in self._buffers)
        self._targets = tuple(z[:6].reshape(3, 2) for z in self._buffers)
        self._measured = tuple(z[i : i + 6].reshape(3, 2) for z in self._buffers)
        self._wrench = tuple(z[i + 9 : i + 15] for z in self._buffers)
        self._input_views = tuple(z[i:] for z in self._buffers)
        self._state_views = tuple(z[self._states] for z in self._buffers)
        self._abs = np.zeros(n_s)
        self._tiny = np.zeros(n_s, dtype=bool)
        self._current = 0
        self._ticks = 0

    @property
    def target(self) -> Motion:
        """The last target (3, 2) of the aircraft model, ``H`` ahead (both axes): a view into a
        buffer the next step reuses."""
        return self._targets[self._current]

    @property
    def load_correction(self) -> FloatArray:
        """Measured minus expected root F_z and M_y of the last step (N, N m)."""
        return self._buffers[self._current][LOAD_SLOTS]

    @property
    def state(self) -> FloatArray:
        """The aircraft model's state (what a divergence watchdog looks at)."""
        return self._buffers[self._current][self._air]

    @property
    def wing_state(self) -> FloatArray:
        """The platform-mounted wing's state."""
        return self._buffers[self._current][self._wing]

    def reset(self) -> None:
        for z in self._buffers:
            z[:] = 0.0
        self._history[:] = 0.0
        self._shifted[:] = 0.0
        self._current = 0
        self._ticks = 0

    def _per_axis(self, target: Motion) -> Motion:
        """The target of each axis for its own horizon: the model's target of ``lag`` ticks
        ago for an axis whose delay is ``lag`` periods shorter than the longest (module
        docstring); the model's own target when both axes have one delay."""
        history = self._history
        size = history.shape[0]
        if size == 1:
            return target
        k = self._ticks
        history[k % size] = target
        out = self._shifted
        for axis, lag in enumerate(self._lags):
            out[:, axis] = history[(k - lag) % size, :, axis]
        return out

    def step(
        self, t_s: float, inp: tuple[FloatArray, Motion]
    ) -> tuple[FloatArray, PredictionStatus]:
        wrench, measured = inp
        k = self._current
        z = self._buffers[k]
        self._measured[k][...] = measured
        self._wrench[k][...] = wrench
        gust = self._gust
        ahead = t_s + self.horizon_s
        i = self._in
        z[i + 6] = gust.velocity(t_s)
        z[i + 7] = gust.velocity(ahead)
        z[i + 8] = gust.velocity(ahead, self._tail_offset_m)
        u = self._input_views[k]
        # a sum of squares is finite only if every term is; an overflow takes the exact check
        if not math.isfinite(u.dot(u)) and not np.isfinite(u).all():
            return self._repeated(k), PredictionStatus.NONFINITE_INPUT
        np.dot(self._matrix, z, out=self._outs[1 - k])
        x = self._state_views[1 - k]
        # |x|_max <= |x|_2: below the bound squared, every state is finite and within the bound
        if not x.dot(x) <= self._bound * self._bound:
            return self._checked(k)
        self._current = 1 - k
        self._ticks += 1
        if self._ticks % FLUSH_PERIOD == 0:
            flush_tiny(x, self._abs, self._tiny)
        return self._per_axis(self._targets[1 - k]), PredictionStatus.OK

    def _checked(self, k: int) -> tuple[FloatArray, PredictionStatus]:
        """The step of tick ``k``'s buffer computed into the other, its states large or not
        finite: what two separate steppers would have kept (the wing steps first; a model whose
        new state is not finite keeps its old one)."""
        z, new = self._buffers[k], self._buffers[1 - k]
        air, wing = self._air, self._wing
        if not np.isfinite(new[wing]).all():
            return self._repeated(k), PredictionStatus.DIVERGED
        if not np.isfinite(new[air]).all():
            z[wing] = new[wing]
            z[LOAD_SLOTS] = new[LOAD_SLOTS]
            return self._repeated(k), PredictionStatus.DIVERGED
        self._current = 1 - k
        self._ticks += 1
        target = self._per_axis(self._targets[1 - k])
        if np.max(np.abs(new[air])) > self._bound:
            return target, PredictionStatus.DIVERGED
        return target, PredictionStatus.OK

    def _repeated(self, k: int) -> Motion:
        """The last target again (a step that could not be taken)."""
        return self._targets[k] if self._history.shape[0] == 1 else self._shifted


LOAD_SLOTS = slice(len(TARGET), len(TARGET) + len(ROOT_LOADS))
OUTPUTS = LOAD_SLOTS.stop
"""Slots at the head of the fused vector: the target (6) and the load correction (2)."""


def fused_step_matrix(aircraft: StateSpace, wing: StateSpace) -> FloatArray:
    r"""The tick of the two discrete models as one matrix ``M``: ``z^+ = M z`` with
    ``z = (r, dW, x_a, x_w, u_m, w_0, w_H, w_H^tail, W)``.

    ``r`` the target (rows :data:`TARGET`) and ``dW`` the load correction of the tick (outputs:
    zero columns), ``x_a``, ``x_w`` the aircraft's and the platform
    wing's states, ``u_m`` the measured motion (6, the wing's first inputs), ``w_0`` the gust now
    (the wing's last input), ``w_H``, ``w_H^tail`` the gusts at ``t + H`` on the wing and the
    tail, ``W`` the wrench (6).
    The rows stop after ``x_w`` (the inputs are written each tick). With the wing's expected root
    loads ``e = C_L x_w + D_L u_w`` (rows :data:`ROOT_LOADS`), the correction ``dW = S W - e``
    (``S`` picks F_z and M_y of the wrench) and the aircraft's input ``u_a = (w_H, w_H^tail,
    dW)``::

        x_w^+ = A_w x_w + B_w u_w
        x_a^+ = A_a x_a + B_a u_a,     r = C_T x_a + D_T u_a

    are linear in ``z``; ``M`` holds them with ``dW`` substituted. Equal, up to rounding, to
    stepping the wing, forming ``dW`` and stepping the aircraft (two
    :class:`~sim_core.model.statespace.DiscreteStepper` steps).
    """
    for model, expected in ((aircraft, (GUST_WING, GUST_TAIL, *ROOT_LOADS)), (wing, WING_INPUTS)):
        if model.input_names != expected:
            raise ConfigError(f"model inputs {model.input_names}: expected {expected}")
    n_a, n_w = aircraft.n_states, wing.n_states
    air = slice(OUTPUTS, OUTPUTS + n_a)
    states_w = slice(OUTPUTS + n_a, OUTPUTS + n_a + n_w)
    meas = OUTPUTS + n_a + n_w  # input columns
    gusts, wrench = meas + 6, meas + 9
    n_rows, n_cols = meas, meas + 15
    load_rows = wing.output_index(ROOT_LOADS)
    c_l, d_l = wing.c[load_rows], wing.d[load_rows]  # (2, n_w), (2, 7)
    pick = np.zeros((2, 6))
    for row, name in enumerate(ROOT_LOADS):
        pick[row, WRENCH.index(name)] = 1.0
    # dW = [-C_L, -D_L, S] [x_w; u_w; W] as a row block over z
    correction = np.zeros((2, n_cols))
    correction[:, states_w] = -c_l
    correction[:, meas : meas + 6] = -d_l[:, :6]
    correction[:, gusts] = -d_l[:, 6]
    correction[:, wrench : wrench + 6] = pick
    target_rows = aircraft.output_index(TARGET)
    m = np.zeros((n_rows, n_cols))
    for rows, on_state, on_input in (
        (slice(0, len(TARGET)), aircraft.c[target_rows], aircraft.d[target_rows]),
        (air, aircraft.a, aircraft.b),
    ):
        m[rows, air] = on_state
        m[rows, gusts + 1] = on_input[:, 0]
        m[rows, gusts + 2] = on_input[:, 1]
        m[rows] += on_input[:, 2:4] @ correction
    m[LOAD_SLOTS] = correction
    m[states_w, states_w] = wing.a
    m[states_w, meas : meas + 6] = wing.b[:, :6]
    m[states_w, gusts] = wing.b[:, 6]
    return m
