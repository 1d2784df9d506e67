"""The *assumed* platform: what a compensator is told (or what identification found) about the rig.

The true platform is :class:`sim_core.loop.platform_config.PlatformConfig` (what the simulated
platform does, or what a real rig does). The assumed platform is a deliberately simple model of it,
one per axis, from the command due at time ``t`` (a setpoint stamped ``t_k`` is due at ``t_k + T``,
when the loop expects the platform to be there) to the measured position::

    G(s) = gain * omega_n^2 / (s^2 + 2 zeta omega_n s + omega_n^2) * exp(-s delay_s)

with ``omega_n = 2 pi natural_frequency_hz``. ``natural_frequency_hz: null`` means no servo lag
(``G(s) = gain exp(-s delay_s)``): the model of an ideal platform, or of a drive whose velocity and
acceleration feedforward make it track a consistent command exactly. ``delay_s`` counts only the
transport delay beyond that due time (0 for the ideal platform, the ``delay_s`` of the simulated
servo otherwise).

The platform model file (YAML) holds one mapping per axis and where the numbers come from::

    heave: {delay_s: 0.012, natural_frequency_hz: 12.0, damping_ratio: 0.9, gain: 1.0}
    pitch: {delay_s: 0.012, natural_frequency_hz: 12.0, damping_ratio: 0.9, gain: 1.0}
    source: "hybrid-tunnel platform identify, 2026-12-16, record of 2 x 10 s"

``hybrid-tunnel platform identify`` writes it; the run config's compensation section takes a path
to it or the same mapping inline (:func:`assumed_platform_from_value`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from sim_core.config.schema import Validated, from_mapping, load_yaml, param, to_mapping
from sim_core.errors import ConfigError
from sim_core.loop.platform_config import PlatformConfig, ServoAxisConfig


@dataclass(frozen=True)
class AssumedAxis(Validated):
    """Assumed transfer system of one axis: delay, second-order servo, gain (module docstring)."""

    delay_s: float = param(
        0.0, description="transport delay beyond the setpoint's due time", unit="s", ge=0, le=1.0
    )
    natural_frequency_hz: float | None = param(
        None,
        description="servo natural frequency f_n (the position bandwidth); null: no servo lag",
        unit="Hz",
    )
    damping_ratio: float = param(0.7, description="servo damping ratio zeta", gt=0, le=10)
    gain: float = param(1.0, description="static gain, measured over commanded", gt=0, le=10)

    def validate(self) -> None:
        f_n = self.natural_frequency_hz
        if f_n is not None and not (math.isfinite(f_n) and f_n > 0):
            raise ConfigError(
                f"natural_frequency_hz = {f_n!r}: expected a finite number > 0 (Hz) or null"
            )

    def frequency_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """``G(j 2 pi f)`` at the given frequencies (Hz)."""
        s = 2j * np.pi * np.asarray(frequency_hz, dtype=np.complex128)
        servo = np.ones_like(s)
        if self.natural_frequency_hz is not None:
            wn = 2 * np.pi * self.natural_frequency_hz
            servo = wn**2 / (s**2 + 2 * self.damping_ratio * wn * s + wn**2)
        return np.asarray(self.gain * np.exp(-s * self.delay_s) * servo, dtype=np.complex128)

    def bandwidth_3db_hz(self) -> float | None:
        """Frequency where ``|G| / gain`` falls to ``1 / sqrt(2)`` (Hz; None without servo lag):
        ``f_n sqrt(1 - 2 zeta^2 + sqrt(4 zeta^4 - 4 zeta^2 + 2))``, ``f_n`` itself at zeta =
        1 / sqrt(2)."""
        if self.natural_frequency_hz is None:
            return None
        z2 = self.damping_ratio**2
        return self.natural_frequency_hz * math.sqrt(
            1 - 2 * z2 + math.sqrt(4 * z2 * z2 - 4 * z2 + 2)
        )

    def equivalent_delay_s(self) -> float:
        """Low-frequency group delay, the lag a slow motion sees (s): ``delay_s + 2 zeta /
        omega_n`` (the servo's phase is ``-2 zeta omega / omega_n`` to first order)."""
        if self.natural_frequency_hz is None:
            return self.delay_s
        return self.delay_s + 2 * self.damping_ratio / (2 * math.pi * self.natural_frequency_hz)

    def scaled(
        self, *, delay: float = 1.0, natural_frequency: float = 1.0, damping: float = 1.0
    ) -> AssumedAxis:
        """A copy with delay, natural frequency and damping multiplied by the given factors (a
        deliberately wrong model: ``scaled(delay=1.3, natural_frequency=0.7)``)."""
        f_n = self.natural_frequency_hz
        return dataclasses.replace(
            self,
            delay_s=self.delay_s * delay,
            natural_frequency_hz=None if f_n is None else f_n * natural_frequency,
            damping_ratio=self.damping_ratio * damping,
        )

    @classmethod
    def from_servo(cls, servo: ServoAxisConfig) -> AssumedAxis:
        """The model of a simulated servo axis from its nominal values (a servo with full velocity
        and acceleration feedforward follows a consistent command: no servo lag)."""
        ideal = servo.model == "ideal" or (
            servo.velocity_feedforward == 1.0 and servo.acceleration_feedforward == 1.0
        )
        if not ideal and (servo.velocity_feedforward, servo.acceleration_feedforward) != (0, 0):
            raise ConfigError(
                f"servo with feedforward k_v = {servo.velocity_feedforward}, k_a = "
                f"{servo.acceleration_feedforward}: expected 0 and 0 (a position servo) or 1 and "
                "1 to be described by an assumed platform"
            )
        return cls(
            delay_s=servo.delay_s,
            natural_frequency_hz=None if ideal else servo.natural_frequency_hz,
            damping_ratio=servo.damping_ratio,
        )


_AXIS = AssumedAxis()


@dataclass(frozen=True)
class AssumedPlatform(Validated):
    """The assumed heave-pitch platform: one :class:`AssumedAxis` per axis and its source."""

    heave: AssumedAxis = param(_AXIS, description="heave (m commanded to m measured)")
    pitch: AssumedAxis = param(_AXIS, description="pitch (rad commanded to rad measured)")
    source: str = param("", description="where the numbers come from (identification, preset)")

    def axes(self) -> tuple[AssumedAxis, AssumedAxis]:
        """The axes in :data:`sim_core.loop.tick.AXES` order."""
        return (self.heave, self.pitch)

    def scaled(
        self, *, delay: float = 1.0, natural_frequency: float = 1.0, damping: float = 1.0
    ) -> AssumedPlatform:
        """Both axes scaled (:meth:`AssumedAxis.scaled`), the source saying by how much."""
        factors = {"delay": delay, "natural_frequency": natural_frequency, "damping": damping}
        note = ", ".join(f"{name} x {value:g}" for name, value in factors.items() if value != 1.0)
        return AssumedPlatform(
            heave=self.heave.scaled(**factors),
            pitch=self.pitch.scaled(**factors),
            source=f"{self.source} ({note})" if note else self.source,
        )

    @classmethod
    def from_platform(cls, config: PlatformConfig, source: str = "") -> AssumedPlatform:
        """The model of a simulated platform from its nominal values
        (:meth:`AssumedAxis.from_servo`)."""
        return cls(
            heave=AssumedAxis.from_servo(config.heave_servo),
            pitch=AssumedAxis.from_servo(config.pitch_servo),
            source=source or "nominal values of the simulated platform",
        )


def assumed_platform_from_mapping(data: Any, where: str = "") -> AssumedPlatform:
    """Validate a platform model mapping (unknown keys, bounds, types rejected with the field)."""
    return from_mapping(AssumedPlatform, data, where)


def load_assumed_platform(path: str | Path) -> AssumedPlatform:
    """Read and validate a platform model file; errors name the file and the field."""
    data = load_yaml(path)
    try:
        return assumed_platform_from_mapping(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def assumed_platform_from_value(value: Any, base: Path | None = None) -> AssumedPlatform:
    """A path to a platform model file (relative to ``base``) or the same mapping inline."""
    if isinstance(value, Mapping):
        return assumed_platform_from_mapping(value)
    if isinstance(value, str | Path):
        path = Path(value)
        if not path.is_absolute() and base is not None:
            path = base / path
        if not path.is_file():
            raise ConfigError(f"platform model {str(value)!r}: no such file ({path})")
        return load_assumed_platform(path)
    raise ConfigError(f"platform model = {value!r}: expected a path or a mapping")


def assumed_platform_text(model: AssumedPlatform) -> str:
    """The platform model file's text (YAML, keys in schema order)."""
    return yaml.safe_dump(to_mapping(model), sort_keys=False)


def write_assumed_platform(path: str | Path, model: AssumedPlatform) -> Path:
    """Write the platform model file."""
    path = Path(path)
    path.write_text(assumed_platform_text(model), encoding="utf-8")
    return path
