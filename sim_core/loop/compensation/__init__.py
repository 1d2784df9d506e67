"""Compensation of the transfer system (the platform's delay and servo dynamics).

- :mod:`~sim_core.loop.compensation.config`: the ``compensation:`` section and the assumed
  platform (what the compensator is told, or what ``platform identify`` found);
- :mod:`~sim_core.loop.compensation.prediction`: the model-side prediction (the numerical
  substructure runs the delay ahead with its own model of the wing; stage 3 of the tick);
- :mod:`~sim_core.loop.compensation.command`: setpoint to platform command, polynomial
  extrapolation over the delay and the inverse of the assumed servo (stage 5 of the tick).

An online adaptive estimate of delay and gain used to sit beside them; it diverged in every case
tried (the delay estimate ran to the servo's lag, the loop it extrapolated went unstable) and was
removed. The rig's timing is measured instead by the run's own fidelity estimate
(:mod:`sim_core.run.fidelity`: the equivalent delay of measured against wanted motion, per axis)
and corrected by identification (``platform identify``, also from a run's own record).

Each stage follows :class:`sim_core.loop.tick.Stage`. Import the modules themselves: this package
imports nothing, so that the run config can import its section without a cycle.
"""
