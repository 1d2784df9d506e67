"""The hybrid loop composed: its stages built once from a run config and stepped alike.

:mod:`~sim_core.hybrid.builder` is the one place that reads a
:class:`~sim_core.run_config.RunConfig` to build the tick's stages (each stage takes its
own config section and the period); :mod:`~sim_core.hybrid.model_stage` and
:mod:`~sim_core.hybrid.setpoint_stage` are the two composite stages the nodes step (the model with
its prediction, injected faults and synchronisation watchdog; the envelope guard with the command
compensation). The offline loop (:mod:`sim_core.studies.hybrid_loop`), the ROS nodes and the
replay (:mod:`sim_core.studies.replay`) step these very objects. Imports :mod:`sim_core.loop`,
:mod:`sim_core.run`, :mod:`sim_core.model` and :mod:`sim_core.config`; never the studies.
"""
