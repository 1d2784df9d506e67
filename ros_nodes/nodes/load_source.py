"""Load source node (managed): the simulated tunnel and balance.

On each measured platform state (``/platform/measured``, stamp ``t_k``) it steps
:class:`sim_core.loop.load_source.LoadSourceKernel` (the platform-mounted wing in the gust, balance
bias, noise
and low-pass) and publishes the balance wrench on ``/balance/wrench`` stamped ``t_k``. Run time
``t`` is counted from the first measured state after activation (in lockstep that is ``t_0 = 0``),
so the gust starts with the run. Exactly one wrench answers each measured state, whatever the
kernel status (a non-finite input repeats the last wrench and is reported on diagnostics).

Fault injection (tests and drills): ``faults.nan_wrench_at_s`` and ``faults.nan_wrench_count``
(:mod:`sim_core.run.faults`, run time) make the node publish that many all-NaN wrenches from that
time on, in place of the kernel's (the kernel itself is unaffected), as the offline loop does.

With ``wind_off`` (read-only, set at start-up) the tunnel's fan is off: the specimen in still air,
its inertia and apparent mass alone on the balance (the wind-off record of ``specimen identify``).

A real balance driver replaces this node by publishing ``/balance/wrench`` in the balance frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from trajectory_msgs.msg import JointTrajectory

from msgs_py import convert, qos, topics, wire
from ros_nodes import base, names, wire_io
from ros_nodes.tunables import Tunables
from sim_core.config.node_options import LoadSourceOptions
from sim_core.errors import HybridTunnelError
from sim_core.hybrid.builder import LoopBuilder
from sim_core.loop.load_source import LoadSourceKernel
from sim_core.loop.tick import KernelStatus
from sim_core.run.faults import FaultInjector
from sim_core.run.timebase import S_PER_NS
from sim_core.run_config import RunConfig

SECTIONS = ("flight", "gust", "aero", "structure", "balance", "loop", "faults")
"""Run-config sections exposed as parameters (wing and aircraft come from the config file)."""


def _kernel_inputs(config: RunConfig) -> tuple[Any, ...]:
    """What the kernel is built from: a set that changes none of it keeps the kernel."""
    return tuple(getattr(config, name) for name in SECTIONS if name != "faults")


class LoadSource(LifecycleNode):
    """Simulated tunnel: platform-mounted wing plus gust plus balance."""

    def __init__(self, *, node_name: str = names.LOAD_SOURCE, **kwargs: object) -> None:
        super().__init__(node_name, **kwargs)
        self.tunables = Tunables(self)
        self.clock_mode = base.declare_node_options(self.tunables).clock_mode
        options = self.tunables.declare("", LoadSourceOptions(), read_only=base.FIXED_AT_START)
        self.wind_off = options.wind_off
        self._pending: LoadSourceKernel | None = None
        self._kernel: LoadSourceKernel | None = None
        self._active = False
        self._motion = np.zeros((3, 2))
        self._origin_ns: int | None = None
        self._last_stamp_ns = -1
        self._steps = 0
        self._bad_inputs = 0
        self._status_counts = {status.name: 0 for status in KernelStatus}
        self._wrench_cdr = b""
        self.diagnostics = base.Diagnostics(self, names.LOAD_SOURCE)
        self.diagnostics.update(
            convert.DiagnosticLevel.OK, "unconfigured", {"lifecycle": "unconfigured"}
        )

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._build(base.declare_run_config(self.tunables, SECTIONS))
        except HybridTunnelError as exc:
            return base.configure_failed(self, "configure", exc)
        control = qos.to_rclpy(qos.control_qos(self.clock_mode))
        self._publisher = self.create_publisher(
            WrenchStamped, topics.relative(topics.BALANCE_WRENCH), control
        )
        self._subscription = self.create_subscription(
            JointTrajectory,
            topics.relative(topics.PLATFORM_MEASURED),
            self._on_measured,
            control,
            raw=True,
        )
        self.tunables.watch(busy=self._busy, check=self._check_config, apply=self._apply_sections)
        self._report("inactive", convert.DiagnosticLevel.OK)
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        self._report("unconfigured", convert.DiagnosticLevel.OK)
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._release()
        self._report("finalized", convert.DiagnosticLevel.OK)
        return TransitionCallbackReturn.SUCCESS

    def _release(self) -> None:
        """Undo :meth:`on_configure`: the publisher, the subscription and the kernel."""
        if self._kernel is not None:
            self.destroy_subscription(self._subscription)
            self.destroy_publisher(self._publisher)
        self._kernel = None

    # --- parameters --------------------------------------------------------------------------

    def _busy(self) -> str:
        return (
            "the load source is active (a run is on); deactivate it first" if self._active else ""
        )

    def _check_config(self, sections: Mapping[str, Any]) -> None:
        self._pending = self._make_kernel(base.with_sections(self._config, sections))

    def _apply_sections(self, sections: Mapping[str, Any]) -> None:
        self._build(base.with_sections(self._config, sections), self._pending)
        self._pending = None

    def _make_kernel(self, config: RunConfig) -> LoadSourceKernel:
        if self._kernel is not None and _kernel_inputs(config) == _kernel_inputs(self._config):
            return self._kernel
        return LoopBuilder(config).load_source(wind_off=self.wind_off)

    def _build(self, config: RunConfig, kernel: LoadSourceKernel | None = None) -> None:
        """The kernel and the fault injection of ``config``."""
        if kernel is None:
            kernel = LoopBuilder(config).load_source(wind_off=self.wind_off)
        self._kernel = kernel
        self._config = config
        self._faults = FaultInjector(config.faults, config.loop.period_s)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        assert self._kernel is not None
        self._kernel.reset()
        self._origin_ns = None
        self._last_stamp_ns = -1
        self._active = True
        self._report("active", convert.DiagnosticLevel.OK)
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._report("inactive", self.diagnostics.level)
        return TransitionCallbackReturn.SUCCESS

    def _report(self, message: str, level: convert.DiagnosticLevel) -> None:
        lifecycle = "active" if self._active else ("inactive" if self._kernel else "unconfigured")
        values: dict[str, object] = {
            "lifecycle": lifecycle,
            "steps": self._steps,
            "bad_inputs": self._bad_inputs,
        }
        values.update({f"status_{k.lower()}": v for k, v in self._status_counts.items()})
        self.diagnostics.update(level, message, values, now=True)

    def _on_measured(self, data: bytes) -> None:
        if not self._active or self._kernel is None:
            return
        stamp_ns, problem = wire_io.motion_from_cdr(data, self._motion)
        if stamp_ns is None:
            self._bad_inputs += 1
            self.get_logger().error(f"measured state refused: {problem}", throttle_duration_sec=1.0)
            return
        if stamp_ns <= self._last_stamp_ns:  # a repeated (or older) state: answer it again
            if stamp_ns == self._last_stamp_ns:
                self._publisher.publish(self._wrench_cdr)
            return
        self._last_stamp_ns = stamp_ns
        if problem:  # self._motion is NaN: the kernel reports NONFINITE_INPUT, repeats its output
            self._bad_inputs += 1
            self.get_logger().error(f"measured state refused: {problem}", throttle_duration_sec=1.0)
        if self._origin_ns is None:
            self._origin_ns = stamp_ns
        t_s = (stamp_ns - self._origin_ns) * S_PER_NS
        wrench, status = self._kernel.step(t_s, self._motion)
        if self._faults.nan_wrench(t_s):
            wrench = np.full(6, np.nan)
            self.get_logger().warning(
                f"fault injection: NaN wrench at t = {t_s:.4f} s", throttle_duration_sec=1.0
            )
        self._wrench_cdr = wire.WRENCH.encode(wrench, stamp_ns)
        self._publisher.publish(self._wrench_cdr)
        self._steps += 1
        self._status_counts[status.name] += 1
        if status != KernelStatus.OK:
            level = (
                convert.DiagnosticLevel.ERROR
                if status == KernelStatus.DIVERGED
                else convert.DiagnosticLevel.WARN
            )
            self.get_logger().warning(
                f"load source kernel: {status.name} at t = {t_s:.4f} s", throttle_duration_sec=1.0
            )
            self._report(f"kernel {status.name} at t = {t_s:.4f} s", level)
        elif self._steps % 500 == 0:
            self.diagnostics.set_values({"steps": self._steps})


def main(args: list[str] | None = None) -> int:
    return base.main(LoadSource, args)


if __name__ == "__main__":
    raise SystemExit(main())
