"""The rules of a run, physics-free: plain objects stepped with the loop time, shared by the ROS
nodes and the offline runs.

:mod:`~sim_core.run.supervisor` (the run state machine), :mod:`~sim_core.run.guard` (the envelope
guard: latch, brake, stale targets), :mod:`~sim_core.run.hold` (the platform's command on late and
stale setpoints), :mod:`~sim_core.run.platform_stage` (the platform's tick with its rules),
:mod:`~sim_core.run.liveness` (readiness, heartbeats, deadlines), :mod:`~sim_core.run.watchdog`
(the detectors), :mod:`~sim_core.run.policy` (their tunables), :mod:`~sim_core.run.faults`
(fault injection at a loop time) and :mod:`~sim_core.run.preflight` (a run's envelope before it
starts). They import :mod:`sim_core.loop` and :mod:`sim_core.config`; the studies only in
preflight. Beside them, the run's vocabulary: :mod:`~sim_core.run.states` (the run states),
:mod:`~sim_core.run.modes` (clock and run mode) and :mod:`~sim_core.run.timebase` (nanoseconds
and seconds), which import nothing of the project and which ``msgs_py`` and ``ros_nodes`` use too.
The nodes' bookkeeping of a tick (which messages make one, when it is due) is
:mod:`sim_core.ticks`, above these rules.
"""
