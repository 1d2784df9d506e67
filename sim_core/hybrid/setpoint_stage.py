"""The setpoint stage: target in, platform command out, with the envelope guard's rules.

Stages 4 and 5 of :mod:`sim_core.loop.tick` as the setpoint publisher and the offline loop both
step them, tick ``k`` at run time ``t_k``:

1. a target refused upstream (a message that could not be read: ``problem``) is a NaN target the
   guard refuses; an injected dropped target (:class:`~sim_core.run.faults.FaultInjector`) is no
   target at all (the guard's stale-target rule);
2. the envelope guard (:class:`~sim_core.run.guard.SetpointGuard`: ruckig within the envelope, its
   latch and brake) answers the target under the supervisor's :meth:`command`;
3. the command stage (:class:`~sim_core.loop.compensation.command.CommandCompensator`) turns the
   setpoint into the platform's command (the inverse of the assumed servo, the extrapolation over
   the assumed delay if configured).
"""

from __future__ import annotations

from sim_core.loop.compensation.command import CommandCompensator, CommandStatus
from sim_core.loop.tick import Motion
from sim_core.run.faults import FaultInjector
from sim_core.run.guard import GuardStatus, SetpointGuard, nan_target


class SetpointStage:
    """``(target or None, problem)`` in, platform command (3, 2) out; a
    :class:`~sim_core.loop.tick.Stage` whose status is the guard's :class:`GuardStatus`."""

    def __init__(
        self, guard: SetpointGuard, compensator: CommandCompensator, faults: FaultInjector
    ) -> None:
        self.guard = guard
        self.compensator = compensator
        self.faults = faults
        self._nan = nan_target()
        self.bad_targets = 0
        self.command_status = CommandStatus.OK
        self.compensation_counts = 0
        """Ticks whose command stage was not OK (clipped, or a non-finite setpoint)."""
        self.tripped_now = False
        """Whether the last step latched the guard's fault (report it once)."""

    def reset(self) -> None:
        self.guard.reset()
        self.compensator.reset()
        self.bad_targets = self.compensation_counts = 0
        self.tripped_now = False

    def command(self, verdict: str) -> None:
        """The supervisor's command (``track``, ``brake``, ``return_to_neutral``)."""
        self.guard.command(verdict)

    def step(self, t_s: float, inp: tuple[Motion | None, str]) -> tuple[Motion, GuardStatus]:
        target, problem = inp
        guard = self.guard
        if problem:
            self.bad_targets += 1
            guard.refuse(problem)
            target = self._nan
        if target is not None and self.faults.target_dropped(t_s):
            target = None
        had_fault = bool(guard.fault)
        setpoint, status = guard.step(t_s, target)
        self.tripped_now = bool(guard.fault) and not had_fault
        command, self.command_status = self.compensator.step(t_s, setpoint)
        if self.command_status:
            self.compensation_counts += 1
        return command, status
