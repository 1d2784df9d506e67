"""The model stage: wrench and measured motion in, heave/pitch target out, with its rules.

Stage 3 of :mod:`sim_core.loop.tick` as the model node and the offline loop both step it, tick
``k`` at run time ``t_k``:

1. the model: the model-side prediction
   (:class:`~sim_core.loop.compensation.prediction.PredictiveModel`) when the run's compensation
   has one (it takes the whole measured motion), else the bare numerical substructure
   (:class:`~sim_core.loop.substructure.ModelKernel`) on the measured accelerations;
2. an injected heave target (:class:`~sim_core.run.faults.FaultInjector`) replaces this tick's
   heave;
3. the synchronisation watchdog (:mod:`sim_core.run.sync_watchdog`) compares the measured motion
   with the target that aimed at it, while the supervisor's command is ``track`` (:meth:`command`);
4. the run's fidelity estimator (:mod:`sim_core.run.fidelity`) updates its estimate of the
   result's error from the target, the measured motion and wrench and the prediction's load
   correction;
5. ticks whose input never came (realtime, best-effort topics: a lost wrench) are stepped
   too, before the tick that came after them: the model's time is the loop's, so a lost message
   does not slow the aircraft down against the wing. Their input is interpolated between the
   ticks on either side; the watchdog and the fidelity estimator see them as ticks not watched
   (their histories stay on the loop's ticks). Counted in :attr:`ModelStage.lost_ticks`, with
   the longest gap and when it ended (the run's summary reports them); a gap longer than
   :data:`MAX_CATCH_UP_S` is stepped only that far;
6. the first fault is latched, in this precedence within a tick: a diverged model, a non-finite
   input, the platform out of sync, then the estimated error beyond the fault bound. The
   latched :attr:`fault` is what the node puts on ``/diagnostics`` (ERROR) and the offline loop
   hands to the supervisor, prefixed ``model: ``.
"""

from __future__ import annotations

import numpy as np

from sim_core.loop.compensation.prediction import PredictiveModel
from sim_core.loop.setpoints import SetpointCommand
from sim_core.loop.substructure import ModelKernel
from sim_core.loop.tick import FloatArray, KernelStatus, Motion, motion
from sim_core.run.faults import FaultInjector
from sim_core.run.fidelity import FidelityEstimator
from sim_core.run.sync_watchdog import SyncStatus, SyncWatchdog
from sim_core.run.timebase import s_to_ns
from sim_core.run.watchdog import DivergenceWatchdog

SUBJECT = "model"
MAX_CATCH_UP_S = 1.0
"""The longest gap stepped before the tick that came after it (the platform holds, a jerk-limited
stop, after ``hold.setpoint_timeout_s``, 1 s by default, without setpoints: beyond that the loop
is over anyway)."""


