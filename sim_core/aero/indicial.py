r"""Indicial (step-response) functions of thin-aerofoil theory and their lag-state realisations.

Distance travelled is measured in semichords, :math:`s = U t / b` (``U`` airspeed in m/s, ``t``
time in s, ``b`` semichord in m). Both functions are R.T. Jones' two-exponential fits
(Jones 1940, NACA Report 681; Bisplinghoff, Ashley and Halfman, *Aeroelasticity*, ch. 5;
Leishman, *Principles of Helicopter Aerodynamics*, 2nd ed., ch. 8):

* Wagner, lift growth after a step change of angle of attack (downwash),
  :math:`\phi(s) = 1 - 0.165 e^{-0.0455 s} - 0.335 e^{-0.3 s}`;
* Kuessner, lift growth while the aerofoil penetrates a sharp-edged gust (s counted from the
  moment the gust front reaches the leading edge),
  :math:`\psi(s) = 1 - 0.5 e^{-0.13 s} - 0.5 e^{-s}`.

Both are of the form :math:`f(s) = 1 - \sum_j A_j e^{-b_j s}`. By Duhamel's integral the response
to an arbitrary input w(t) (m/s, a downwash or a gust velocity) is
:math:`y(t) = w(0) f(s) + \int_0^s \frac{dw}{d\sigma} f(s - \sigma) d\sigma`. Integrating by
parts and introducing one lag state per exponential (Leishman ch. 8),

.. math::

    \dot x_j = -\beta_j x_j + w, \qquad
    y = f(0)\, w + \sum_j A_j \beta_j x_j, \qquad \beta_j = b_j U / b \;\; [1/\mathrm{s}],

which is the continuous state space (A, B, C, D) = (diag(-beta), 1, (A_j beta_j), f(0)) with
states :math:`x_j` in m (m/s integrated over s). Its unit-step response is exactly f(s), and its
steady-state gain is :math:`f(\infty) = 1`. In semichord time (d/ds) the same realisation has
:math:`\beta_j = b_j`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_core.errors import ConfigError

__all__ = [
    "KUESSNER_JONES",
    "WAGNER_JONES",
    "IndicialFunction",
    "lag_state_space",
    "lag_state_space_semichords",
]

StateSpace = tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]
]


@dataclass(frozen=True)
class IndicialFunction:
    r"""Exponential indicial function :math:`f(s) = 1 - \sum_j A_j e^{-b_j s}`, s in semichords.

    Attributes
    ----------
    name
        Label used in messages and state names (``"wagner"``, ``"kuessner"``).
    amplitudes
        Coefficients :math:`A_j` (dimensionless).
    rates
        Decay rates :math:`b_j` per semichord travelled (dimensionless, > 0).
    """

    name: str
    amplitudes: tuple[float, ...]
    rates: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.amplitudes) != len(self.rates) or not self.rates:
            raise ConfigError(
                f"{self.name}: amplitudes {self.amplitudes!r} and rates {self.rates!r}: expected "
                "two non-empty tuples of equal length"
            )
        for j, rate in enumerate(self.rates):
            if not (np.isfinite(rate) and rate > 0):
                raise ConfigError(f"{self.name}.rates[{j}] = {rate!r}: expected a number > 0")

    @property
    def n_states(self) -> int:
        """Number of lag states of the realisation (one per exponential)."""
        return len(self.rates)

    @property
    def initial_value(self) -> float:
        """:math:`f(0) = 1 - \\sum_j A_j` (Wagner: 0.5, Kuessner: 0)."""
        return 1.0 - float(sum(self.amplitudes))

    def __call__(self, distance_semichords: ArrayLike) -> NDArray[np.float64]:
        """Value f(s) at distances s (semichords, s >= 0); 0 for s < 0 (before the step)."""
        s = np.asarray(distance_semichords, dtype=float)
        value = np.ones_like(s)
        for amplitude, rate in zip(self.amplitudes, self.rates, strict=True):
            value = value - amplitude * np.exp(-rate * np.maximum(s, 0.0))
        return np.where(s < 0, 0.0, value)


WAGNER_JONES = IndicialFunction("wagner", (0.165, 0.335), (0.0455, 0.3))
"""R.T. Jones' Wagner function :math:`\\phi(s) = 1 - 0.165 e^{-0.0455 s} - 0.335 e^{-0.3 s}`."""

KUESSNER_JONES = IndicialFunction("kuessner", (0.5, 0.5), (0.13, 1.0))
"""Jones' Kuessner function :math:`\\psi(s) = 1 - 0.5 e^{-0.13 s} - 0.5 e^{-s}`."""


def lag_state_space_semichords(function: IndicialFunction) -> StateSpace:
    r"""(A, B, C, D) in semichord time s whose unit-step response is ``function(s)``.

    :math:`x' = A x + B w`, :math:`y = C x + D w` with ``' = d/ds``, A = diag(-b_j), B = ones,
    C = (A_j b_j), D = f(0). Shapes (n, n), (n, 1), (1, n), (1, 1).
    """
    rates = np.asarray(function.rates, dtype=float)
    amplitudes = np.asarray(function.amplitudes, dtype=float)
    a = np.diag(-rates)
    b = np.ones((rates.size, 1))
    c = (amplitudes * rates)[np.newaxis, :]
    d = np.array([[function.initial_value]])
    return a, b, c, d


def lag_state_space(function: IndicialFunction, speed_m_s: float, semichord_m: float) -> StateSpace:
    r"""(A, B, C, D) in physical time t (s) of the lag states of one strip.

    With :math:`\beta_j = b_j U / b` (1/s): A = diag(-beta_j), B = ones, C = (A_j beta_j),
    D = f(0). The unit-step response is :math:`f(U t / b)`.

    Parameters
    ----------
    function
        Indicial function, e.g. :data:`WAGNER_JONES` or :data:`KUESSNER_JONES`.
    speed_m_s
        Airspeed U (m/s, > 0).
    semichord_m
        Semichord b (m, > 0).
    """
    _check_positive("speed_m_s", speed_m_s, "m/s")
    _check_positive("semichord_m", semichord_m, "m")
    a, b, c, d = lag_state_space_semichords(function)
    scale = speed_m_s / semichord_m
    return a * scale, b, c * scale, d


def _check_positive(name: str, value: float, unit: str) -> None:
    if not (np.isfinite(value) and value > 0):
        raise ConfigError(f"{name} = {value!r}: expected a finite number > 0 ({unit})")
