r"""Static stall of the strips' circulatory lift: the nonlinearity a linear model does not have.

A real wing's lift stops growing with the angle of attack beyond its stall. Here each strip's
circulatory lift follows its effective angle of attack :math:`\alpha_e`
(:meth:`sim_core.aero.strip.StripAeroModel.effective_angle`, the angle the lift has built up to
through the Wagner and Kuessner lags) up to the stall angle and a reduced slope beyond it. The
perturbation model is about a trimmed flight at the angle :math:`\alpha_0` (``trim_angle_rad``),
so the total angle is :math:`\alpha_0 + \alpha_e`, and with the lift curve

.. math::

    c_l(\alpha) = c_{l\alpha}\,\sigma(\alpha),\qquad
    \sigma(\alpha) = \begin{cases}
        \alpha & |\alpha| \le \alpha_s\\
        \operatorname{sign}(\alpha)\,[\alpha_s + k(|\alpha| - \alpha_s)] & |\alpha| > \alpha_s
    \end{cases}

(``k``: the post-stall slope as a fraction of :math:`c_{l\alpha}`; 0 is a flat plateau) the lift
change against the linear model is

.. math::

    \Delta L_i = L'_i\,\big[\sigma(\alpha_0 + \alpha_{e,i}) - \sigma(\alpha_0)
                  - \alpha_{e,i}\big]
              = L'_i\,\big[\sigma(\alpha_0 + \alpha_{e,i}) - (\alpha_0 + \alpha_{e,i})\big],
    \qquad L'_i = c_{l\alpha}\rho U^2 b_i\, dy_i,

(the trim is below the stall, :math:`\sigma(\alpha_0) = \alpha_0`) applied at the strip's
quarter chord, where the circulatory lift acts. Below the stall
:math:`\Delta L = 0` and the model is exactly the linear one. This is static stall: no dynamic
stall vortex, no hysteresis, no separation lag (Leishman, *Principles of Helicopter
Aerodynamics*, 2nd ed., ch. 9, for what those add); the non-circulatory (apparent-mass) loads are
unchanged.

Time stepping: :class:`sim_core.model.stall_stepper.StallStepper` closes the lift changes of an
assembled cut with stall ports (:func:`sim_core.model.assembly.platform_wing`,
:func:`~sim_core.model.assembly.free_flight`) through this law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim_core.errors import ModelError

FloatArray = NDArray[np.float64]

ALPHA_PREFIX = "alpha_e"
"""Output names of the strips' effective angles of attack: ``alpha_e1`` ... (rad)."""
LIFT_PREFIX = "stall_lift"
"""Input names of the strips' lift changes: ``stall_lift1`` ... (N)."""


@dataclass(frozen=True)
class StallLaw:
    """The lift curve of the strips beyond their stall (module doc)."""

    angle_rad: float
    """Stall angle alpha_s (rad, > 0)."""
    post_stall_slope: float = 0.0
    """Slope beyond the stall as a fraction of the linear one (0: flat plateau; < 1)."""
    trim_angle_rad: float = 0.0
    """Angle of attack of the trimmed flight the model's perturbations are about (rad)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.angle_rad) and self.angle_rad > 0):
            raise ModelError(f"stall angle = {self.angle_rad!r}: expected a number > 0 (rad)")
        if not (0.0 <= self.post_stall_slope < 1.0):
            raise ModelError(
                f"post_stall_slope = {self.post_stall_slope!r}: expected a number >= 0 and < 1"
            )
        if not abs(self.trim_angle_rad) < self.angle_rad:
            raise ModelError(
                f"trim angle {math.degrees(self.trim_angle_rad):g} deg: expected less than the "
                f"stall angle {math.degrees(self.angle_rad):g} deg in magnitude (a wing trimmed "
                "beyond its stall does not fly)"
            )

    def lift_curve(self, alpha: FloatArray) -> FloatArray:
        """sigma(alpha): the lift coefficient over c_la at total angle ``alpha`` (rad)."""
        alpha = np.asarray(alpha)
        excess = np.maximum(np.abs(alpha) - self.angle_rad, 0.0)
        return np.asarray(alpha - np.sign(alpha) * (1.0 - self.post_stall_slope) * excess)

    def lift_change(self, alpha_e: FloatArray, lift_per_rad: FloatArray) -> FloatArray:
        """Delta L (N) of strips at effective angles ``alpha_e`` (rad) with their L' (N/rad)."""
        total = self.trim_angle_rad + np.asarray(alpha_e)
        return np.asarray(lift_per_rad * (self.lift_curve(total) - total))  # sigma(trim) = trim
