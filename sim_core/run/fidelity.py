"""The run's own fidelity: how far its result is from the specimen's free flight, estimated from
what a real rig has (commanded, target and measured motion, measured loads), never from the
free-flight reference.

A hybrid run differs from the free flight of the wing in the tunnel (the specimen) by two errors
at the interface, to first order in each (the loop's feedback of these errors is neglected):

- the **tracking error** ``e(t) = w(t) - m(t)``: the motion the loop wanted at ``t`` (the target
  sent ``lead`` ticks before, per axis: position, velocity and acceleration) against the motion
  the platform measured at ``t``; a delay or a servo the compensator does not know, or unequal
  axes it treats alike, show here;
- with the model-side prediction, the **correction error** ``c(t)``: the prediction runs the
  aircraft model ``H`` ahead on the load correction ``dW`` measured ``H`` earlier
  (:mod:`sim_core.loop.compensation.prediction`); the specimen's free flight needs the correction
  of the same instant. The difference ``eps(tau) = dW(tau - H) - dW(tau)`` drives a copy of the
  aircraft model (its root-load inputs), whose heave/pitch outputs are ``c``. A specimen unlike
  its model, on a slow rig, shows here.

The hybrid motion is then ``m - x_s = c - e`` and the root loads, through the model's
platform-mounted wing ``W`` (motion in, wrench out), ``M_x - M_x,s = W[c - e]``. The estimates
are normalised peak errors, as the figures against free flight
(:func:`sim_core.studies.metrics.compare`): ``max |dM_x| / max |M_x - M_x(0) - dM_x|`` over the
run (the denominator the free flight's peak as the run sees it: what was measured less its
estimated error), and the same for heave and pitch. Every axis and figure is updated
each tick; the **verdict** compares the root moment's estimate with the run's tolerance
(``fidelity.tolerance``), and the detector latches a fault once the estimate exceeds
``fidelity.fault_bound``. Until the root moment has grown beyond ``fidelity.moment_floor_nm``
the root-moment estimate is 0: the start of a run, or a run too short to see its gust, has
nothing to compare (its normalisation would divide round-off by round-off), so it can neither
trip the fault nor be flagged.

Like the synchronisation watchdog, the estimator watches the loop only while it is closed: a stop
or a brake (the supervisor's command no longer ``track``) freezes it (:meth:`pause`).

Besides, per axis, the **frequency evaluation index** of the measured against the wanted motion
(after Christenson, Dyke et al.'s assessment measures of hybrid simulation): for
``m(t) = A w(t - tau)`` with small ``tau``, ``m ~ A w - A tau w'``, so the least-squares fit of
``m`` on ``(w, w')`` over the run gives the amplitude ``A`` and the equivalent delay ``tau``
(positive: the platform late), the rig's own view of its timing.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_core.config.schema import Validated, param
from sim_core.loop.tick import FloatArray, Motion
from sim_core.model.statespace import DiscreteStepper, StateSpace
from sim_core.run.timebase import s_to_ns
from sim_core.run.watchdog import Trip

MOMENT_X = 3
"""Where the root bending moment sits in a balance wrench ``[Fx, Fy, Fz, Mx, My, Mz]``."""


@dataclass(frozen=True)
class FidelityConfig(Validated):
    """The run's tolerance on its own estimated error (:mod:`sim_core.run.fidelity`)."""

    tolerance: float = param(
        0.05,
        description="the largest estimated normalised peak error of the root moment a run "
        "accepts; beyond it a run that ends done is flagged out of tolerance (exit 7)",
        gt=0,
    )
    fault_bound: float = param(
        2.0,
        description="estimated root-moment error at which the model stage faults the run "
        "(the loop is too far from free flight to go on)",
        gt=0,
    )
    moment_floor_nm: float = param(
        0.05,
        description="the root moment must have moved by this much before the estimate "
        "judges the run and the fault bound applies (nothing to compare before: estimate 0)",
        unit="N m",
        ge=0,
    )


@dataclass(frozen=True)
class FidelityPorts:
    """Where the estimator's signals enter and leave the models it steps (indices)."""

    wing_motion: tuple[int, ...]
    """The platform wing's inputs of the flattened motion (rows pos, vel, acc x heave, pitch)."""
    wing_moment: int
    """The platform wing's output of the root bending moment."""
    aircraft_loads: tuple[int, ...] = ()
    """The aircraft model's root-load inputs (F_z, M_y)."""
    aircraft_motion: tuple[int, ...] = ()
    """The aircraft model's outputs of the flattened target motion."""


