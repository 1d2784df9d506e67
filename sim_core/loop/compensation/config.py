"""What the compensator is told: the ``compensation:`` section of a run config.

The assumed platform is :class:`sim_core.loop.assumed_platform.AssumedPlatform` (per axis a delay,
a second-order position servo or none, and a gain): from a platform model file (what
``hybrid-tunnel platform identify`` writes), inline in the run config, or, when not given, the
true platform config's own nominal values (what a preset says).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from sim_core.config.schema import Validated, param
from sim_core.errors import ConfigError
from sim_core.loop.assumed_platform import AssumedPlatform, assumed_platform_from_value
from sim_core.loop.platform_config import PlatformConfig


@dataclass(frozen=True)
class CompensationConfig(Validated):
    """Compensation of the transfer system (delay, servo dynamics) in feedback runs."""

    enabled: bool = param(
        True, description="compensate the platform's delay and servo (false: the bare loop)"
    )
    delay: Literal["model_prediction", "extrapolation", "none"] = param(
        "model_prediction",
        description="how the delay is compensated: 'model_prediction' (the numerical "
        "substructure runs each axis's assumed delay ahead with its own model of the wing, "
        "corrected by the measured loads), 'extrapolation' (the setpoint extrapolated over the "
        "delay), 'none'. The online adaptive estimate of delay and gain was measured to lose "
        "(it diverged in every case tried) and was removed: re-identify the rig instead "
        "(platform identify, --bag from a run's own record)",
    )
    servo_inverse: bool = param(
        True, description="feed the command through the inverse of the assumed servo"
    )
    assumed_platform: AssumedPlatform | None = param(
        None,
        description="the compensator's platform model: a platform model file (path, relative "
        "to the run config) or an inline mapping {heave: {...}, pitch: {...}, source}; null: "
        "the platform config's own nominal values (sim_core.loop.assumed_platform)",
    )

    def assumed(self, platform: PlatformConfig) -> AssumedPlatform:
        """The assumed platform, defaulting to the true platform config's values."""
        return self.assumed_platform or AssumedPlatform.from_platform(platform, "platform config")

    @classmethod
    def off(cls) -> CompensationConfig:
        """No compensation: the bare loop (``--no-compensation``)."""
        return cls(enabled=False)


def resolve_assumed_platform(section: Any, base: Path | None) -> Any:
    """The ``compensation`` mapping with ``assumed_platform`` (a path to a platform model file,
    relative to ``base``, the run config's directory, or the same mapping inline) read and
    validated, for :func:`from_mapping`."""
    if not isinstance(section, dict) or section.get("assumed_platform") is None:
        return section
    try:
        assumed = assumed_platform_from_value(section["assumed_platform"], base)
    except ConfigError as exc:
        raise ConfigError(f"compensation.assumed_platform: {exc}") from None
    return {**section, "assumed_platform": assumed}
