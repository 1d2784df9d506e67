"""The hybrid loop offline, one tick at a time: the stages and the run policy the ROS nodes run.

:class:`HybridLoop` holds the per-tick stages of :mod:`sim_core.loop.tick` (load source, model,
setpoint stage, platform) and the rules of a run (:mod:`sim_core.run`: the supervisor's state
machine, the envelope guard, the platform's command hold, the following-error watchdog and the
injected faults), and steps them in the order a lockstep ROS run completes them. Tick ``k`` at
loop time ``t_k``:

1. the load source answers the measured state with the balance wrench (an injected NaN wrench
   replaces it);
2. the supervisor steps with that wrench, the setpoint stage's report and the faults the stages
   reported on the previous tick; a changed command reaches the setpoint stage before its step
   (on ROS: the supervisor's per-tick verdict, which the lockstep setpoint publisher waits for);
3. the model stage (:mod:`sim_core.hybrid.model_stage`) answers the wrench and the measured
   state with the target: the model-side prediction of the run's ``compensation`` or the bare
   model, an injected heave target, the synchronisation watchdog (watching while the
   supervisor's command is ``track``) and its fault latch (an out-of-sync platform is a model
   fault, as on ROS);
4. the setpoint stage (:mod:`sim_core.hybrid.setpoint_stage`) answers the target (none when an
   injected stale target drops it): the envelope guard, then the command stage of the
   compensation (inverse of the assumed servo, extrapolation if configured);
5. the platform stage (:mod:`sim_core.run.platform_stage`: command hold, servo axes, following
   error) steps to ``t_(k+1)``.

Faults the stages report reach the supervisor one tick later (on ROS they travel on
/diagnostics, later still); the supervisor's reactions to them do not change the setpoints (the
guard brakes on its own), so the setpoints and the stop time are the same on both.
"""

from __future__ import annotations

import numpy as np

from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.tick import KernelStatus, Motion, motion
from sim_core.model.assembly import Parts
from sim_core.run.guard import SetpointGuard
from sim_core.run.policy import RunPolicy
from sim_core.run.supervisor import TickInput
from sim_core.run_config import RunConfig

OFFLINE_DETAIL = "feedback run, offline clock"


class HybridLoop:
    """The stages and run-policy objects of one hybrid run, stepped per tick (module docstring);
    every one of them built by :class:`~sim_core.hybrid.builder.LoopBuilder`, as the nodes'."""

    def __init__(
        self,
        config: RunConfig,
        parts: Parts,
        policy: RunPolicy | None = None,
        *,
        tunnel_parts: Parts | None = None,
    ) -> None:
        build = LoopBuilder(config, parts, specimen_parts=tunnel_parts, policy=policy)
        self.builder = build
        self.load = build.load_source()
        self.model = build.model()
        self.setpoints = build.setpoints()
        self.platform = build.platform()
        self.faults = build.faults()
        self.supervisor = build.supervisor(self.faults)
        self.measured = self.platform.measured
        self.wrench = np.zeros(6)
        """The balance wrench the supervisor and the model see (an injected NaN included)."""
        self.load_wrench = self.wrench
        """The load source kernel's wrench (the physics, without injected faults)."""
        self.target = motion()
        self.statuses = {
            "load_source": 0,
            "model": 0,
            "setpoints": 0,
            "compensation": 0,
            "platform": 0,
        }
        self._inp = TickInput()
        self._pending: list[str] = []
        self._verdict = ""
        self.period_s = build.period_s
        self.first_fault: str | None = None
        self.supervisor.arm(OFFLINE_DETAIL)
        self.supervisor.run(OFFLINE_DETAIL)

    @property
    def guard(self) -> SetpointGuard:
        return self.setpoints.guard

    def tick(self, t_s: float) -> Motion:
        """One tick at loop time ``t_s``; returns the command (a buffer reused next tick)."""
        measured = self.measured
        wrench, s_load = self.load.step(t_s, measured)
        self.load_wrench = wrench
        self.wrench[:] = wrench
        if self.faults.nan_wrench(t_s):
            self.wrench[:] = np.nan
        self._supervise(t_s)
        model = self.model
        target, s_model = model.step(t_s, (self.wrench, measured))
        self.target[:] = target
        if model.latched_now:
            self._pending.append(f"model: {model.fault}")
        stage = self.setpoints
        command, _ = stage.step(t_s, (self.target, ""))
        if stage.tripped_now:  # reported once, as on /diagnostics
            self._pending.append(f"setpoint guard: {self.guard.fault}: braking")
        self.platform.hold.setpoint(command)
        fault = self.platform.fault
        self.platform.step(t_s + self.period_s, 0.0)
        if self.platform.fault != fault:
            self._pending.append(self.platform.fault)
        self._count(s_load, s_model, t_s)
        return command

    def _supervise(self, t_s: float) -> None:
        inp = self._inp
        inp.wrench = self.wrench
        inp.setpoint = self.guard.report()
        inp.faults[:] = self._pending
        self._pending.clear()
        verdict, _ = self.supervisor.step(t_s, inp)
        if verdict != self._verdict:
            self._verdict = verdict
            self.setpoints.command(verdict)
            self.model.command(verdict)

    def _count(self, s_load: KernelStatus, s_model: KernelStatus, t_s: float) -> None:
        for key, status in (("load_source", s_load), ("model", s_model)):
            if status:
                self.statuses[key] += 1
        self.statuses["compensation"] = self.setpoints.compensation_counts
        if self.first_fault is None and KernelStatus.DIVERGED in (s_load, s_model):
            self.first_fault = f"model diverged at t = {t_s:.4f} s"

    def non_ok_setpoints(self) -> int:
        """Setpoint updates whose generator status was not OK."""
        return self.guard.updates - self.guard.status_counts["OK"]