class FidelityEstimator:
    """Target sent at ``t_k`` (3, 2), measured motion at ``t_k`` (3, 2), measured wrench (6,) and
    the prediction's load correction (2,) in; the estimated normalised errors (module docstring).

    ``wing``: the model's platform-mounted wing, discrete at the loop period (inputs
    the flattened motion at ``ports.wing_motion``, output ``moment_x_nm`` at ``ports.wing_moment``);
    ``aircraft``: the prediction's discrete aircraft model (the root-load inputs at
    ``ports.aircraft_loads``, the flattened target at ``ports.aircraft_motion``) or ``None`` (no
    prediction, no correction error); ``lead_periods``: per axis, how many ticks before ``t_k``
    the target that aims at ``t_k`` is sent; ``horizon_periods``: how far ahead the aircraft
    model runs.
    """

    def __init__(
        self,
        config: FidelityConfig,
        wing: StateSpace,
        aircraft: StateSpace | None,
        ports: FidelityPorts,
        *,
        lead_periods: tuple[int, int],
        horizon_periods: int,
    ) -> None:
        self.config = config
        self._wing = DiscreteStepper(wing)
        self._wing_in = np.zeros(len(wing.input_names))  # the gust input stays 0: the error's
        self._kin = list(ports.wing_motion)
        self._mx = ports.wing_moment
        self._aircraft = None if aircraft is None else DiscreteStepper(aircraft)
        self._air_in = np.zeros(0 if aircraft is None else len(aircraft.input_names))
        self._loads = list(ports.aircraft_loads)
        self._air_rows = list(ports.aircraft_motion)
        self.lead_periods = lead_periods
        self._targets = np.zeros((max(lead_periods) + 1, 3, 2))
        self._wanted = np.zeros((3, 2))
        self._corrections = np.zeros((horizon_periods + 1, 2))
        self._mx_index = MOMENT_X
        self.reset()

    def reset(self) -> None:
        self._wing.reset()
        if self._aircraft is not None:
            self._aircraft.reset()
        self._targets[:] = 0.0
        self._corrections[:] = 0.0
        self._k = 0
        self._mx0: float | None = None
        self.peak_moment_nm = 0.0
        self.peak_moment_error_nm = 0.0
        self.peak_motion = np.zeros(2)
        self.peak_motion_error = np.zeros(2)
        # frequency evaluation index sums per axis: <w w>, <w w'>, <w' w'>, <m w>, <m w'>
        self._sums = np.zeros((5, 2))
        self._previous_wanted = np.zeros(2)
        self.fault_at_s: float | None = None
        self._error = np.zeros(6)
        self.paused = False

    def pause(self) -> None:
        """The loop is open (a stop, a brake: the platform follows the stop, not the target):
        the estimates are frozen until :meth:`resume`."""
        self.paused = True

    def resume(self) -> None:
        self.paused = False

    def step(
        self, t_s: float, inp: tuple[Motion, Motion, FloatArray, FloatArray | None]
    ) -> tuple[float, bool]:
        """One tick; the estimated root-moment error and whether the fault bound latched."""
        target, measured, wrench, correction = inp
        k = self._k = self._k + 1
        size = self._targets.shape[0]
        lead_h, lead_p = self.lead_periods
        wanted = self._wanted
        wanted[:, 0] = self._targets[(k - lead_h) % size, :, 0]
        wanted[:, 1] = self._targets[(k - lead_p) % size, :, 1]
        self._targets[k % size] = target
        if self.paused or not (np.isfinite(measured).all() and np.isfinite(wrench).all()):
            return self.root_moment, self.fault_at_s is not None
        # the motion error: the correction's (c) minus the tracking error (e)
        error = self._error  # -e, rows pos/vel/acc x axes, flattened
        np.subtract(measured.reshape(-1), wanted.reshape(-1), out=error)
        if self._aircraft is not None and correction is not None:
            history = self._corrections
            n = history.shape[0]
            stale = history[(k - (n - 1)) % n]  # dW of H ago, read before it is overwritten
            self._air_in[self._loads] = stale - correction
            history[k % n] = correction
            self._aircraft.step(self._air_in)
            error += self._aircraft.output[self._air_rows]
        self._wing_in[self._kin] = error
        self._wing.step(self._wing_in)
        d_mx = float(self._wing.output[self._mx])
        mx = float(wrench[self._mx_index])
        if self._mx0 is None:
            self._mx0 = mx
        # normalised by the free flight the run stands for: what was measured less its error
        self.peak_moment_nm = max(self.peak_moment_nm, abs(mx - self._mx0 - d_mx))
        self.peak_moment_error_nm = max(self.peak_moment_error_nm, abs(d_mx))
        np.maximum(self.peak_motion, np.abs(measured[0] - error[:2]), out=self.peak_motion)
        np.maximum(self.peak_motion_error, np.abs(error[:2]), out=self.peak_motion_error)
        self._frequency_index(wanted, measured)
        estimate = self.root_moment
        if (
            self.fault_at_s is None
            and self.peak_moment_nm > self.config.moment_floor_nm
            and estimate > self.config.fault_bound
        ):
            self.fault_at_s = t_s
        return estimate, self.fault_at_s is not None

    def _frequency_index(self, wanted: Motion, measured: Motion) -> None:
        w, m, dw = wanted[0], measured[0], wanted[1]  # position and the wanted velocity
        sums = self._sums
        sums[0] += w * w
        sums[1] += w * dw
        sums[2] += dw * dw
        sums[3] += m * w
        sums[4] += m * dw

    # --- the figures --------------------------------------------------------------------------

    @property
    def root_moment(self) -> float:
        """Estimated normalised peak error of the root bending moment (0 until the root moment
        has moved by ``moment_floor_nm``: nothing to compare before)."""
        if self.peak_moment_nm <= self.config.moment_floor_nm:
            return 0.0
        return self.peak_moment_error_nm / self.peak_moment_nm

    def motion(self) -> FloatArray:
        """Estimated normalised peak errors of heave and pitch."""
        out = np.zeros(2)
        moving = self.peak_motion > 0.0
        out[moving] = self.peak_motion_error[moving] / self.peak_motion[moving]
        return out

    def _fit(self) -> tuple[FloatArray, FloatArray]:
        """Per axis ``(A, -A tau)`` of the least-squares fit of ``m`` on ``(w, w')``."""
        ww, wd, dd, mw, md = self._sums
        det = ww * dd - wd * wd
        ok = det > 1e-12 * np.maximum(ww * dd, 1e-300)
        a = np.divide(mw * dd - md * wd, det, out=np.ones(2), where=ok)
        b = np.divide(ww * md - wd * mw, det, out=np.zeros(2), where=ok)
        return a, b

    def amplitude(self) -> FloatArray:
        """Per axis, the amplitude ratio ``A`` of measured against wanted motion."""
        return self._fit()[0]

    def delay_s(self) -> FloatArray:
        """Per axis, the equivalent delay ``tau`` of measured against wanted motion, s
        (positive: the platform late)."""
        a, b = self._fit()
        return np.divide(-b, a, out=np.zeros(2), where=a != 0.0)

    def within_tolerance(self) -> bool:
        return self.root_moment <= self.config.tolerance

    @property
    def trip(self) -> Trip | None:
        """The fault bound's latch, in the watchdogs' shape."""
        if self.fault_at_s is None:
            return None
        detail = (
            f"estimated root-moment error {100 * self.root_moment:.1f} % beyond the fault bound "
            f"{100 * self.config.fault_bound:g} %: the loop is too far from free flight"
        )
        return Trip("fidelity", "run", detail, s_to_ns(self.fault_at_s))

    def values(self) -> dict[str, object]:
        """The figures as /diagnostics and the bag carry them (fractions, s; exact floats)."""
        heave, pitch = self.motion()
        amp, delay = self.amplitude(), self.delay_s()
        verdict = "within tolerance" if self.within_tolerance() else "OUT OF TOLERANCE"
        return {
            "fidelity_root_moment": self.root_moment,
            "fidelity_heave": float(heave),
            "fidelity_pitch": float(pitch),
            "fidelity_tolerance": self.config.tolerance,
            "fidelity_verdict": verdict,
            "fidelity_delay_heave_s": float(delay[0]),
            "fidelity_delay_pitch_s": float(delay[1]),
            "fidelity_amplitude_heave": float(amp[0]),
            "fidelity_amplitude_pitch": float(amp[1]),
            "fidelity_fault_bound": self.config.fault_bound,
        }

    def summary(self) -> dict[str, object]:
        """The ``fidelity`` section of a run summary (:func:`fidelity_summary` of the values)."""
        out = fidelity_summary({k: str(v) for k, v in self.values().items()})
        assert out is not None
        out["faulted_at_s"] = self.fault_at_s
        return out


