"""The pre-test of specimen identification: the wing on the platform driven by a multisine, wind
off and then wind on, and the frequency response of its root loads measured from the record.

The excitation is platform identification's (:mod:`sim_core.studies.multisine`: each axis in
turn, a periodic multisine inside a reduced envelope). What is recorded is what a real test has:
the platform's measured state ``measured[k]`` at ``t_k`` and the balance wrench ``wrench[k]``
of the same tick (the load source steps on the measured state, as in a run), with the command
``command[k]``. Offline (:func:`record_pretest`) the simulated tunnel records it: the simulated
platform (the run config's ``platform``) and the load source kernel of the run config
(``LoopBuilder(config).load_source()``: the specimen, the balance), the gust off; wind off is the
specimen in still air (:func:`sim_core.hybrid.specimen.still_air`). A recorded run (a bag's
``/platform/measured`` and ``/balance/wrench`` arrays) makes the same :class:`LoadRecord`.

For each axis, over its analysed periods, the DFT of one period of the measured position ``X``
and of each root load ``W`` give ``H_p = W_p / X_p`` at the excited lines for every period ``p``;
their mean is the measured response ``H`` and their scatter its standard error ``sigma``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim_core.errors import RecordError
from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.simulated_platform import Platform
from sim_core.loop.tick import AXES
from sim_core.model.assembly import WRENCH, build_parts
from sim_core.run_config import RunConfig, with_changes
from sim_core.studies.identify import MIN_SNR, Record, check_record, record_offline
from sim_core.studies.multisine import AxisSegment, Excitation
from sim_core.studies.specimen_model import LOADS

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

MAX_SETTLE_PERIODS = 20
LOAD_COLUMNS = tuple(WRENCH.index(name) for name in LOADS)
"""Columns of :data:`LOADS` in the balance wrench ``[Fx, Fy, Fz, Mx, My, Mz]``."""


@dataclass(frozen=True)
class LoadRecord:
    """One pre-test record: the platform's (command, measured motion, stamps) and the balance
    wrench of every measured tick, at one wind condition."""

    motion: Record
    wrench: FloatArray
    """(n + 1, 6): the balance wrench at ``t_k``, ``[Fx, Fy, Fz, Mx, My, Mz]`` (N, N m)."""
    speed_m_s: float
    """The tunnel's airspeed: 0 wind off."""

    @property
    def wind_on(self) -> bool:
        return self.speed_m_s > 0


@dataclass(frozen=True)
class MeasuredResponse:
    """The root loads' response to each axis's motion at the excited lines."""

    frequencies_hz: FloatArray
    response: ComplexArray
    """(2, n_lines, 3): per axis (heave per m, pitch per rad), :data:`LOADS`."""
    noise: FloatArray
    """(2, n_lines, 3): standard error of ``response``."""
    motion: ComplexArray
    """(2, n_lines): the mean measured position line amplitudes of each axis."""
    motion_ratios: ComplexArray
    """(2, n_lines, 2): per axis the measured velocity and acceleration over the measured
    position at each line, ``j omega`` and ``-omega^2`` for a consistent state (the wing is
    driven by all three; a simulated platform's acceleration may differ from its position's by
    a fraction of a per cent)."""

    def snr(self) -> FloatArray:
        """(2, 3): median ``|H| / sigma`` per axis and load."""
        ratio = np.abs(self.response) / np.maximum(self.noise, 1e-300)
        return np.asarray(np.median(ratio, axis=1), dtype=np.float64)


def pretest_config(config: RunConfig) -> RunConfig:
    """``config`` without its gust: nothing but the platform moves the wing in the pre-test."""
    return with_changes(config, gust={"kind": "one_minus_cosine", "amplitude_m_s": 0.0})


def settle_periods(config: RunConfig, f_min_hz: float, decays: float = 5.0) -> int:
    """Periods of ``1 / f_min_hz`` before the analysed ones for the wind-off transient of the
    model's first mode (``1 / (zeta omega_1)``) to decay ``decays`` times (e^-5: 0.7 %), at most
    20: the raised-cosine fade-in leaves the lightly damped wing ringing."""
    parts = build_parts(config)
    omega = 2 * math.pi * float(parts.modes.frequencies_hz[0])
    zeta = config.structure.damping_ratio
    if zeta <= 0:
        return MAX_SETTLE_PERIODS
    return min(MAX_SETTLE_PERIODS, max(1, math.ceil(decays * f_min_hz / (zeta * omega))))


