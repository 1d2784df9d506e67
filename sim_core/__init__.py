"""Pure numerics of the hybrid wind-tunnel orchestrator: no ROS, no clock, no file I/O in kernels.

Subpackages follow the architecture, each building on those listed before it:

- ``config``: the typed schema, the nodes' options, the specimen section;
- ``structure``: the equivalent beam (FEM, modal tools, identification from a detailed model);
- ``aero``: unsteady strip aerodynamics, gusts, the static stall of a specimen's strips;
- ``model``: the model family (aircraft, the four assemblies, state spaces, washout, the
  stepper of a cut with its stall closed);
- ``loop``: the per-tick stages of the hybrid loop (load source, model, setpoints, platform);
- ``run``: the rules of a run (state machine, guard, watchdogs, fidelity, preflight);
- ``ticks``: the nodes' bookkeeping of a tick (input pairing, due ticks, the lockstep step gate);
- ``run_config``: the run config, one section per part above;
- ``hybrid``: the tick composed, its stages built once from the run config;
- ``studies``: offline simulations, flutter, stability, margins, metrics, replay, profiles;
- ``campaign``: a test matrix's points over a run config.

The exceptions, each for a reason: ``config`` takes the run's vocabulary (``run.modes``) and the
beam's section type (``structure.beam_config``); ``model.assembly`` and ``loop`` name the run
config for types; and ``run.preflight`` simulates the free flight (``studies.simulation``) to
check a run's envelope. ``errors`` (the project's exception hierarchy) is shared by all.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hybrid-tunnel")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+source"
