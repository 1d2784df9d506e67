"""One run end to end: :class:`Launch`'s phases under signal handlers, the report, the exit code.

Exit codes are those of :mod:`ros_nodes.launcher` (0 done, 1 fault or failure, 6 estopped,
7 done but out of tolerance, 130 interrupted).
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from typing import Any

from ros_nodes import names
from ros_nodes.launcher import console_phase
from ros_nodes.launcher.params_file import RunOptions
from ros_nodes.launcher.phases import Launch
from sim_core.errors import HybridTunnelError

ESTOPPED_EXIT_CODE = 6
"""Exit code of a run that ended ``estopped`` (braked to rest by ``/supervisor/estop``) with
every node exiting cleanly: not a success, and not a fault either."""

OUT_OF_TOLERANCE_EXIT_CODE = 7
"""Exit code of a run that ended ``done`` with every node exiting cleanly, but whose own estimate
of its root-moment error (the summary's ``fidelity``, :mod:`sim_core.run.fidelity`) is beyond
``fidelity.tolerance``: the run's printout flags it ``OUT OF TOLERANCE``. The same code as
``simulate hybrid``'s for such a run."""


def out_of_tolerance(summary: dict[str, Any] | None) -> bool:
    """Whether a run's summary carries a fidelity estimate beyond its tolerance."""
    fidelity = (summary or {}).get("fidelity") or {}
    return bool(fidelity) and not fidelity["within_tolerance"]


def launch(options: RunOptions, printer: Callable[[str], None] = print) -> int:
    """Run one test end to end; see the module docstring. Returns the exit code."""
    run = Launch(options, printer)
    interrupted = False
    error: HybridTunnelError | None = None

    def on_signal(signum: int, frame: object) -> None:
        # A KeyboardInterrupt raised asynchronously inside a pybind call (a take, a wait) comes
        # out as a RuntimeError or SystemError: flag it, and let spin_until raise it between
        # callbacks. A signal during the shutdown itself changes nothing (it is bounded).
        run.interrupted = True
        run.interrupt_count += 1
        run.interrupt_signal = run.interrupt_signal or signal.Signals(signum).name

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            run.start()
            run.run()
        except KeyboardInterrupt:
            interrupted = True
            printer("interrupted: stopping the run (the platform returns to neutral)")
            try:
                run.stop_on_interrupt()
            except KeyboardInterrupt:
                printer("interrupted again: braking (e-stop)")
            except HybridTunnelError as exc:
                error = exc
        except HybridTunnelError as exc:
            error = exc
        finally:
            run.shutdown()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    bad_exits = {name: code for name, code in run.exit_codes.items() if code != 0}
    summary: dict[str, Any] | None = None
    try:
        if options.report and run.bag.is_dir():
            from ros_nodes import run_report

            summary = run_report.report(run, printer)
        console_phase.linger(run)
    finally:
        run.remove_firewall()  # after the console: it holds the domain while it lingers
    if error is not None:
        printer(f"run failed: {error}")
    if bad_exits:
        printer(
            "nodes that did not exit cleanly: "
            + ", ".join(f"{name} (exit code {code})" for name, code in bad_exits.items())
        )
        if -signal.SIGKILL in bad_exits.values():
            printer(
                f"(exit code -9: killed; a node the launcher had to kill at the stop first wrote "
                f"its threads' stacks to its log in {run.bag}/logs)"
            )
    if interrupted:
        return 130
    if run.state == names.ESTOPPED and error is None and not bad_exits:
        printer(f"run ended by an e-stop: {run.reason}")
        return ESTOPPED_EXIT_CODE
    if error is not None or bad_exits or run.state != names.DONE:
        if run.state == names.FAULT:
            from ros_nodes.run_report import final_reason

            printer(f"run ended in fault: {final_reason(run)}")
        return 1
    if summary is None and options.report:
        return 1
    if out_of_tolerance(summary):
        printer(
            f"run ended done but out of tolerance (exit {OUT_OF_TOLERANCE_EXIT_CODE}): its own "
            "estimate of its error is beyond fidelity.tolerance (summary.json 'fidelity')"
        )
        return OUT_OF_TOLERANCE_EXIT_CODE
    return 0