def record_pretest(config: RunConfig, excitation: Excitation, *, wind_on: bool) -> LoadRecord:
    """The simulated tunnel's pre-test record at one wind condition (module docstring): the
    config's platform driven by the excitation, the load source stepped on its measured state."""
    period_s = config.loop.period_s
    motion = record_offline(Platform(config.platform, period_s), excitation)
    quiet = pretest_config(config)
    load = LoopBuilder(quiet).load_source(wind_off=not wind_on)
    load.reset()
    wrench = np.zeros((motion.measured.shape[0], 6))
    for k, state in enumerate(motion.measured):
        out, _ = load.step(k * period_s, state)
        wrench[k] = out
    speed = config.flight.speed_m_s if wind_on else 0.0
    return LoadRecord(motion, wrench, speed)


def check_load_record(
    record: LoadRecord, excitation: Excitation, limits: tuple[AxisLimits, AxisLimits]
) -> None:
    """Refuse a record that cannot be analysed (:class:`RecordError` with the reason): the
    platform's checks (:func:`sim_core.studies.identify.check_record`), then the balance's."""
    check_record(record.motion, excitation, limits)
    need = excitation.segments[-1].analysed_stop + 1
    if record.wrench.shape[0] < need:
        raise RecordError(
            f"balance record of {record.wrench.shape[0]} ticks: expected at least {need} to "
            "cover the analysed periods (one wrench per measured state)"
        )
    bad = ~np.isfinite(record.wrench[:need]).all(axis=1)
    if bad.any():
        raise RecordError(f"non-finite balance wrench at tick {int(np.argmax(bad))}")


def measured_response(
    record: LoadRecord, excitation: Excitation, min_snr: float = MIN_SNR
) -> MeasuredResponse:
    """The measured response of the root loads to each axis (module docstring), refusing an
    axis that did not move or loads that do not stand above their noise."""
    responses, noises, motions, ratios = [], [], [], []
    for segment in excitation.segments:
        h, sigma, x, ratio = _segment_response(record, segment)
        name = AXES[segment.axis]
        snr = np.median(np.abs(h) / np.maximum(sigma, 1e-300), axis=0)
        for load, value in zip(LOADS, snr, strict=True):
            if value < min_snr:
                raise RecordError(
                    f"{name}: no {load} response above the balance noise (median |H| / sigma = "
                    f"{value:.1f}, expected >= {min_snr:g}): is the balance connected and the "
                    "platform moving? Raise --envelope or --periods"
                )
        responses.append(h)
        noises.append(sigma)
        motions.append(x)
        ratios.append(ratio)
    return MeasuredResponse(
        excitation.frequencies_hz,
        np.stack(responses),
        np.stack(noises),
        np.stack(motions),
        np.stack(ratios),
    )


def _segment_response(
    record: LoadRecord, segment: AxisSegment
) -> tuple[ComplexArray, FloatArray, ComplexArray, ComplexArray]:
    n, p = segment.samples_per_period, segment.n_periods
    a = segment.analysed_start
    state = record.motion.measured[a : a + n * p, :, segment.axis]  # (n p, 3): x, v, a
    motion = np.fft.rfft(state.T.reshape(3, p, n), axis=2)[:, :, segment.line_bins]
    x = motion[0]
    if np.any(np.abs(x) == 0):
        raise RecordError(f"{AXES[segment.axis]}: the platform did not move at the excited lines")
    loads = record.wrench[a : a + n * p][:, LOAD_COLUMNS].T.reshape(len(LOADS), p, n)
    w = np.fft.rfft(loads, axis=2)[:, :, segment.line_bins]
    per_period = w / x[None]
    mean = per_period.mean(axis=1)
    variance = np.sum(np.abs(per_period - mean[:, None]) ** 2, axis=1) / (p - 1)
    sigma = np.sqrt(variance / p)
    ratios = (motion[1:].sum(axis=1) / x.sum(axis=0)).T  # (n_lines, 2): V / X, A / X
    return mean.T, sigma.T, x.mean(axis=0), ratios
