"""Simulated heave-pitch motion platform: the virtual transfer system of a hybrid test.

The model follows the error simulators of OpenFresco and the virtual transfer system of the RTHS
benchmark: each axis (``heave`` in m, positive up; ``pitch`` in rad, positive nose-up) is

1. a pure delay of ``n_d = delay_s / period_s`` loop periods (``period_s`` the loop's, given to
   :class:`Platform`) on the command (a ring buffer);
2. a second-order servo from the delayed command ``(x_c, v_c, a_c)`` to the actuator state
   ``(x, v)``, natural frequency ``omega_n = 2 pi f_n`` (rad/s) and damping ratio ``zeta``::

       x'' = omega_n^2 (x_c - x) + 2 zeta omega_n (k_v v_c - v) + k_a a_c

   with velocity and acceleration feedforward gains ``k_v``, ``k_a`` (1 by default, as motion
   drives are tuned; 0 gives a pure position servo, whose step response is the classical one).
   Within a period the drive ramps linearly from the previously applied command to the new one
   (``command_interpolation: linear``, what interpolating drives do) or steps to it (``hold``);
   either is discretised exactly once, at configure time. Stepping makes the acceleration jump
   at every sample, inconsistent with the sampled position and velocity: fed back through the
   balance, that inconsistency destabilises the hybrid loop;
3. actuator saturation: if the exact step needs a mean acceleration beyond ``max_acceleration``
   the step is integrated at the saturated acceleration instead; then the velocity is clipped to
   ``max_velocity`` and the position to the stroke (a hard end stop: the velocity into the stop is
   zeroed);
4. measurement: position, velocity and acceleration (``a = x''`` from the equation above at the
   end of the step, or the saturated value) plus seeded gaussian noise
   (``numpy.random.default_rng(seed)``), then quantization to ``q * round(y / q)``.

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

The delay may vary (``delay_variation_s``, ``delay_jitter_s``): this tick's delay is ``delay_s +
delay_variation_s sin(2 pi t / delay_variation_period_s) + delay_jitter_s u_k`` with ``u_k``
uniform in [0, 1) from its own seeded stream, and the command is read between the two samples
around it (linear interpolation). Without them the delay line is the whole-period ring buffer.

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
import enum
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from sim_core.config.schema import Validated, from_mapping, param, to_mapping
from sim_core.errors import ConfigError
from sim_core.loop.tick import Motion, motion
from sim_core.model.statespace import zoh_matrices

_AXIS_UNIT = "m (heave) or rad (pitch)"

Vector2 = Sequence[float] | NDArray[np.float64]
"""Two values in :data:`AXES` order."""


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
        description="pure delay on the command (a whole number of periods; bounded as the "
        "assumed platform's delay)",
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
        """``ConfigError`` unless each servo's delay is a whole number of loop periods."""
        if not (math.isfinite(period_s) and period_s > 0):
            raise ConfigError(f"platform: loop period {period_s!r}: expected > 0 s")
        for name, servo in (("heave_servo", self.heave_servo), ("pitch_servo", self.pitch_servo)):
            ratio = servo.delay_s / period_s
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
                raise ConfigError(
                    f"platform.{name}.delay_s = {servo.delay_s!r}: expected a whole number of "
                    f"periods (loop.period_s = {period_s!r} s)"
                )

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


class PlatformStatus(enum.IntEnum):
    """Outcome of one platform step; larger values are worse."""

    OK = 0
    SATURATED = 1
    """An axis hit its acceleration, velocity or stroke limit."""
    NONFINITE_COMMAND = 2
    """A command was NaN or infinite; that axis kept its last finite command."""


def extrapolate_command(
    setpoint: np.ndarray, dt_s: float, limits: tuple[AxisLimits, AxisLimits], out: np.ndarray
) -> np.ndarray:
    """A late setpoint carried ``dt_s`` further along its own motion, into ``out`` (3, 2).

    The realtime platform applies at tick ``k`` the answer to its state of tick ``k - 1``; when
    that answer is late, the newest setpoint answers an older state and, held, would add a period
    of transport delay for that tick. Its position, velocity and acceleration give the motion it
    was on: ``p + v dt + a dt^2 / 2``, ``v + a dt``, ``a`` (exact for the constant-acceleration
    segment, first order in the jerk), the position clamped to the stroke. ``setpoint`` rows are
    positions, velocities, accelerations; columns :data:`AXES`.
    """
    if not dt_s >= 0.0:
        raise ValueError(f"dt_s = {dt_s}: expected >= 0 s")
    position, velocity, acceleration = setpoint
    out[0] = position + velocity * dt_s + 0.5 * acceleration * dt_s * dt_s
    out[1] = velocity + acceleration * dt_s
    out[2] = acceleration
    for axis, axis_limits in enumerate(limits):
        out[0, axis] = min(max(out[0, axis], axis_limits.stroke_min), axis_limits.stroke_max)
    return out


