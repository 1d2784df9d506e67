"""Aeroelastic model node: the numerical substructure (rest of the free-flying aircraft).

On each balance wrench (``/balance/wrench``, stamp ``t_k``), paired with the measured platform
state of the same stamp (:class:`sim_core.ticks.pairing.InputPairing`), it steps the model stage
(:class:`sim_core.hybrid.model_stage.ModelStage`, built by
:class:`sim_core.hybrid.builder.LoopBuilder`: the model or its model-side prediction, injected
faults, the synchronisation watchdog and the fault latch) and publishes the target on
``/model/target`` stamped ``t_k``. The stage's latched fault (bad input, divergence, a platform
out of sync) is an ERROR on /diagnostics. The rules: docs/design.md, "Aeroelastic model".
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from msgs_py import convert, qos, topics, wire
from ros_nodes import base, names, wire_io
from ros_nodes.tunables import Tunables
from sim_core.config.node_options import ModelNodeOptions
from sim_core.hybrid.builder import LoopBuilder
from sim_core.hybrid.model_stage import ModelStage
from sim_core.loop.setpoints import SetpointCommand
from sim_core.run.timebase import S_PER_NS
from sim_core.ticks.pairing import InputPairing

SECTIONS = tuple("flight gust aero structure model loop platform compensation faults".split())


class AeroelasticModel(Node):
    """Balance wrench in, free-flight heave/pitch target out."""

    def __init__(self, *, node_name: str = names.MODEL, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self._next_stage: ModelStage | None = None
        self._command = str(SetpointCommand.TRACK)  # the supervisor's latest command
        self._origin_ns: int | None = None
        self.tunables = Tunables(self)
        self.clock_mode = base.declare_node_options(self.tunables).clock_mode
        self.tunables.declare("", ModelNodeOptions())
        self._config = base.declare_run_config(self.tunables, SECTIONS)
        self._stage = self._make_stage(self.tunables.sections)
        self._build(self.tunables.sections)
        self._pairing = InputPairing()
        self._motion = np.zeros((3, 2))
        self._wrench = np.zeros(6)
        self._last_stamp_ns, self._bad_inputs = -1, 0
        self._target_cdr = b""
        control = qos.to_rclpy(qos.control_qos(self.clock_mode))
        self._publisher = self.create_publisher(
            JointTrajectory, topics.relative(topics.MODEL_TARGET), control
        )
        self.create_subscription(
            JointTrajectory,
            topics.relative(topics.PLATFORM_MEASURED),
            self._on_measured,
            control,
            raw=True,
        )
        self.create_subscription(
            WrenchStamped,
            topics.relative(topics.BALANCE_WRENCH),
            self._on_wrench,
            control,
            raw=True,
        )
        latched = qos.to_rclpy(qos.qos_for(topics.SETPOINT_COMMAND))
        self.create_subscription(
            String, topics.relative(topics.SETPOINT_COMMAND), self._on_command, latched
        )
        self._run = base.RunStateWatch(self)
        self.diagnostics = base.Diagnostics(self, names.MODEL)
        self.tunables.watch(busy=self._run.busy, check=self._check_config, apply=self._build)
        self._report("configured", convert.DiagnosticLevel.OK)

    # --- parameters ----------------------------------------------------------------------------

    def _make_stage(self, sections: Mapping[str, Any]) -> ModelStage:
        config = base.with_sections(self._config, sections)
        artifact = sections["ModelNodeOptions"].model_artifact
        return LoopBuilder(config).model(artifact or None, subject=names.MODEL)

    def _check_config(self, sections: Mapping[str, Any]) -> None:
        """Build the stage of the new values (a model that cannot be built refuses the set)."""
        self._next_stage = self._make_stage(sections)

    def _build(self, sections: Mapping[str, Any]) -> None:
        """Take the stage built by the check (or at start-up), under the run's command."""
        if self._next_stage is not None:
            self._stage, self._next_stage = self._next_stage, None
        self._config = base.with_sections(self._config, sections)
        self._stage.command(self._command)  # a new stage keeps the run's command

    @property
    def _status_message(self) -> str:
        return self._stage.fault or "configured"

    def _report(self, message: str, level: convert.DiagnosticLevel) -> None:
        values: dict[str, object] = {
            "lifecycle": "configured",
            "steps": self._stage.steps,
            "bad_inputs": self._bad_inputs,
        }
        values.update({f"status_{k.lower()}": v for k, v in self._stage.counts.items()})
        if self._stage.steps:  # the fidelity figures as they stand (a fault freezes nothing)
            values.update(self._stage.values())
        self.diagnostics.update(level, message, values, now=True)

    def _refuse(self, what: str, problem: str) -> None:
        self._bad_inputs += 1
        self.get_logger().error(f"{what} refused: {problem}", throttle_duration_sec=1.0)

    def _on_command(self, msg: String) -> None:
        self._command = msg.data
        self._stage.command(msg.data)
        if self._stage.steps:  # a stop freezes the figures: report them at once (the summary's)
            values = {"steps": self._stage.steps, **self._stage.values()}
            self.diagnostics.update(self.diagnostics.level, self._status_message, values, now=True)

    def _on_measured(self, data: bytes) -> None:
        stamp_ns, problem = wire_io.motion_from_cdr(data, self._motion)
        if stamp_ns is None:
            self._refuse("measured state", problem)
            return
        # NaN if refused: the kernel reports it
        for waiting_ns, wrench, measured in self._pairing.state(stamp_ns, self._motion):
            self._step(waiting_ns, wrench, measured)

    def _on_wrench(self, data: bytes) -> None:
        stamp_ns, problem = wire_io.wrench_from_cdr(data, self._wrench)
        if stamp_ns is None:
            self._refuse("wrench", problem)
            return
        if stamp_ns <= self._last_stamp_ns:  # a repeated (or older) wrench: answer it again
            if stamp_ns == self._last_stamp_ns:
                self._publisher.publish(self._target_cdr)
            return
        if problem:
            self._refuse("wrench", problem)  # self._wrench is NaN: the kernel reports it
        measured = self._pairing.wrench(stamp_ns, self._wrench)
        if measured is not None:  # else the wrench waits for the state the balance sampled
            self._step(stamp_ns, self._wrench, measured)

    def _step(self, stamp_ns: int, wrench: np.ndarray, measured: np.ndarray) -> None:
        self._last_stamp_ns = stamp_ns
        if self._origin_ns is None:
            self._origin_ns = stamp_ns
        t_s = (stamp_ns - self._origin_ns) * S_PER_NS
        stage = self._stage
        target, _ = stage.step(t_s, (wrench, measured))
        self._target_cdr = wire.MOTION.encode(target, stamp_ns)
        self._publisher.publish(self._target_cdr)
        if stage.latched_now:
            self.get_logger().error(stage.fault)
            self._report(stage.fault, convert.DiagnosticLevel.ERROR)
        elif not stage.fault and stage.steps % 500 == 0:
            older = self._pairing.older_states
            values = {"steps": stage.steps, "older_states": older, **stage.values()}
            self.diagnostics.set_values(values)


def main(args: list[str] | None = None) -> int:
    return base.main(AeroelasticModel, args)


if __name__ == "__main__":
    raise SystemExit(main())
