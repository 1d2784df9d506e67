"""The motion platform's configuration: per axis the transfer system (delay, servo, saturation,
measurement) and the envelope, and the presets that look like real rigs.

The simulated rig that follows this configuration is :mod:`sim_core.loop.simulated_platform`
(its model is written out there); the envelope (stroke, velocity, acceleration and jerk limits,
:class:`AxisLimits`) is what the setpoints, the guard and the watchdogs keep to, whatever the rig.

Per-axis quantities are in the SI unit of the axis: m, m/s, m/s^2, m/s^3 for heave and rad,
rad/s, rad/s^2, rad/s^3 for pitch; the field names say which derivative (``max_velocity``) and
the descriptions say the unit.

:meth:`PlatformConfig.ideal` builds the identity transfer system (no delay, no noise, no
quantization, measured state = command), with which the coupled hybrid model must reproduce the
free-flight reference exactly.

Default values (a small electric hexapod carrying a 1.5 m span wing model in an open-jet tunnel;
they are defaults, not measurements of a particular machine):

- heave stroke +-0.10 m, 1.0 m/s, 20 m/s^2 (2 g), 1000 m/s^3: a 5 Hz heave of +-20 mm (above the
  aircraft's short-period and gust band) needs 0.63 m/s, 20 m/s^2 and 630 m/s^3;
- pitch +-15 deg (0.2618 rad), 3 rad/s, 100 rad/s^2, 5000 rad/s^3: a 5 Hz pitch of +-0.1 rad
  needs 3.1 rad/s, 99 rad/s^2 and 3100 rad/s^3; beyond 15 deg the wing stalls anyway;
- servo 40 Hz, zeta = 0.7: closed-loop position bandwidth of small electric hexapods is a few tens
  of Hz; 40 Hz is about ten times the first wing bending mode (4.2 Hz), so the servo phase lag there
  is about 8 deg;
- delay 1 ms = 1 period at 1 kHz: one period of fieldbus transport (the drive's own cycle is
  within the interpolation). With the thesis wing the loop stays stable up to about 2 ms of
  total transport delay (``hybrid-tunnel simulate hybrid`` reports the margin), so this is a
  requirement on the real platform, not only a default;
- noise 1 um and 10 urad (position), 1 mm/s and 1 mrad/s (velocity), 0.02 m/s^2 and 0.05 rad/s^2
  (acceleration); quantization 0.1 um and 1 urad (encoder resolution); seed 0.

Presets (:meth:`PlatformConfig.preset`, ``platform: {preset: NAME, ...overrides}`` in a run config):

- ``default``: the defaults above (a drive with full feedforward: it tracks a consistent command
  exactly, 1 ms late);
- ``ideal``: :meth:`PlatformConfig.ideal`;
- ``electric_hexapod``: 5 ms delay, 20 Hz position servo, zeta 0.7; heave 0.5 m/s, 10 m/s^2;
  pitch 1 rad/s, 20 rad/s^2;
- ``servo_hydraulic``: 12 ms delay, 12 Hz position servo, zeta 0.9; heave 0.3 m/s, 15 m/s^2;
  pitch 1.5 rad/s, 40 rad/s^2.

Both rigs are position servos (no velocity or acceleration feedforward: the rig is sent a position
and its own loop follows it), default strokes, jerk limits and measurement noise. Where the numbers
come from: delays and bandwidths inside the ranges reported for the rigs of real-time hybrid testing
(electric hexapods 5-15 ms and 10-25 Hz, servo-hydraulic 10-30 ms and 5-15 Hz; for scale, a
passivity-based adaptive delay compensation, doi:10.1177/0959651820945515, corrected a phase lag of
35.6 deg at 10 Hz, i.e. about 10 ms, on its rig). Servo order: Merritt (Hydraulic Control Systems,
1967) reduces a hydraulic position servo with a fast valve to an integrator and the second-order oil
column; closed by a proportional loop well below that resonance, the command to position response is
a low-order lag, taken here as second order; the same form serves the electric drive. Damping: 0.7
for the electric drive, the usual tuning of a position loop, whose -3 dB bandwidth is then about
f_n; 0.9 for the hydraulic rig, kept well damped below its oil-column resonance. These two dampings
and the saturations are this project's choices for a small rig carrying a 1.5 m wing, not
measurements of a particular machine: the hydraulic velocity is valve-flow-limited (0.3 m/s), its
acceleration force-limited higher than the electric hexapod's (about 1 g); both are at least twice
what the default gust needs (0.13 m/s, 1.9 m/s^2, 0.11 rad/s, 5.6 rad/s^2). Identify the real rig
(``hybrid-tunnel platform identify``) rather than trusting a preset.

"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from sim_core.config.schema import Validated, from_mapping, param, to_mapping
from sim_core.errors import ConfigError

_AXIS_UNIT = "m (heave) or rad (pitch)"

Vector2 = Sequence[float] | NDArray[np.float64]
"""Two values in :data:`AXES` order."""


def delay_periods(delay_s: float, period_s: float) -> tuple[int, float]:
    """A delay as whole loop periods and the fraction of one more, ``(n, f)`` with
    ``delay_s = (n + f) period_s`` and ``0 <= f < 1``; within 1e-9 (relative) of a whole number
    it is that number (``f = 0``), so 0.003 s at 1 kHz is 3 periods despite the float."""
    ratio = delay_s / period_s
    nearest = round(ratio)
    if abs(ratio - nearest) <= 1e-9 * max(1.0, ratio):
        return nearest, 0.0
    whole = math.floor(ratio)
    return whole, ratio - whole


@dataclass(frozen=True)
class AxisLimits(Validated):
    """Kinematic envelope of one platform axis (also the setpoint generator's envelope)."""

    stroke_min: float = param(-0.1, description="lower end of the stroke", unit=_AXIS_UNIT, lt=0)
    stroke_max: float = param(0.1, description="upper end of the stroke", unit=_AXIS_UNIT, gt=0)
    max_velocity: float = param(1.0, description="velocity limit", unit=_AXIS_UNIT + " per s", gt=0)
    max_acceleration: float = param(
        20.0, description="acceleration limit", unit=_AXIS_UNIT + " per s^2", gt=0
    )
    max_jerk: float = param(1000.0, description="jerk limit", unit=_AXIS_UNIT + " per s^3", gt=0)

    @classmethod
    def heave_default(cls) -> AxisLimits:
        """Default heave envelope: +-0.1 m, 1 m/s, 20 m/s^2, 1000 m/s^3 (module docstring)."""
        return cls()

    @classmethod
    def pitch_default(cls) -> AxisLimits:
        """Default pitch envelope: +-15 deg, 3 rad/s, 100 rad/s^2, 5000 rad/s^3."""
        stroke = math.radians(15.0)
        return cls(
            stroke_min=-stroke,
            stroke_max=stroke,
            max_velocity=3.0,
            max_acceleration=100.0,
            max_jerk=5000.0,
        )


@dataclass(frozen=True)
class ServoAxisConfig(Validated):
    """Transfer-system model of one axis: servo, delay, measurement noise and quantization."""

    model: Literal["second_order", "ideal"] = param(
        "second_order", description="'second_order' servo, or 'ideal': measured state = command"
    )
    natural_frequency_hz: float = param(
        40.0, description="servo natural frequency f_n", unit="Hz", gt=0
    )
    damping_ratio: float = param(0.7, description="servo damping ratio zeta", gt=0)
    velocity_feedforward: float = param(
        1.0, description="velocity feedforward gain k_v", ge=0, le=1
    )
    acceleration_feedforward: float = param(
        1.0, description="acceleration feedforward gain k_a", ge=0, le=1
    )
    delay_s: float = param(
        0.001,
        description="pure delay on the command (not a whole number of periods: read between "
        "the two samples around it; bounded as the assumed platform's delay)",
        unit="s",
        ge=0,
        le=1.0,
    )
    delay_variation_s: float = param(
        0.0,
        description="amplitude of a slow sinusoidal variation of the delay about delay_s "
        "(fractional delays interpolate the command; the linear stability analysis uses "
        "delay_s only)",
        unit="s",
        ge=0,
    )
    delay_variation_period_s: float = param(
        10.0, description="period of the delay variation", unit="s", gt=0
    )
    delay_jitter_s: float = param(
        0.0,
        description="random extra delay of each tick, uniform in [0, delay_jitter_s] (seeded "
        "with the platform's seed, its own stream)",
        unit="s",
        ge=0,
    )
    command_interpolation: Literal["linear", "hold"] = param(
        "linear",
        description="how the drive applies a new command over the period: 'linear' ramps from "
        "the previous command (what interpolating drives do; keeps the acceleration continuous), "
        "'hold' steps to it",
    )
    position_noise_std: float = param(
        1e-6, description="std of the position measurement noise", unit=_AXIS_UNIT, ge=0
    )
    velocity_noise_std: float = param(
        1e-3, description="std of the velocity measurement noise", unit=_AXIS_UNIT + " per s", ge=0
    )
    acceleration_noise_std: float = param(
        0.02, description="std of the acceleration noise", unit=_AXIS_UNIT + " per s^2", ge=0
    )
    position_quantum: float = param(
        1e-7, description="position measurement resolution (0: none)", unit=_AXIS_UNIT, ge=0
    )

    def validate(self) -> None:
        if self.delay_variation_s > self.delay_s:
            raise ConfigError(
                f"delay_variation_s = {self.delay_variation_s!r}: expected <= delay_s = "
                f"{self.delay_s!r} s (the delay stays >= 0)"
            )

    @property
    def delay_varies(self) -> bool:
        """Whether the delay changes from tick to tick (variation or jitter configured)."""
        return self.delay_variation_s > 0.0 or self.delay_jitter_s > 0.0

    @classmethod
    def heave_default(cls) -> ServoAxisConfig:
        """Default heave servo (module docstring)."""
        return cls()

    @classmethod
    def pitch_default(cls) -> ServoAxisConfig:
        """Default pitch servo (module docstring)."""
        return cls(
            position_noise_std=1e-5,
            velocity_noise_std=1e-3,
            acceleration_noise_std=0.05,
            position_quantum=1e-6,
        )

    @classmethod
    def ideal(cls) -> ServoAxisConfig:
        """Perfect tracking: no delay, no noise, no quantization, measured state = command."""
        return cls(
            model="ideal",
            delay_s=0.0,
            position_noise_std=0.0,
            velocity_noise_std=0.0,
            acceleration_noise_std=0.0,
            position_quantum=0.0,
        )


# Frozen (immutable) config instances, safe as shared dataclass defaults.
_HEAVE_SERVO = ServoAxisConfig.heave_default()
_PITCH_SERVO = ServoAxisConfig.pitch_default()
_HEAVE_LIMITS = AxisLimits.heave_default()
_PITCH_LIMITS = AxisLimits.pitch_default()


@dataclass(frozen=True)
class PlatformConfig(Validated):
    """The simulated heave-pitch platform: one servo and one envelope per axis (the loop period
    is the loop's, given to :class:`Platform`)."""

    heave_servo: ServoAxisConfig = param(_HEAVE_SERVO, description="heave transfer system")
    pitch_servo: ServoAxisConfig = param(_PITCH_SERVO, description="pitch transfer system")
    heave_limits: AxisLimits = param(_HEAVE_LIMITS, description="heave envelope")
    pitch_limits: AxisLimits = param(_PITCH_LIMITS, description="pitch envelope")
    seed: int = param(0, description="seed of the measurement noise generator", ge=0)

    def check_period(self, period_s: float) -> None:
        """``ConfigError`` unless the loop period is a finite time > 0 (a delay need not be a
        whole number of periods: :func:`delay_periods`)."""
        if not (math.isfinite(period_s) and period_s > 0):
            raise ConfigError(f"platform: loop period {period_s!r}: expected > 0 s")

    @classmethod
    def ideal(cls) -> PlatformConfig:
        """Identity transfer system (measured state = command), default envelopes, no noise."""
        return cls(
            heave_servo=ServoAxisConfig.ideal(),
            pitch_servo=ServoAxisConfig.ideal(),
        )

    @classmethod
    def preset(cls, name: str) -> PlatformConfig:
        """A platform that looks like a kind of rig: one of :data:`PRESETS` (module docstring)."""
        try:
            build = _PRESET_BUILDERS[name]
        except KeyError:
            raise ConfigError(
                f"platform.preset = {name!r}: expected one of {', '.join(PRESETS)}"
            ) from None
        return build()

    def servos(self) -> tuple[ServoAxisConfig, ServoAxisConfig]:
        """Servo configs in :data:`AXES` order."""
        return (self.heave_servo, self.pitch_servo)

    def with_servos(self, **axes: Mapping[str, Any]) -> PlatformConfig:
        """A copy with some fields of some axes' servos changed (validated again), e.g.
        ``with_servos(heave={"delay_s": 0.006}, pitch={"natural_frequency_hz": 10.0})``."""
        changes = {}
        for axis, fields in axes.items():
            servo = getattr(self, f"{axis}_servo")
            changes[f"{axis}_servo"] = dataclasses.replace(servo, **fields)
        return dataclasses.replace(self, **changes)

    def limits(self) -> tuple[AxisLimits, AxisLimits]:
        """Envelopes in :data:`AXES` order."""
        return (self.heave_limits, self.pitch_limits)

    def noise_free(self) -> PlatformConfig:
        """The same platform with exact measurement: no position, velocity or acceleration noise
        and no position quantisation (studies that judge a decay or a growth by eye of a curve)."""

        def quiet(servo: ServoAxisConfig) -> ServoAxisConfig:
            return dataclasses.replace(
                servo,
                position_noise_std=0.0,
                velocity_noise_std=0.0,
                acceleration_noise_std=0.0,
                position_quantum=0.0,
            )

        return dataclasses.replace(
            self, heave_servo=quiet(self.heave_servo), pitch_servo=quiet(self.pitch_servo)
        )


def _position_servo(
    natural_frequency_hz: float, damping_ratio: float, delay_s: float, pitch: bool
) -> ServoAxisConfig:
    """A position servo (no velocity or acceleration feedforward) with the default noise."""
    noise = ServoAxisConfig.pitch_default() if pitch else ServoAxisConfig.heave_default()
    return dataclasses.replace(
        noise,
        natural_frequency_hz=natural_frequency_hz,
        damping_ratio=damping_ratio,
        velocity_feedforward=0.0,
        acceleration_feedforward=0.0,
        delay_s=delay_s,
    )


def _rig(
    natural_frequency_hz: float,
    damping_ratio: float,
    delay_s: float,
    heave: tuple[float, float],
    pitch: tuple[float, float],
) -> PlatformConfig:
    """A rig preset: position servos on both axes, velocity and acceleration limits of each axis
    (``(max_velocity, max_acceleration)``), default strokes and jerk limits."""
    return PlatformConfig(
        heave_servo=_position_servo(natural_frequency_hz, damping_ratio, delay_s, pitch=False),
        pitch_servo=_position_servo(natural_frequency_hz, damping_ratio, delay_s, pitch=True),
        heave_limits=dataclasses.replace(
            _HEAVE_LIMITS, max_velocity=heave[0], max_acceleration=heave[1]
        ),
        pitch_limits=dataclasses.replace(
            _PITCH_LIMITS, max_velocity=pitch[0], max_acceleration=pitch[1]
        ),
    )


_PRESET_BUILDERS: dict[str, Callable[[], PlatformConfig]] = {
    "default": PlatformConfig,
    "ideal": PlatformConfig.ideal,
    "electric_hexapod": lambda: _rig(20.0, 0.7, 0.005, heave=(0.5, 10.0), pitch=(1.0, 20.0)),
    "servo_hydraulic": lambda: _rig(12.0, 0.9, 0.012, heave=(0.3, 15.0), pitch=(1.5, 40.0)),
}
PRESETS = tuple(_PRESET_BUILDERS)
"""Names accepted by :meth:`PlatformConfig.preset` and by ``platform: {preset: NAME}``."""


def _merged(base: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in changes.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = _merged(merged[key], value)
        else:
            merged[key] = value
    return merged


def platform_config_from_mapping(data: Any, where: str = "platform") -> PlatformConfig:
    """A platform section: plain fields, or ``preset: NAME`` with fields that override it (nested
    mappings override field by field: ``{preset: servo_hydraulic, heave_servo: {delay_s: 0.02}}``
    changes only the heave delay)."""
    if not isinstance(data, Mapping) or "preset" not in data:
        return from_mapping(PlatformConfig, data, where)
    changes = dict(data)
    name = changes.pop("preset")
    if not isinstance(name, str):
        raise ConfigError(f"{where}.preset = {name!r}: expected one of {', '.join(PRESETS)}")
    try:
        preset = PlatformConfig.preset(name)
    except ConfigError:
        raise ConfigError(
            f"{where}.preset = {name!r}: expected one of {', '.join(PRESETS)}"
        ) from None
    return from_mapping(PlatformConfig, _merged(to_mapping(preset), changes), where)
