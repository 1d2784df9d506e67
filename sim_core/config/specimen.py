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
per length, rotary inertias and point inertias), its own modal damping and its own lift slope.
A real wing differs from its equivalent beam by a few per cent in its modes (the thesis's 3D
wing against its tuned beam); a wing 10-15 % unlike its model is what a lab must expect of a new
design.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from sim_core.config.schema import Validated, param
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

    @property
    def is_model(self) -> bool:
        """Whether the specimen is exactly what the model believes."""
        return self == SpecimenConfig()
