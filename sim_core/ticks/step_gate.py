"""The lockstep clock's rule: step ``k`` is complete when *every* stage has answered ``t_k``.

A lockstep step is complete when each stage of the loop has published its output stamped
``t_k``, not only the last stage of one path through it. In feedback the path measured state ->
wrench -> target -> setpoint passes every stage, so the setpoint alone would do; in feedforward
the target comes from the profile player and the balance wrench is a side branch that no later
stage waits for. A clock that advanced on the setpoint alone then ran ahead of a load source
that answered late in wall time, and the supervisor, on sim time, saw the balance as stale (a
fault that came and went with the machine's load). Waiting for every stage makes a late stage a
longer wall-time step, never a stale one in sim time; a stage that never answers stalls the
clock, which reports it by name after its wall-time step timeout.

A plain object fed with ``(stage, stamp_ns)``: no clock, no ROS. Beside it, the clock's
tunables (:class:`LockstepConfig`, the run config's ``lockstep`` section).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sim_core.config.schema import Validated, param
from sim_core.errors import ConfigError


@dataclass(frozen=True)
class LockstepConfig(Validated):
    """The lockstep clock: how long it runs and how long a step may take."""

    run_until_done: bool = param(
        False,
        description="false: stop after loop.duration_s of sim time; true: run until the "
        "supervisor is done",
    )
    step_timeout_s: float = param(
        10.0,
        description="wall time a step may take before the run is declared stalled",
        unit="s",
        gt=0,
    )
    resend_period_s: float = param(
        0.1, description="wall period of re-publishing /clock while a step waits", unit="s", gt=0
    )

    def validate(self) -> None:
        if self.resend_period_s > self.step_timeout_s:
            raise ConfigError(
                f"resend_period_s = {self.resend_period_s!r}: expected <= step_timeout_s = "
                f"{self.step_timeout_s!r} s"
            )


class StepGate:
    """Which stages have answered the current step; complete when all of them have.

    ``stages`` are the names of the stages the step waits for (any hashable labels, e.g. topic
    names). :meth:`begin` starts waiting for a step stamped ``stamp_ns``; :meth:`record` notes a
    stage's output and says whether it completed the step. Outputs stamped otherwise (a re-send
    of an older step, a stage that is ahead) do not count for the current step.
    """

    def __init__(self, stages: Sequence[str]) -> None:
        if not stages:
            raise ConfigError("StepGate stages: expected at least one stage, got none")
        if len(set(stages)) != len(stages):
            raise ConfigError(f"StepGate stages: expected distinct names, got {list(stages)}")
        self.stages = tuple(stages)
        self.last_stamp_ns = {stage: -1 for stage in self.stages}
        """The newest stamp each stage published (for the stall report)."""
        self.step_ns: int | None = None
        self._waiting: set[str] = set()

    def begin(self, stamp_ns: int) -> None:
        """Wait for every stage to answer the step stamped ``stamp_ns``.

        A stage whose output for this stamp came before the step began (a stage ahead of the
        clock's bookkeeping) already counts.
        """
        self.step_ns = stamp_ns
        self._waiting = {s for s in self.stages if self.last_stamp_ns[s] != stamp_ns}

    def record(self, stage: str, stamp_ns: int) -> bool:
        """Note ``stage``'s output stamped ``stamp_ns``; True when it completes the step."""
        if stage not in self.last_stamp_ns:
            raise ConfigError(f"StepGate.record: unknown stage {stage!r}; expected {self.stages}")
        self.last_stamp_ns[stage] = stamp_ns
        if stamp_ns != self.step_ns or stage not in self._waiting:
            return False
        self._waiting.discard(stage)
        return not self._waiting

    @property
    def complete(self) -> bool:
        """Every stage has answered the current step."""
        return self.step_ns is not None and not self._waiting

    def missing(self) -> list[str]:
        """The stages that have not answered the current step, in stage order."""
        return [stage for stage in self.stages if stage in self._waiting]
