"""Unsteady aerodynamics of thin aerofoils: Theodorsen, indicial functions, strip theory.

Modules: :mod:`~sim_core.aero.theodorsen` (C(k), exact and Jones), :mod:`~sim_core.aero.indicial`
(Wagner and Kuessner functions and their lag states), :mod:`~sim_core.aero.strip` (time-domain
strip loads in the project's signs: z up, theta nose up, lift up, moment nose up, gust up) and
:mod:`~sim_core.aero.typical_section` (Hodges and Pierce section, flutter and divergence finder).
"""

from sim_core.aero.indicial import (
    KUESSNER_JONES,
    WAGNER_JONES,
    IndicialFunction,
    lag_state_space,
    lag_state_space_semichords,
)
from sim_core.aero.strip import (
    Strip,
    StripAeroModel,
    couple_structure,
    harmonic_load_matrix,
    strip_model,
)
from sim_core.aero.theodorsen import theodorsen, theodorsen_jones
from sim_core.aero.typical_section import StabilityResult, find_flutter

__all__ = [
    "KUESSNER_JONES",
    "WAGNER_JONES",
    "IndicialFunction",
    "StabilityResult",
    "Strip",
    "StripAeroModel",
    "couple_structure",
    "find_flutter",
    "harmonic_load_matrix",
    "lag_state_space",
    "lag_state_space_semichords",
    "strip_model",
    "theodorsen",
    "theodorsen_jones",
]
