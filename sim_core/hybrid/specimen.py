"""The specimen's run config and parts: the wing in the tunnel built from the run config's
``specimen`` section (:mod:`sim_core.config.specimen`) over what the model believes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sim_core.aero.stall import StallLaw
from sim_core.config.specimen import SpecimenConfig
from sim_core.model.assembly import Parts, build_parts
from sim_core.run_config import RunConfig, with_changes
from sim_core.structure.beam_config import BeamConfig


def scaled_wing(
    wing: BeamConfig,
    *,
    bending: float = 1.0,
    torsion: float = 1.0,
    mass: float = 1.0,
    inertias: bool = True,
    name: str | None = None,
) -> BeamConfig:
    """``wing`` with EI (flap and lag) and EA times ``bending``, GJ times ``torsion``, the mass per
    length times ``mass`` and, with ``inertias``, every rotary and point inertia times ``mass``
    too (a wing heavier throughout)."""
    scale = mass if inertias else 1.0
    segments = tuple(
        dataclasses.replace(
            segment,
            section=dataclasses.replace(
                segment.section,
                ei_flap_nm2=segment.section.ei_flap_nm2 * bending,
                ei_lag_nm2=segment.section.ei_lag_nm2 * bending,
                gj_nm2=segment.section.gj_nm2 * torsion,
                ea_n=None if segment.section.ea_n is None else segment.section.ea_n * bending,
                mass_per_length_kg_m=segment.section.mass_per_length_kg_m * mass,
                torsional_inertia_kg_m=segment.section.torsional_inertia_kg_m * scale,
                flap_rotary_inertia_kg_m=segment.section.flap_rotary_inertia_kg_m * scale,
                lag_rotary_inertia_kg_m=segment.section.lag_rotary_inertia_kg_m * scale,
            ),
        )
        for segment in wing.segments
    )
    points = tuple(
        dataclasses.replace(
            point,
            mass_kg=point.mass_kg * scale,
            ixx_kg_m2=point.ixx_kg_m2 * scale,
            iyy_kg_m2=point.iyy_kg_m2 * scale,
            izz_kg_m2=point.izz_kg_m2 * scale,
        )
        for point in wing.point_inertias
    )
    return dataclasses.replace(
        wing, name=name or wing.name, segments=segments, point_inertias=points
    )


def specimen_config(config: RunConfig) -> RunConfig:
    """The run config of the specimen: ``config`` with its wing, modal damping and lift slope
    replaced by the ``specimen`` section's (``config`` itself when the specimen is the model)."""
    specimen = config.specimen
    if specimen.is_model:
        return config
    wing = scaled_wing(
        specimen.wing or config.wing,
        bending=specimen.bending_stiffness_factor,
        torsion=specimen.torsion_stiffness_factor,
        mass=specimen.mass_factor,
        name=f"{(specimen.wing or config.wing).name} (specimen)",
    )
    out = dataclasses.replace(config, wing=wing)
    changes: dict[str, dict[str, object]] = {}
    if specimen.damping_ratio is not None:
        changes["structure"] = {"damping_ratio": specimen.damping_ratio}
    if specimen.lift_slope is not None:
        changes["aero"] = {"lift_slope": specimen.lift_slope}
    return with_changes(out, **changes) if changes else out


def specimen_parts(config: RunConfig, model_parts: Parts | None = None) -> Parts:
    """The specimen's parts (``model_parts``, or the model's built, when it is the model), with
    its stall when it has one (:attr:`sim_core.model.assembly.Parts.stall`)."""
    if config.specimen.is_model:
        return model_parts or build_parts(config)
    parts = build_parts(specimen_config(config))
    stall = specimen_stall(config.specimen)
    return parts if stall is None else dataclasses.replace(parts, stall=stall)


def specimen_stall(specimen: SpecimenConfig) -> StallLaw | None:
    """The specimen's stall law (None: linear lift)."""
    if specimen.stall_angle_deg is None:
        return None
    return StallLaw(
        angle_rad=math.radians(specimen.stall_angle_deg),
        post_stall_slope=specimen.post_stall_lift_slope,
        trim_angle_rad=math.radians(specimen.trim_angle_deg),
    )


def still_air(parts: Parts) -> Parts:
    """``parts`` with the wind off: the strips keep their apparent mass, every load that grows
    with the airspeed (circulatory lift, apparent-mass damping, the gust) is zero, and so is the
    stall (no lift to lose)."""
    aero = parts.aero
    zero = np.zeros_like
    off = dataclasses.replace(
        aero,
        speed_m_s=0.0,
        damping=zero(aero.damping),
        stiffness=zero(aero.stiffness),
        lag_output=zero(aero.lag_output),
        gust_feedthrough=zero(aero.gust_feedthrough),
        lift_per_rad=zero(aero.lift_per_rad),
    )
    return dataclasses.replace(parts, aero=off, stall=None)
