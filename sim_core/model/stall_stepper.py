r"""A discrete cut stepped with its strips' stall closed: the nonlinear specimen of the tunnel.

The cut (:func:`sim_core.model.assembly.platform_wing` or
:func:`~sim_core.model.assembly.free_flight` with ``stall_ports``) has one lift-change input and
one effective-angle output per strip (:mod:`sim_core.aero.stall`). With a first-order hold the
discrete outputs feel the present input (:math:`D + C\Gamma_1`), so each step solves
:math:`\alpha = \alpha^{(0)} + D_{\alpha L}\,\Delta L(\alpha)` for the effective angles by
fixed-point iteration, then advances the state with the lift changes of the converged angles. The
iteration is a contraction: :math:`D_{\alpha L}` is of the order of the step over the strips'
aerodynamic time, times the slope change, far below one at the loop's rates.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sim_core.aero.stall import ALPHA_PREFIX, LIFT_PREFIX, StallLaw
from sim_core.errors import ModelError
from sim_core.model.statespace import DiscreteStepper, StateSpace, discretize, run_steps

if TYPE_CHECKING:
    from sim_core.model.assembly import Parts

FloatArray = NDArray[np.float64]

MAX_ITERATIONS = 50
"""Most fixed-point iterations of one step."""
TOLERANCE_RAD = 1e-13
"""Convergence of the effective angles within a step (rad)."""


class StallStepper:
    """A :class:`~sim_core.model.statespace.DiscreteStepper` of a model with stall ports, the
    lift changes closed through :class:`StallLaw` (module doc).

    ``model``'s inputs are the ``n_base`` inputs of the linear model followed by one
    ``stall_lift`` per strip, its outputs the linear ones followed by one ``alpha_e`` per strip.
    ``step(u)`` takes the ``n_base`` inputs; :attr:`output`, :attr:`state`, :meth:`reset` and the
    return value are the inner stepper's. :attr:`alpha` and :attr:`lift` hold the last step's
    effective angles and lift changes.
    """

    def __init__(self, model: StateSpace, law: StallLaw, lift_per_rad: FloatArray) -> None:
        n = len(lift_per_rad)
        lifts = [i for i, name in enumerate(model.input_names) if name.startswith(LIFT_PREFIX)]
        alphas = [i for i, name in enumerate(model.output_names) if name.startswith(ALPHA_PREFIX)]
        n_base = len(model.input_names) - n
        if lifts != list(range(n_base, n_base + n)) or len(alphas) != n:
            raise ModelError(
                f"StallStepper: expected {n} {LIFT_PREFIX} inputs last and {n} {ALPHA_PREFIX} "
                f"outputs, got inputs {model.input_names} and outputs {model.output_names}"
            )
        self.law = law
        self.model = model
        self._lift_per_rad = np.asarray(lift_per_rad)
        self._inner = DiscreteStepper(model)
        self._c_alpha = np.ascontiguousarray(model.c[alphas])
        self._d_alpha_base = np.ascontiguousarray(model.d[np.ix_(alphas, range(n_base))])
        self._d_alpha_lift = np.ascontiguousarray(model.d[np.ix_(alphas, lifts)])
        self._u = np.zeros(n_base + n)
        self._n_base = n_base
        self.alpha = np.zeros(n)
        self.lift = np.zeros(n)

    @property
    def output(self) -> FloatArray:
        return self._inner.output

    @property
    def state(self) -> FloatArray:
        return self._inner.state

    def reset(self) -> None:
        self._inner.reset()
        self.alpha[:] = 0.0
        self.lift[:] = 0.0

    def step(self, u: FloatArray) -> bool:
        """One step with the linear model's inputs ``u``; False if the state diverged (or the
        stall iteration did not converge, which only a diverging state does)."""
        base = self._c_alpha @ self._inner.state + self._d_alpha_base @ u
        lift = self.lift  # warm start: the last step's
        alpha = base + self._d_alpha_lift @ lift
        for _ in range(MAX_ITERATIONS):
            lift = self.law.lift_change(alpha, self._lift_per_rad)
            updated = base + self._d_alpha_lift @ lift
            converged = bool(np.max(np.abs(updated - alpha)) <= TOLERANCE_RAD)
            alpha = updated
            if converged:
                break
        else:
            return False
        self.lift = self.law.lift_change(alpha, self._lift_per_rad)
        self.alpha = alpha
        self._u[: self._n_base] = u
        self._u[self._n_base :] = self.lift
        return self._inner.step(self._u)


def cut_stepper(
    parts: Parts, cut: Callable[..., StateSpace], period_s: float
) -> DiscreteStepper | StallStepper:
    """The stepper of ``cut`` (:func:`~sim_core.model.assembly.platform_wing` or
    :func:`~sim_core.model.assembly.free_flight`) of ``parts`` discretised with a first-order
    hold: linear, or with the strips' stall closed when ``parts`` has one. Either takes the
    linear cut's inputs and gives its outputs first (the stall's effective angles after them)."""
    if parts.stall is None:
        return DiscreteStepper(discretize(cut(parts), period_s, method="foh"))
    model = discretize(cut(parts, stall_ports=True), period_s, method="foh")
    return StallStepper(model, parts.stall, parts.aero.lift_per_rad)


def run_stepper(stepper: DiscreteStepper | StallStepper, inputs: FloatArray) -> FloatArray:
    """Outputs (n_steps, n_outputs) of ``stepper`` from rest driven by ``inputs``
    (n_steps, n_inputs of the linear cut)."""
    stepper.reset()
    return run_steps(stepper, inputs)