class ModelStage:
    """Wrench (6,) and measured motion (3, 2) in, target (3, 2) out (module docstring); a
    :class:`~sim_core.loop.tick.Stage` whose status is the model's :class:`KernelStatus`."""

    def __init__(
        self,
        kernel: ModelKernel | PredictiveModel,
        watchdog: SyncWatchdog,
        faults: FaultInjector,
        divergence: DivergenceWatchdog,
        fidelity: FidelityEstimator | None = None,
        *,
        period_s: float,
    ) -> None:
        self.kernel = kernel
        self.period_s = period_s
        self.fidelity = fidelity
        self.watchdog = watchdog
        self.faults = faults
        self.divergence = divergence
        self._injected = motion()
        self.fault = ""
        """The first fault latched (empty: none), in words."""
        self.latched_now = False
        """Whether the last step latched :attr:`fault`."""
        self.counts = {status.name: 0 for status in KernelStatus}
        self.steps = 0
        self.lost_ticks = 0
        """Ticks whose input never came (item 5 of the module docstring)."""
        self.kernel_steps = 0
        """Steps of the model: :attr:`steps` and the lost ticks stepped."""
        self.longest_gap_ticks = 0
        self.longest_gap_at_s = 0.0
        """The most ticks lost in a row, and the time of the tick that came after them."""
        self._last_t_s: float | None = None
        self._last_wrench = np.zeros(6)
        self._last_measured = motion()
        self._unwatched = np.full((3, 2), np.nan)

    def reset(self) -> None:
        self.kernel.reset()
        self.watchdog.reset()
        self.divergence.reset()
        if self.fidelity is not None:
            self.fidelity.reset()
        self.fault, self.latched_now = "", False
        self.counts = dict.fromkeys(self.counts, 0)
        self.steps = 0
        self.lost_ticks = self.kernel_steps = self.longest_gap_ticks = 0
        self.longest_gap_at_s = 0.0
        self._last_t_s = None

    def command(self, verdict: str) -> None:
        """The supervisor's command: the watchdog and the fidelity estimator watch only while
        the loop tracks."""
        closed = verdict == SetpointCommand.TRACK
        for watcher in (self.watchdog, self.fidelity):
            if watcher is None:
                continue
            if closed:
                watcher.resume()
            else:  # the loop is open: the platform follows the stop, not the target
                watcher.pause()

    def step(self, t_s: float, inp: tuple[FloatArray, Motion]) -> tuple[Motion, KernelStatus]:
        wrench, measured = inp
        last_t_s = self._last_t_s
        if last_t_s is not None:
            lost = round((t_s - last_t_s) / self.period_s) - 1
            if lost > 0:
                self._catch_up(last_t_s, lost, wrench, measured)
        self._last_t_s = t_s
        self._last_wrench[:] = wrench
        self._last_measured[:] = measured
        kernel = self.kernel
        if isinstance(kernel, ModelKernel):
            target, status = kernel.step(t_s, (wrench, measured[2]))
        else:
            target, predicted = kernel.step(t_s, (wrench, measured))
            status = KernelStatus(int(predicted))
        heave = self.faults.target_heave(t_s)
        if heave is not None:  # fault injection: this tick's heave target replaced
            self._injected[:] = target
            self._injected[0, 0] = heave
            target = self._injected
        _, sync = self.watchdog.step(t_s, (target, measured))
        unfaithful = False
        if self.fidelity is not None:
            correction = None if isinstance(kernel, ModelKernel) else kernel.load_correction
            _, unfaithful = self.fidelity.step(t_s, (target, measured, wrench, correction))
        self.steps += 1
        self.kernel_steps += 1
        self.counts[status.name] += 1
        self.latched_now = False
        if status == KernelStatus.DIVERGED:
            trip = self.divergence.check(self.kernel.state, s_to_ns(t_s), diverged=True)
            detail = trip.message if trip else "model diverged"
            self._latch(f"{detail}; repeating the last target")
        elif status == KernelStatus.NONFINITE_INPUT:
            self._latch(
                f"non-finite input (balance wrench or measured acceleration) at t = {t_s:.4f} s;"
                " repeating the last target",
            )
        elif sync != SyncStatus.OK:
            at_s = self.watchdog.fault_at_s
            self._latch(
                f"platform out of sync with the model from t = {at_s:.3f} s "
                f"({self.watchdog.reason()}): the loop is unstable",
            )
        elif unfaithful:
            trip = self.fidelity.trip if self.fidelity is not None else None
            self._latch(trip.detail if trip else "estimated error beyond the fault bound")
        return target, status

    def _catch_up(self, last_t_s: float, lost: int, wrench: FloatArray, measured: Motion) -> None:
        """Step the ``lost`` ticks after ``last_t_s`` on inputs interpolated towards this
        tick's, unwatched (module docstring, item 5)."""
        self.lost_ticks += lost
        kernel, span = self.kernel, lost + 1
        stepped = min(lost, round(MAX_CATCH_UP_S / self.period_s))
        if lost > self.longest_gap_ticks:
            self.longest_gap_ticks, self.longest_gap_at_s = lost, last_t_s + span * self.period_s
        self.kernel_steps += stepped
        for i in range(1, stepped + 1):
            t_i = last_t_s + i * self.period_s
            w = i / span
            held_wrench = (1.0 - w) * self._last_wrench + w * wrench
            held = (1.0 - w) * self._last_measured + w * measured
            if isinstance(kernel, ModelKernel):
                target, _ = kernel.step(t_i, (held_wrench, held[2]))
            else:
                target, _ = kernel.step(t_i, (held_wrench, held))
            self.watchdog.step(t_i, (target, self._unwatched))
            if self.fidelity is not None:
                self.fidelity.step(t_i, (target, self._unwatched, held_wrench, None))

    def _latch(self, message: str) -> None:
        if self.fault:
            return
        self.fault, self.latched_now = message, True

    def values(self) -> dict[str, object]:
        """The ticks lost, the watchdog's figures (tracking indicator, RMS error, energy lag per
        axis) and the fidelity estimates."""
        values: dict[str, object] = {
            "lost_ticks": self.lost_ticks,
            "longest_gap_s": self.longest_gap_ticks * self.period_s,
            "longest_gap_at_s": self.longest_gap_at_s,
            **self.watchdog.values(),
        }
        if self.fidelity is not None:
            values.update(self.fidelity.values())
        return values
