"""The load source stage: the simulated tunnel and balance (stage 2 of :mod:`sim_core.loop.tick`).

The platform-mounted wing (:func:`sim_core.model.assembly.platform_wing`, first-order hold at the
loop period: the physical wing sees continuous motion) is driven by the measured platform
:data:`~sim_core.loop.tick.Motion` and the gust at ``t_s``; its root loads are what the balance
measures. The balance adds a bias ``b``, seeded white noise ``n_k`` (std per component) and a
first-order low-pass ``w_k = w_(k-1) + alpha (x_k - w_(k-1))`` with
``alpha = 1 - exp(-2 pi f_c T)`` (``f_c`` the cut-off in Hz, ``T`` the loop period in s;
``alpha = 1``: no filter), ``x_k = y_k + b + n_k``. With a calibration, a tare or a fixture
(:mod:`sim_core.loop.balance`), ``x_k`` plus the fixture's inertial load is what the device's six
channels read through ``C^{-1}``, and the wrench filtered is the processing's of those readings
(calibration, tare, inertial tare); without them, ``x_k`` itself.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sim_core.aero.gusts import GustField
from sim_core.loop.balance import BalanceDevice, BalanceProcessing, processes
from sim_core.loop.tick import KernelStatus, Motion
from sim_core.model.assembly import WING_INPUTS, Parts, check_step, platform_wing
from sim_core.model.stall_stepper import cut_stepper

if TYPE_CHECKING:
    from sim_core.run_config import BalanceConfig

FloatArray = NDArray[np.float64]


class LoadSourceKernel:
    """Simulated tunnel and balance: the platform-mounted wing in the gust.

    A :class:`~sim_core.loop.tick.Stage`: ``step(t_s, motion) -> (wrench, status)`` with the
    measured platform motion (3, 2) in and the balance wrench ``[Fx, Fy, Fz, Mx, My, Mz]`` (N, N m;
    a buffer reused every step) out. :attr:`tip` holds the wing-tip heave (m) and twist (rad) of
    the last step.
    """

    def __init__(
        self, parts: Parts, gust: GustField, balance: BalanceConfig, period_s: float
    ) -> None:
        """``parts``: the specimen's (the wing in the tunnel); ``gust``: the tunnel's gust;
        ``balance``: the simulated balance; ``period_s``: the loop period."""
        self.balance = balance
        period = period_s
        check_step(parts, period)
        self._stepper = cut_stepper(parts, platform_wing, period)  # with the specimen's stall
        self._gust = gust
        self._u = np.zeros(len(WING_INPUTS))
        self.wrench = np.zeros(6)
        self.tip = np.zeros(2)
        self._raw = np.zeros(6)
        self._noise = np.zeros(6)
        self._noise_std = np.array(
            [balance.force_noise_std_n] * 3 + [balance.moment_noise_std_nm] * 3
        )
        self._bias = np.array([balance.force_bias_n] * 3 + [balance.moment_bias_nm] * 3)
        self._alpha = (
            1.0 - math.exp(-2 * math.pi * balance.cutoff_hz * period)
            if balance.cutoff_hz > 0
            else 1.0
        )
        self._rng = np.random.default_rng(balance.seed)
        self._processing = BalanceProcessing(balance) if processes(balance) else None
        self._device = BalanceDevice(balance)
        self.reset()

    def reset(self) -> None:
        """Wing at rest, balance reading its bias, noise generator restarted from its seed."""
        self._stepper.reset()
        self._rng = np.random.default_rng(self.balance.seed)
        if self._processing is not None:
            self._processing.reset()
        self.wrench[:] = self._bias
        self.tip[:] = 0.0

    def gust(self, t_s: float) -> float:
        """Vertical gust velocity (m/s) at the wing at loop time ``t_s`` (s)."""
        return self._gust.velocity(t_s)

    def step(self, t_s: float, inp: Motion) -> tuple[FloatArray, KernelStatus]:
        """One loop period at ``t_s`` (s) with the measured motion ``inp`` (3, 2); the balance
        wrench (reused buffer) and the status. A non-finite input or a diverged state repeats the
        last wrench."""
        u = self._u
        u[0:2], u[2:4], u[4:6] = inp[0], inp[1], inp[2]
        u[6] = self._gust.velocity(t_s)
        if not np.isfinite(u).all():
            return self.wrench, KernelStatus.NONFINITE_INPUT
        if not self._stepper.step(u):
            return self.wrench, KernelStatus.DIVERGED
        out = self._stepper.output
        np.copyto(self._raw, out[:6])
        self.tip[:] = out[6:8]
        self._raw += self._bias
        if self._noise_std.any():
            self._rng.standard_normal(out=self._noise)
            self._noise *= self._noise_std
            self._raw += self._noise
        if self._processing is not None:  # the device's readings, and the wrench made of them
            heave_acc, pitch_acc = float(inp[2][0]), float(inp[2][1])
            readings = self._device.readings(self._raw, heave_acc, pitch_acc)
            np.copyto(self._raw, self._processing.step(readings, heave_acc, pitch_acc))
        # First-order low-pass y += alpha (x - y); alpha = 1 is no filter.
        self.wrench += self._alpha * (self._raw - self.wrench)
        return self.wrench, KernelStatus.OK
