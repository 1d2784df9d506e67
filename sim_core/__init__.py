"""Pure numerics of the hybrid wind-tunnel orchestrator: no ROS, no clock, no file I/O in kernels.

Subpackages and modules are shaped like the physics: ``structure`` (equivalent beam FEM, modal
tools), later ``aero``, ``gusts``, ``assembly``, ``statespace``, ``platform``, ``setpoints``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hybrid-tunnel")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+source"
