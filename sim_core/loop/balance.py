r"""The balance: what the device reads, and how the readings become the wrench.

A six-component balance does not read a wrench: its six channels read ``x``, and its
calibration matrix ``C`` (from the maker's calibration) gives the wrench ``w = C (x - x_0)``,
``x_0`` the readings' zero, taken as a **tare** at rest before the test (the mean of the first
``tare_ticks`` readings of a run, the platform at rest). Between the balance and the wing sits a
**fixture** (adapter plate, clamp) of mass ``m``, centre of mass ``x_f`` aft of the balance
reference point and pitch inertia ``I`` about it; it moves with the platform and loads the
balance with its inertia, which is not the wing's. With the platform's heave acceleration
:math:`\ddot z` and pitch acceleration :math:`\ddot\theta` its centre accelerates by
:math:`a = \ddot z - x_f\ddot\theta` (up; a point aft of the pivot goes down when the nose goes
up), and the load it applies to the balance (balance frame, :mod:`msgs_py.topics`) is

.. math:: F_z = -m\,a, \qquad M_y = -x_f F_z - I\ddot\theta = m\,x_f\,a - I\ddot\theta,

the **inertial tare** that :class:`BalanceProcessing` subtracts with the measured acceleration of
the same tick. A real balance driver does the same with its device's readings; the simulated one
(:class:`sim_core.loop.load_source.LoadSourceKernel`) makes the readings from the wing's wrench,
the fixture's load, the bias and the noise through ``C^{-1}`` (:class:`BalanceDevice`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from sim_core.run_config import BalanceConfig

FloatArray = NDArray[np.float64]
FZ, MY = 2, 4
"""Columns of the vertical force and the pitching moment in ``[Fx, Fy, Fz, Mx, My, Mz]``."""


def processes(config: BalanceConfig) -> bool:
    """Whether the balance has anything between its readings and the wrench: a calibration, a
    tare, a fixture (without, the readings are the wrench, bit for bit)."""
    return bool(
        config.calibration
        or config.tare_ticks
        or config.fixture_mass_kg
        or config.fixture_iyy_kg_m2
    )


def calibration_matrix(config: BalanceConfig) -> FloatArray:
    """``C`` (6, 6): the config's, or the identity."""
    if not config.calibration:
        return np.eye(6)
    return np.reshape(config.calibration, (6, 6))


def fixture_load(
    config: BalanceConfig, heave_acc_m_s2: float, pitch_acc_rad_s2: float
) -> FloatArray:
    """The fixture's inertial load on the balance (6,) for the platform's accelerations (module
    docstring)."""
    load = np.zeros(6)
    if config.fixture_mass_kg == 0.0 and config.fixture_iyy_kg_m2 == 0.0:
        return load
    a = heave_acc_m_s2 - config.fixture_x_m * pitch_acc_rad_s2
    load[FZ] = -config.fixture_mass_kg * a
    load[MY] = config.fixture_mass_kg * config.fixture_x_m * a - config.fixture_iyy_kg_m2 * (
        pitch_acc_rad_s2
    )
    return load


class BalanceDevice:
    """The simulated device's six channels: the load on the balance (the wing's wrench, bias and
    noise) plus the fixture's inertial load, read through ``C^{-1}`` (inverted once, here)."""

    def __init__(self, config: BalanceConfig) -> None:
        self.config = config
        self._c_inverse = np.linalg.inv(calibration_matrix(config))

    def readings(self, load: FloatArray, heave_acc: float, pitch_acc: float) -> FloatArray:
        """The readings (6,) under ``load`` (6,) with the platform's accelerations."""
        total = load + fixture_load(self.config, heave_acc, pitch_acc)
        readings: FloatArray = self._c_inverse @ total
        return readings


class BalanceProcessing:
    """Readings to wrench: ``C (x - x_0)`` less the fixture's inertial load (module docstring).
    :meth:`reset` at the start of a run restarts the tare."""

    def __init__(self, config: BalanceConfig) -> None:
        self.config = config
        self._c = calibration_matrix(config)
        self._zero = np.zeros(6)
        self._sum = np.zeros(6)
        self._taken = 0
        self.wrench = np.zeros(6)

    def reset(self) -> None:
        self._zero[:] = 0.0
        self._sum[:] = 0.0
        self._taken = 0

    @property
    def tared(self) -> bool:
        """Whether the tare is complete (or none is asked for)."""
        return self._taken >= self.config.tare_ticks

    def step(self, readings: FloatArray, heave_acc: float, pitch_acc: float) -> FloatArray:
        """The wrench (reused buffer) of one tick's ``readings`` and the platform's measured
        accelerations; while the tare is taken, the zero is the mean of the readings so far."""
        if not self.tared:
            self._sum += readings
            self._taken += 1
            np.divide(self._sum, self._taken, out=self._zero)
        np.dot(self._c, readings - self._zero, out=self.wrench)
        if self.config.fixture_tare:
            self.wrench -= fixture_load(self.config, heave_acc, pitch_acc)
        return self.wrench
