"""The specimen: the wing in the simulated tunnel as it really is, apart from what the model
believes.

A hybrid test exists because the real wing is not its model. The run config's ``wing``,
``aero`` and ``structure`` sections are what the model (the numerical substructure, the
model-side prediction) believes; the ``specimen`` section is what the simulated tunnel (the
load source) really has, as the ``platform`` section is the true rig while
``compensation.assumed_platform`` is what the compensator believes of it. Every figure against
free flight is against the specimen's own free flight.

The specimen is the model's wing unless this section changes it: its own wing file, or factors
on the model wing's bending stiffness (EI flap and lag), torsional stiffness (GJ) and mass (mass
per length, rotary inertias and point inertias), its own modal damping, its own lift slope, and a
stall that limits its lift beyond an angle of attack (a nonlinearity no linear model has).
A real wing differs from its equivalent beam by a few per cent in its modes (the thesis's 3D
wing against its tuned beam); a wing 10-15 % unlike its model is what a lab must expect of a new
design.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from sim_core.config.schema import Validated, param
from sim_core.errors import ConfigError
from sim_core.structure.beam_config import BeamConfig


@dataclass(frozen=True)
class SpecimenConfig(Validated):
    """The wing in the simulated tunnel as it really is: what the load source simulates and
    what every figure against free flight is judged by; the model believes `wing`, `aero` and
    `structure`."""

    wing: BeamConfig | None = param(
        None,
        description="the specimen's own wing: a wing config file (relative to the run config) "
        "or a mapping; null: the model's wing with the factors below",
    )
    bending_stiffness_factor: float = param(
        1.0, description="factor on the wing's EI (flap and lag) and EA", gt=0
    )
    torsion_stiffness_factor: float = param(1.0, description="factor on the wing's GJ", gt=0)
    mass_factor: float = param(
        1.0,
        description="factor on the wing's mass per length, rotary inertias and point inertias",
        gt=0,
    )
    damping_ratio: float | None = param(
        None,
        description="modal damping ratio of the specimen; null: the model's "
        "(structure.damping_ratio)",
        ge=0,
        lt=1,
    )
    lift_slope: Literal["two_pi", "finite_span"] | None = param(
        None, description="the specimen's circulatory lift slope; null: the model's (aero)"
    )
    stall_angle_deg: float | None = param(
        None,
        description="angle of attack beyond which the specimen's lift stops growing (static "
        "stall of every strip's circulatory lift, sim_core.aero.stall); null: no stall (linear)",
        unit="deg",
        gt=0,
        lt=45,
    )
    post_stall_lift_slope: float = param(
        0.0,
        description="lift slope beyond the stall as a fraction of the linear one (0: a flat "
        "plateau)",
        ge=0,
        lt=1,
    )
    trim_angle_deg: float = param(
        0.0,
        description="angle of attack of the trimmed flight the gust response is about: the "
        "stall is reached from it (only with stall_angle_deg)",
        unit="deg",
        gt=-45,
        lt=45,
    )

    def validate(self) -> None:
        if self.stall_angle_deg is not None and not abs(self.trim_angle_deg) < self.stall_angle_deg:
            raise ConfigError(
                f"specimen.trim_angle_deg = {self.trim_angle_deg:g}: expected less than "
                f"specimen.stall_angle_deg = {self.stall_angle_deg:g} in magnitude (deg; a wing "
                "trimmed beyond its stall does not fly)"
            )

    @property
    def is_model(self) -> bool:
        """Whether the specimen is exactly what the model believes."""
        return self == SpecimenConfig()
