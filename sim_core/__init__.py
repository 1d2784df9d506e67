"""Pure numerics of the hybrid wind-tunnel orchestrator: no ROS, no clock, no file I/O in kernels.

Subpackages follow the architecture, each importing only those listed before it:

- ``config``: the typed schema, the nodes' options, the specimen section;
- ``structure``: the equivalent beam (FEM, modal tools, identification from a detailed model);
- ``aero``: unsteady strip aerodynamics and gusts;
- ``model``: the model family (aircraft, the four assemblies, state spaces, washout);
- ``loop``: the per-tick stages of the hybrid loop (load source, model, setpoints, platform);
- ``run``: the rules of a run (watchdogs, preflight);
- ``ticks``: the nodes' bookkeeping of a tick (input pairing, due ticks, the lockstep step gate);
- ``run_config``: the run config, one section per part above (only ``model.assembly`` and
  ``loop.load_source`` name it, for types, and ``run.preflight`` checks one);
- ``hybrid``: the tick composed, its stages built once from the run config;
- ``studies``: offline simulations, flutter, stability, metrics, replay, motion profiles.

``errors`` (the project's exception hierarchy) is shared by all.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hybrid-tunnel")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+source"