def servo_matrices(servo: ServoAxisConfig) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Continuous ``(A, B)`` of the servo equation (module docstring): state ``(x, v)``, input
    ``(x_c, v_c, a_c)``."""
    wn = 2.0 * math.pi * servo.natural_frequency_hz
    z = servo.damping_ratio
    a = np.array([[0.0, 1.0], [-(wn**2), -2.0 * z * wn]])
    b = np.array(
        [
            [0.0, 0.0, 0.0],
            [wn**2, 2.0 * z * wn * servo.velocity_feedforward, servo.acceleration_feedforward],
        ]
    )
    return a, b


def servo_foh(
    servo: ServoAxisConfig, period_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Exact discretization ``(Ad, G0, G1)`` for a command ramping linearly over the period from
    ``c0`` to ``c1``: ``x+ = Ad x + G0 c0 + G1 (c1 - c0)``; state ``(x, v)``, input (x_c, v_c, a_c).
    """
    a, b = servo_matrices(servo)
    block = np.zeros((8, 8))
    block[0:2, 0:2] = a * period_s
    block[0:2, 2:5] = b * period_s
    block[2:5, 5:8] = np.eye(3)
    expm = scipy.linalg.expm(block)
    return expm[0:2, 0:2], expm[0:2, 2:5], expm[0:2, 5:8]


