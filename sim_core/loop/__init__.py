"""The hybrid loop's per-tick stages: load source, numerical substructure, setpoints, platform.

Every stage is built once (discretised at the loop period) and stepped once per tick without
allocating, through the one stage protocol of :mod:`~sim_core.loop.tick`:
:mod:`~sim_core.loop.load_source` (simulated tunnel and balance),
:mod:`~sim_core.loop.substructure` (the model stage), :mod:`~sim_core.loop.setpoints` (ruckig
setpoint generation and the envelope guard) and :mod:`~sim_core.loop.simulated_platform` (the
simulated transfer system, the true platform), with :mod:`~sim_core.loop.assumed_platform` (the
assumed platform a compensator is given). Imports :mod:`sim_core.model`, :mod:`sim_core.aero` and
:mod:`sim_core.config`; never the run policy or the studies.
"""
