"""The nodes' bookkeeping of a tick: which inputs belong to one tick, and when a tick is due.

A node receives its inputs one message at a time, in no order across topics; these plain objects
(no clock, no ROS, fed with stamps and values) say which messages make one tick and when it may be
stepped, so that every node pairs its inputs as the offline loop does:

- :mod:`~sim_core.ticks.pairing`: the model's two inputs of one tick, each balance wrench with
  the measured state of its stamp;
- :mod:`~sim_core.ticks.platform_ticks`: when the motion platform ticks (lockstep: the ``/clock``
  and the previous setpoint), a tick's run time and the age of its setpoint;
- :mod:`~sim_core.ticks.tick_order`: the setpoint publisher's order of targets, verdicts and
  measured states (lockstep);
- :mod:`~sim_core.ticks.step_gate`: the lockstep clock's rule, a step complete when every stage
  has answered it, and the clock's tunables.

They are not the run's rules (:mod:`sim_core.run`: what faults, brakes or is stale): they decide
nothing about a run, only how its messages line up. The time base stays in
:mod:`sim_core.run.timebase`, as shared vocabulary beside the run states and modes: the rules
themselves (the guard, the hold, the watchdogs, the fidelity estimate), :mod:`msgs_py` and
:mod:`ros_nodes` use it too, and the bookkeeping here builds on the rules (a tick's setpoint age
is :func:`sim_core.run.hold.age_s`), so the time base here would make the two packages import
each other. Imports :mod:`sim_core.run`, :mod:`sim_core.loop` and :mod:`sim_core.config`.
"""