def servo_discretization(
    servo: ServoAxisConfig, period_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ZOH discretization ``(Ad, Bd)``: state ``(x, v)``, input ``(x_c, v_c, a_c)``."""
    a, b = servo_matrices(servo)
    return zoh_matrices(np.asarray(a, dtype=float), np.asarray(b, dtype=float), period_s)


class _Axis:
    """One axis: delay line, servo, saturation and measurement (scalar arithmetic per step)."""

    def __init__(self, servo: ServoAxisConfig, limits: AxisLimits, period_s: float) -> None:
        self.ideal = servo.model == "ideal"
        self.dt = period_s
        self.n_delay = round(servo.delay_s / period_s)
        self.varying = servo.delay_varies
        n_buffer = self.n_delay + 1
        if self.varying:  # room for the longest delay and the sample after it
            longest = servo.delay_s + servo.delay_variation_s + servo.delay_jitter_s
            n_buffer = math.ceil(longest / period_s) + 2
        self.buffer = np.zeros((n_buffer, 3))
        self.head = 0
        wn = 2.0 * math.pi * servo.natural_frequency_hz
        self.wn2 = wn * wn
        self.c_v = 2.0 * servo.damping_ratio * wn
        self.kv = servo.velocity_feedforward
        self.ka = servo.acceleration_feedforward
        self.linear = servo.command_interpolation == "linear"
        if self.linear:
            ad, g0, g1 = servo_foh(servo, period_s)
            bd, b1 = g0 - g1, g1  # x+ = Ad x + (G0 - G1) c_prev + G1 c_now
        else:
            ad, bd = servo_discretization(servo, period_s)
            b1 = np.zeros((2, 3))
        self.ad = tuple(tuple(float(x) for x in row) for row in ad)
        self.bd = tuple(tuple(float(x) for x in row) for row in bd)
        self.b1 = tuple(tuple(float(x) for x in row) for row in b1)
        self.limits = limits
        self.noise_std = (
            servo.position_noise_std,
            servo.velocity_noise_std,
            servo.acceleration_noise_std,
        )
        self.quantum = servo.position_quantum
        self.x = 0.0
        self.v = 0.0
        self.last_command = (0.0, 0.0, 0.0)
        self.applied = (0.0, 0.0, 0.0)

    def reset(self, position: float) -> None:
        self.x = position
        self.v = 0.0
        self.applied = (position, 0.0, 0.0)
        self.buffer[:, 0] = position
        self.buffer[:, 1:] = 0.0
        self.head = 0
        self.last_command = (position, 0.0, 0.0)

    def _read_fractional(self, delay_periods: float) -> tuple[float, float, float]:
        """The command ``delay_periods`` (>= 0, not whole) old, linear between the samples."""
        buf = self.buffer
        n = len(buf)
        whole = math.floor(delay_periods)
        frac = delay_periods - whole
        newer = buf[(self.head - whole) % n]
        older = buf[(self.head - whole - 1) % n]
        return (
            float(newer[0] + frac * (older[0] - newer[0])),
            float(newer[1] + frac * (older[1] - newer[1])),
            float(newer[2] + frac * (older[2] - newer[2])),
        )

    def step(
        self, xc: float, vc: float, ac: float, delay_periods: float = 0.0
    ) -> tuple[float, float, float, bool, bool]:
        """Advance one period; returns true (x, v, a), saturated flag and non-finite flag.

        ``delay_periods`` is this tick's delay in periods when the delay varies (else unused).
        """
        nonfinite = not (math.isfinite(xc) and math.isfinite(vc) and math.isfinite(ac))
        if nonfinite:
            xc, vc, ac = self.last_command
        else:
            self.last_command = (xc, vc, ac)
        xd, vd, ad_ = self._delayed(xc, vc, ac, delay_periods)
        if self.ideal:
            x, v, a = xd, vd, ad_
            saturated = False
        else:
            x, v, a, saturated = self._servo(xd, vd, ad_)
        lim = self.limits
        if x > lim.stroke_max or x < lim.stroke_min:
            x = min(max(x, lim.stroke_min), lim.stroke_max)
            if (x == lim.stroke_max and v > 0.0) or (x == lim.stroke_min and v < 0.0):
                v = 0.0
            a = 0.0
            saturated = True
        if not self.ideal:
            self.x, self.v = x, v
        return x, v, a, saturated, nonfinite

    def _delayed(
        self, xc: float, vc: float, ac: float, delay_periods: float
    ) -> tuple[float, float, float]:
        """The delay line: write the newest command, read the one ``n_delay`` periods old (or
        ``delay_periods`` old, between samples, when the delay varies)."""
        buf = self.buffer
        head = self.head
        buf[head, 0] = xc
        buf[head, 1] = vc
        buf[head, 2] = ac
        if self.varying:
            delayed = self._read_fractional(delay_periods)
            self.head = (head + 1) % len(buf)
            return delayed
        tail = (head + 1) % (self.n_delay + 1)
        self.head = tail
        return float(buf[tail, 0]), float(buf[tail, 1]), float(buf[tail, 2])

    def _servo(self, xd: float, vd: float, ad_: float) -> tuple[float, float, float, bool]:
        """One period of the discrete servo under the delayed command, then the acceleration and
        velocity limits; ``(x, v, a, saturated)`` from the state ``(self.x, self.v)``, which the
        caller updates once the stroke is applied."""
        (a00, a01), (a10, a11) = self.ad
        (b00, b01, b02), (b10, b11, b12) = self.bd
        x0, v0 = self.x, self.v
        if self.linear:  # the command ramps from the previously applied one
            (c00, c01, c02), (c10, c11, c12) = self.b1
            xp, vp, ap = self.applied
            x = a00 * x0 + a01 * v0 + b00 * xp + b01 * vp + b02 * ap
            x += c00 * xd + c01 * vd + c02 * ad_
            v = a10 * x0 + a11 * v0 + b10 * xp + b11 * vp + b12 * ap
            v += c10 * xd + c11 * vd + c12 * ad_
        else:
            x = a00 * x0 + a01 * v0 + b00 * xd + b01 * vd + b02 * ad_
            v = a10 * x0 + a11 * v0 + b10 * xd + b11 * vd + b12 * ad_
        self.applied = (xd, vd, ad_)
        a = self.wn2 * (xd - x) + self.c_v * (self.kv * vd - v) + self.ka * ad_
        saturated = False
        lim = self.limits
        dt = self.dt
        a_mean = (v - v0) / dt
        if abs(a_mean) > lim.max_acceleration:
            a = math.copysign(lim.max_acceleration, a_mean)
            v = v0 + a * dt
            x = x0 + v0 * dt + 0.5 * a * dt * dt
            saturated = True
        elif abs(a) > lim.max_acceleration:
            a = math.copysign(lim.max_acceleration, a)
        if abs(v) > lim.max_velocity:
            v_new = math.copysign(lim.max_velocity, v)
            x = x0 + 0.5 * (v0 + v_new) * dt
            a = (v_new - v0) / dt if abs(v_new - v0) > 0.0 else 0.0
            v = v_new
            saturated = True
        return x, v, a, saturated


class Platform:
    """The simulated platform, a :class:`~sim_core.loop.tick.Stage`: ``step(t_s, command) ->
    (measured, status)``, both :data:`~sim_core.loop.tick.Motion`, allocation-free.

    Build once from a :class:`PlatformConfig` and the loop period ``period_s`` (s; each servo delay
    must be a whole number of it): discretization and buffers happen here. Each :meth:`step`
    writes into and returns the same measured-state buffer; :attr:`saturated` says per axis
    whether it hit a limit in that step.
    """

    def __init__(self, config: PlatformConfig, period_s: float) -> None:
        config.check_period(period_s)
        self.config = config
        self.period_s = period_s
        self._axes = tuple(
            _Axis(servo, limits, period_s)
            for servo, limits in zip(config.servos(), config.limits(), strict=True)
        )
        self._noise_std = np.array([axis.noise_std for axis in self._axes])  # (2, 3)
        self._has_noise = bool(np.any(self._noise_std > 0.0))
        self._noise = np.zeros((2, 3))
        self._rng = np.random.default_rng(config.seed)
        self._servos = config.servos()
        self._varying = any(servo.delay_varies for servo in self._servos)
        self._jitter = np.zeros(2)
        self._delay_rng = np.random.default_rng((config.seed, 1))
        self._k = 0
        self._measured = motion()
        self.saturated = np.zeros(2, dtype=bool)
        """Per axis (:data:`AXES` order): the last step hit a limit."""
        self.reset()

    @property
    def delay_periods(self) -> tuple[int, int]:
        """Pure delay of each axis in loop periods."""
        return (self._axes[0].n_delay, self._axes[1].n_delay)

    def reset(self, position: ArrayLike = (0.0, 0.0)) -> None:
        """Put both axes at rest at ``position`` (clipped to the stroke) and restart the noise."""
        pos = np.asarray(position, dtype=float).reshape(2)
        for i, axis in enumerate(self._axes):
            lim = axis.limits
            p = float(pos[i]) if math.isfinite(float(pos[i])) else 0.0
            axis.reset(min(max(p, lim.stroke_min), lim.stroke_max))
        self._rng = np.random.default_rng(self.config.seed)
        self._delay_rng = np.random.default_rng((self.config.seed, 1))
        self._k = 0
        self._measured[:] = 0.0
        self._measured[0] = [axis.x for axis in self._axes]
        self.saturated[:] = False

    def step(self, t_s: float, inp: Motion) -> tuple[Motion, PlatformStatus]:
        """Advance one period under the command ``inp`` (3, 2); the (reused) measured state.

        ``inp`` rows are position, velocity, acceleration, columns :data:`AXES` (m and rad, and
        their derivatives); ``t_s`` (s) is the loop time, which the platform does not need (it
        steps one period whenever called). The returned array is overwritten by the next call:
        copy what you keep.
        """
        measured = self._measured
        if self._has_noise:
            self._rng.standard_normal(out=self._noise)
            np.multiply(self._noise, self._noise_std, out=self._noise)
        if self._varying:
            self._delay_rng.random(out=self._jitter)
        status = PlatformStatus.OK
        for i, axis in enumerate(self._axes):
            delay_periods = self._delay_periods(i) if axis.varying else 0.0
            x, v, a, saturated, nonfinite = axis.step(
                float(inp[0][i]), float(inp[1][i]), float(inp[2][i]), delay_periods
            )
            if self._has_noise:
                x += float(self._noise[i, 0])
                v += float(self._noise[i, 1])
                a += float(self._noise[i, 2])
            q = axis.quantum
            if q > 0.0:
                x = q * round(x / q)
            measured[0, i] = x
            measured[1, i] = v
            measured[2, i] = a
            self.saturated[i] = saturated
            if nonfinite:
                status = PlatformStatus.NONFINITE_COMMAND
            elif saturated and status == PlatformStatus.OK:
                status = PlatformStatus.SATURATED
        self._k += 1
        return measured, status

    def _delay_periods(self, axis: int) -> float:
        """This tick's delay of ``axis`` in periods: ``delay_s + delay_variation_s sin(2 pi t /
        delay_variation_period_s) + delay_jitter_s u`` over the period, ``t`` the time since the
        reset and ``u`` uniform in [0, 1) (drawn for both axes every tick)."""
        servo = self._servos[axis]
        dt = self._axes[axis].dt
        phase = 2.0 * math.pi * self._k * dt / servo.delay_variation_period_s
        delay_s = (
            servo.delay_s
            + servo.delay_variation_s * math.sin(phase)
            + servo.delay_jitter_s * float(self._jitter[axis])
        )
        return max(delay_s, 0.0) / dt
