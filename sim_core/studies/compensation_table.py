"""The compensation's acceptance cases: rigs, a wing that differs from its model, the table.

Every case runs the default gust offline (:func:`sim_core.studies.simulation.simulate_hybrid`)
with the simulated tunnel's wing *as built* (:func:`wing_as_built`: its stiffnesses and mass a
little off the model's beam, as a real wing differs from its equivalent beam) against the free
flight of that wing, so the model-side prediction never sees its own wing. The compensator's
platform model is the rig's own, as identification gives it (delay to the loop period, the
natural frequency within 5 %: ``IDENTIFIED``), or 30 % wrong in delay and bandwidth (``WRONG``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from sim_core.hybrid.specimen import scaled_wing
from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.loop.compensation.config import CompensationConfig
from sim_core.loop.platform_config import PlatformConfig
from sim_core.model.assembly import Parts, build_parts
from sim_core.run_config import RunConfig
from sim_core.structure.beam_config import BeamConfig
from sim_core.studies.simulation import simulate_hybrid

RIGS = ("default", "electric_hexapod", "servo_hydraulic")
IDENTIFIED = {"delay_scale": 1.0, "bandwidth_scale": 0.95}
"""What ``platform identify`` achieves (delay within half a period, bandwidth within 5 %)."""
WRONG = {"delay_scale": 0.7, "bandwidth_scale": 0.7}
"""The model kept 30 % wrong (low) in delay and bandwidth."""
ERRORS = ("moment_x_nm", "heave_m", "pitch_rad")


def rig(name: str) -> PlatformConfig:
    """The platform preset ``name`` (``PlatformConfig.preset``)."""
    return PlatformConfig.preset(name)


def wing_as_built(
    wing: BeamConfig, *, bending: float = 1.03, torsion: float = 0.97, mass: float = 1.01
) -> BeamConfig:
    """The wing with EI (flap and lag) times ``bending``, GJ times ``torsion`` and the mass per
    length times ``mass``: on the thesis beam the first five modes move by +1.0, +1.1, -1.5,
    +1.3 and +1.0 % (modes within 2 %, as the 3D wing differs from its beam)."""
    return scaled_wing(
        wing,
        bending=bending,
        torsion=torsion,
        mass=mass,
        inertias=False,
        name=f"{wing.name} as built",
    )


def tunnel_parts(config: RunConfig) -> Parts:
    """The simulated tunnel's wing: :func:`wing_as_built` of the config's wing."""
    return build_parts(dataclasses.replace(config, wing=wing_as_built(config.wing)))


def case(
    config: RunConfig,
    rig_name: str,
    *,
    compensation: CompensationConfig | None = None,
    delay_scale: float = 1.0,
    bandwidth_scale: float = 1.0,
    parts: Parts | None = None,
    tunnel: Parts | None = None,
) -> dict[str, Any]:
    """One run: the rig, the compensator told the rig's delay and natural frequency times
    ``delay_scale`` and ``bandwidth_scale``, the wing as built in the tunnel; normalised peak
    errors and the fault."""
    platform = rig(rig_name)
    comp = compensation or CompensationConfig()
    if comp.enabled and (delay_scale, bandwidth_scale) != (1.0, 1.0):
        wrong = AssumedPlatform.from_platform(platform).scaled(
            delay=delay_scale, natural_frequency=bandwidth_scale
        )
        comp = dataclasses.replace(comp, assumed_platform=wrong)
    run = dataclasses.replace(config, platform=platform, compensation=comp)
    result = simulate_hybrid(run, parts, tunnel_parts=tunnel or tunnel_parts(config))
    s = result.summary
    return {
        "rig": rig_name,
        "compensation": comp.delay if comp.enabled else "none",
        "delay_scale": delay_scale,
        "bandwidth_scale": bandwidth_scale,
        **{name: s[f"vs_freeflight_{name}"]["normalized_peak_error"] for name in ERRORS},
        "fault": s["fault"],
    }
