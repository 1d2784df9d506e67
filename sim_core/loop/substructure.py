"""The numerical substructure stage: the rest of the aircraft (stage 3 of :mod:`~.tick`).

The model node's per-tick map (:func:`target_model`): the numerical substructure
(:func:`sim_core.model.assembly.numerical_substructure`: fuselage mass and pitch inertia, tail
aerodynamics, downwash) driven by the measured root loads, the measured platform acceleration and
the gust at the wing and at the tail, returns the heave/pitch target one loop period ahead. The
model is the config's or a saved artifact (:func:`load_substructure`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sim_core.aero.gusts import GustField
from sim_core.errors import DataError
from sim_core.loop.tick import KernelStatus, Motion
from sim_core.model.assembly import (
    ACCELERATIONS,
    GUST_TAIL,
    GUST_WING,
    MEASURED_ACC,
    MOTION,
    RATES,
    ROOT_LOADS,
    WRENCH,
    Parts,
    numerical_substructure,
)
from sim_core.model.statespace import DiscreteStepper, StateSpace, load_model, predictive_foh
from sim_core.model.washout import HeaveWashout, wash_out_heave

FloatArray = NDArray[np.float64]
SUBSTRUCTURE_KIND = "numerical_substructure"
SUBSTRUCTURE_INPUTS = (*ROOT_LOADS, *MEASURED_ACC, GUST_WING, GUST_TAIL)
SUBSTRUCTURE_OUTPUTS = (*MOTION, *RATES, *ACCELERATIONS)


def load_substructure(path: str | Path) -> StateSpace:
    """A saved (continuous) numerical-substructure artifact, checked for kind and signal names."""
    model = load_model(path, kind=SUBSTRUCTURE_KIND)
    if model.input_names != SUBSTRUCTURE_INPUTS or model.output_names != SUBSTRUCTURE_OUTPUTS:
        raise DataError(
            f"{path}: inputs {model.input_names} / outputs {model.output_names}; expected "
            f"{SUBSTRUCTURE_INPUTS} / {SUBSTRUCTURE_OUTPUTS}"
        )
    return model


def substructure_model(parts: Parts) -> StateSpace:
    """The continuous numerical substructure of ``parts`` (what an artifact stores)."""
    return numerical_substructure(parts)


def target_model(
    substructure: StateSpace, period_s: float, washout: HeaveWashout | None = None
) -> StateSpace:
    """The model node's per-tick map: the substructure's outputs one period ahead (the state the
    platform should reach at the end of the period it is about to move through), with the
    measured inputs extrapolated linearly over that period (:func:`predictive_foh`); the heave
    target washed out (:mod:`sim_core.model.washout`) if ``washout`` is given."""
    if washout is not None:
        substructure = wash_out_heave(substructure, washout)
    return predictive_foh(substructure, period_s)


SubstructureInput = tuple[FloatArray, FloatArray]
"""The model stage's input: the balance wrench ``[Fx, Fy, Fz, Mx, My, Mz]`` (N, N m) and the
measured platform acceleration (heave m/s^2, pitch rad/s^2)."""


class ModelKernel:
    """The numerical substructure: measured root loads in, heave/pitch target out.

    A :class:`~sim_core.loop.tick.Stage`: ``step(t_s, (wrench, acceleration)) -> (target,
    status)``, the target a :data:`~sim_core.loop.tick.Motion` (reused buffer): the state the
    platform should reach at ``t_s`` plus one loop period. ``state_bound`` is the largest
    magnitude a model state may reach before the step reports ``DIVERGED``.
    """

    def __init__(
        self,
        model: StateSpace,
        gust: GustField,
        period_s: float,
        *,
        tail_offset_m: float,
        washout: HeaveWashout | None = None,
        state_bound: float = 1.0e3,
    ) -> None:
        """``model``: the continuous substructure (:func:`substructure_model`, or an artifact);
        ``gust``: the gust the model is told of; ``tail_offset_m``: how far behind the wing the
        tail meets it; ``washout``: the heave washout with the test wing's load correction."""
        self.model = model
        self._tail_offset_m = tail_offset_m
        self._stepper = DiscreteStepper(target_model(self.model, period_s, washout))
        self._gust = gust
        self._u = np.zeros(len(SUBSTRUCTURE_INPUTS))
        self.target = np.zeros((3, 2))
        self._bound = state_bound
        self._wrench_index = [WRENCH.index(n) for n in ROOT_LOADS]

    def reset(self) -> None:
        """Substructure at rest, target zero."""
        self._stepper.reset()
        self.target[:] = 0.0

    @property
    def state(self) -> FloatArray:
        """The discrete model's state vector."""
        return self._stepper.state

    def step(self, t_s: float, inp: SubstructureInput) -> tuple[Motion, KernelStatus]:
        """One loop period at ``t_s`` (s) with ``inp = (wrench, acceleration)``; the target and
        the status. A non-finite input repeats the last target; a non-finite or out-of-bound
        state reports ``DIVERGED``."""
        wrench, platform_acc = inp
        u = self._u
        u[0] = wrench[self._wrench_index[0]]
        u[1] = wrench[self._wrench_index[1]]
        u[2:4] = platform_acc
        u[4] = self._gust.velocity(t_s)
        u[5] = self._gust.velocity(t_s, self._tail_offset_m)
        if not np.isfinite(u).all():
            return self.target, KernelStatus.NONFINITE_INPUT
        if not self._stepper.step(u):
            return self.target, KernelStatus.DIVERGED
        self.target.reshape(-1)[:] = self._stepper.output  # (pos, vel, acc) x (heave, pitch)
        if np.max(np.abs(self._stepper.state)) > self._bound:
            return self.target, KernelStatus.DIVERGED
        return self.target, KernelStatus.OK