def fidelity_summary(values: Mapping[str, str]) -> dict[str, Any] | None:
    """The ``fidelity`` section of a run summary from the estimator's :meth:`values` as
    /diagnostics carries them (strings), the same offline and on ROS; ``None`` without them."""
    if "fidelity_root_moment" not in values:
        return None

    def number(key: str) -> float:
        return float(values[key])

    tolerance = number("fidelity_tolerance")
    root_moment = number("fidelity_root_moment")
    return {
        "estimated_error": {
            "moment_x_nm": root_moment,
            "heave_m": number("fidelity_heave"),
            "pitch_rad": number("fidelity_pitch"),
        },
        "tolerance": tolerance,
        "within_tolerance": root_moment <= tolerance,
        "equivalent_delay_s": [number("fidelity_delay_heave_s"), number("fidelity_delay_pitch_s")],
        "amplitude_ratio": [number("fidelity_amplitude_heave"), number("fidelity_amplitude_pitch")],
        "fault_bound": number("fidelity_fault_bound"),
    }


def judged(fidelity: dict[str, Any], final_state: str) -> dict[str, Any]:
    """The ``fidelity`` section with the run's verdict: ``within tolerance``, ``out of
    tolerance``, or, for a run that did not end ``done``, why the estimate does not judge it (a
    faulted or e-stopped run's estimate covers only the part it tracked; its result is not to be
    used whatever the estimate)."""
    out = dict(fidelity)
    if final_state in ("done", "running"):
        out["verdict"] = "within tolerance" if out["within_tolerance"] else "out of tolerance"
    else:
        out["within_tolerance"] = False
        out["verdict"] = f"run ended {final_state}: the estimate covers the part it tracked only"
    return out
