"""The configuration of a whole test: wing, aircraft, aerodynamics, flight, gust, platform, balance,
model, loop and the injected faults, one typed section each (schema in ``docs/run_config.md``).

``wing`` is either a path to a wing config (relative to the run config's directory, or a file
shipped in ``sim_core/data``) or an inline wing mapping; everything else is inline. The shipped
default, ``sim_core/data/default_run.yaml``, is the thesis wing on the thesis aircraft at 20 m/s
in a 1-cosine gust on the default simulated platform.

It assembles the sections of the parts (aero, loop, model, run, structure, ticks) and so sits above
them, at the top of :mod:`sim_core`, below only the tick's builder (:mod:`sim_core.hybrid`) and
the studies; :mod:`sim_core.config` keeps the schema it is written in.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from sim_core.aero.gusts import GustConfig
from sim_core.config import node_options
from sim_core.config.schema import Validated, describe, from_mapping, load_yaml, param, to_mapping
from sim_core.config.specimen import SpecimenConfig
from sim_core.errors import ConfigError
from sim_core.loop.compensation.config import CompensationConfig, resolve_assumed_platform
from sim_core.loop.platform_config import PlatformConfig, platform_config_from_mapping
from sim_core.model.aircraft import AircraftConfig, helmbold_lift_slope
from sim_core.run.faults import FaultInjection
from sim_core.run.fidelity import FidelityConfig
from sim_core.run.guard import GuardConfig
from sim_core.run.hold import HoldConfig
from sim_core.run.policy import OverrunConfig, TrackingConfig
from sim_core.run.supervisor import SupervisorConfig
from sim_core.structure.beam_config import (
    BeamConfig,
    beam_config_from_mapping,
    beam_config_to_mapping,
    load_beam_config,
)
from sim_core.ticks.step_gate import LockstepConfig

DATA_DIR = Path(__file__).resolve().parent / "data"
DEFAULT_RUN_CONFIG = DATA_DIR / "default_run.yaml"


@dataclass(frozen=True)
class AeroConfig(Validated):
    """Unsteady strip theory on the wing (Theodorsen via Jones' Wagner and Kuessner states)."""

    density_kg_m3: float = param(1.225, description="air density", unit="kg/m^3", gt=0)
    lift_slope: Literal["two_pi", "finite_span"] = param(
        "finite_span",
        description="circulatory lift slope: 2 pi (thin aerofoil) or the Helmbold finite-span "
        "value of aspect_ratio",
    )
    lift_slope_factor: float = param(
        1.0,
        description="factor on the lift slope chosen by lift_slope (a value identified on the "
        "rig, hybrid-tunnel specimen identify)",
        gt=0,
    )
    aspect_ratio: float = param(7.5, description="wing aspect ratio (Table 3.7)", gt=0)
    n_strips: int = param(15, description="aerodynamic strips along the half span", ge=1, le=200)

    def lift_slope_per_rad(self) -> float:
        if self.lift_slope == "two_pi":
            return 2 * math.pi * self.lift_slope_factor
        return helmbold_lift_slope(self.aspect_ratio) * self.lift_slope_factor


@dataclass(frozen=True)
class StructureConfig(Validated):
    n_modes: int = param(5, description="clamped-wing modes retained", ge=1, le=40)
    damping_ratio: float = param(0.02, description="modal damping ratio of the wing", ge=0, lt=1)


@dataclass(frozen=True)
class FlightConfig(Validated):
    speed_m_s: float = param(
        20.0,
        description="airspeed of trimmed level flight (Open Jet Facility 15-25 m/s)",
        unit="m/s",
        gt=0,
    )


@dataclass(frozen=True)
class BalanceConfig(Validated):
    """The balance: the simulated device (bias, seeded white noise, the fixture between it and the
    wing, its calibration) and its processing into the wrench (calibration, tare, the fixture's
    inertial tare, a first-order low-pass): sim_core.loop.balance."""

    force_noise_std_n: float = param(0.0, description="force noise (std)", unit="N", ge=0)
    moment_noise_std_nm: float = param(0.0, description="moment noise (std)", unit="N m", ge=0)
    force_bias_n: float = param(0.0, description="bias added to every force", unit="N")
    moment_bias_nm: float = param(0.0, description="bias added to every moment", unit="N m")
    cutoff_hz: float = param(0.0, description="low-pass cut-off (0: no filter)", unit="Hz", ge=0)
    seed: int = param(1, description="seed of the noise generator", ge=0)
    calibration: tuple[float, ...] = param(
        (),
        description="calibration matrix C, 36 numbers row by row: the wrench [Fx Fy Fz Mx My Mz] "
        "= C (readings - zero), the readings the balance's six channels; empty: identity "
        "(the readings are the wrench)",
    )
    tare_ticks: int = param(
        0,
        description="a tare at rest: the mean of the first this many readings of a run (the "
        "platform at rest) is the zero; 0: no tare (zero 0)",
        ge=0,
    )
    fixture_mass_kg: float = param(
        0.0,
        description="mass of the fixture between the balance and the wing (it moves with the "
        "platform and loads the balance with its inertia)",
        unit="kg",
        ge=0,
    )
    fixture_x_m: float = param(
        0.0, description="the fixture's centre of mass aft of the balance reference point", unit="m"
    )
    fixture_iyy_kg_m2: float = param(
        0.0,
        description="the fixture's pitch inertia about its centre of mass",
        unit="kg m^2",
        ge=0,
    )
    fixture_tare: bool = param(
        True,
        description="subtract the fixture's inertial load (its mass, centre and inertia above "
        "times the platform's measured acceleration) from the wrench",
    )

    def validate(self) -> None:
        if self.calibration and len(self.calibration) != 36:
            raise ConfigError(
                f"balance.calibration: {len(self.calibration)} numbers: expected 36 (a 6 x 6 "
                "matrix, row by row) or none"
            )
        if self.calibration:
            import numpy as np

            matrix = np.array(self.calibration).reshape(6, 6)
            if not np.all(np.isfinite(matrix)) or np.linalg.cond(matrix) > 1e12:
                raise ConfigError(
                    "balance.calibration: expected a finite, invertible 6 x 6 matrix (condition "
                    "number at most 1e12)"
                )


@dataclass(frozen=True)
class ModelOptions(Validated):
    """How the model node turns measured loads into the platform's target."""

    inertia_compensation: bool = param(
        True,
        description="subtract the wing's rigid-body inertia from the measured wrench using the "
        "measured platform acceleration and carry that mass in the numerical substructure",
    )
    heave_washout_s: float = param(
        0.0,
        description="time constant 1/omega of a critically damped second-order high-pass "
        "(washout) on the heave target; "
        "0: none. Runs longer than about 20 s need one (10 s suggested): the heave is neutrally "
        "stable at constant airspeed and the platform's measurement noise makes it wander "
        "(sim_core.model.washout)",
        unit="s",
        ge=0,
    )
    state_bound: float = param(
        1.0e3,
        description="largest |state| of the model before it is declared diverged",
        gt=0,
    )


@dataclass(frozen=True)
class LoopConfig(Validated):
    period_s: float = param(0.001, description="control loop period", unit="s", gt=0, le=0.1)
    duration_s: float = param(2.0, description="run duration", unit="s", gt=0)


@dataclass(frozen=True)
class RunConfig(Validated):
    """A whole test. ``wing`` is resolved to a :class:`BeamConfig` on load."""

    wing: BeamConfig = param(
        description="the test wing (equivalent beam), as the model believes it"
    )
    aircraft: AircraftConfig = param(description="the rest of the aircraft")
    gust: GustConfig = param(description="the gust")
    aero: AeroConfig = param(AeroConfig(), description="aerodynamics")
    structure: StructureConfig = param(StructureConfig(), description="modal truncation")
    flight: FlightConfig = param(FlightConfig(), description="flight condition")
    specimen: SpecimenConfig = param(
        SpecimenConfig(),
        description="the wing in the simulated tunnel as it really is (sim_core.config.specimen)",
    )
    platform: PlatformConfig = param(PlatformConfig(), description="the motion platform")
    balance: BalanceConfig = param(BalanceConfig(), description="the simulated balance")
    model: ModelOptions = param(ModelOptions(), description="numerical substructure options")
    compensation: CompensationConfig = param(
        CompensationConfig(), description="compensation of the platform's delay and servo"
    )
    loop: LoopConfig = param(LoopConfig(), description="loop period and duration")
    supervisor: SupervisorConfig = param(
        SupervisorConfig(), description="the supervisor's watchdogs and reactions"
    )
    guard: GuardConfig = param(GuardConfig(), description="the setpoint publisher's guard")
    hold: HoldConfig = param(HoldConfig(), description="the platform on late and stale setpoints")
    tracking: TrackingConfig = param(
        TrackingConfig(), description="the platform's following-error watchdog"
    )
    overrun: OverrunConfig = param(
        OverrunConfig(), description="the realtime platform's loop-timing watchdog"
    )
    lockstep: LockstepConfig = param(LockstepConfig(), description="the lockstep clock")
    fidelity: FidelityConfig = param(
        FidelityConfig(), description="the tolerance on the run's own estimated error"
    )
    faults: FaultInjection = param(
        FaultInjection(), description="faults injected at a loop time (drills, tests; off)"
    )

    def validate(self) -> None:
        self.platform.check_period(self.loop.period_s)
        self.guard.check_envelope(self.platform.limits())

    @property
    def n_steps(self) -> int:
        return round(self.loop.duration_s / self.loop.period_s)


def _resolve_wing(value: Any, base: Path | None) -> BeamConfig:
    if isinstance(value, Mapping):
        try:
            return beam_config_from_mapping(value)
        except ConfigError as exc:
            raise ConfigError(f"wing.{exc}") from None
    if not isinstance(value, str):
        raise ConfigError(f"wing = {value!r}: expected a path to a wing config or a mapping")
    candidates = [Path(value)] if Path(value).is_absolute() else []
    if base is not None:
        candidates.append(base / value)
    candidates.append(DATA_DIR / value)
    for path in candidates:
        if path.is_file():
            return load_beam_config(path)
    raise ConfigError(
        f"wing = {value!r}: no such file (looked in {', '.join(map(str, candidates))})"
    )


def _drop_platform_period(data: dict[str, Any]) -> None:
    """Accept the removed key ``platform.period_s`` (configs and bags before the loop period was
    held once) when it equals ``loop.period_s``, with a :class:`DeprecationWarning`; any other
    value is a ``ConfigError``."""
    platform = data.get("platform")
    if not isinstance(platform, Mapping) or "period_s" not in platform:
        return
    platform = dict(platform)
    old = platform.pop("period_s")
    loop = data.get("loop")
    period = LoopConfig.period_s
    if isinstance(loop, Mapping) and isinstance(loop.get("period_s"), int | float):
        period = loop["period_s"]
    if not isinstance(old, int | float) or abs(old - period) > 1e-12 * max(1.0, abs(period)):
        raise ConfigError(
            f"platform.period_s = {old!r}: removed; the loop period is loop.period_s "
            f"(= {period!r} s): drop the key or make it equal"
        )
    warnings.warn(
        "platform.period_s is deprecated (the loop period is loop.period_s): drop the key",
        DeprecationWarning,
        stacklevel=3,
    )
    data["platform"] = platform


def run_config_from_mapping(data: Any, base: Path | None = None) -> RunConfig:
    """A :class:`RunConfig` from plain data (YAML); ``wing`` resolved against ``base``."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"run config = {data!r}: expected a mapping")
    data = dict(data)
    _drop_platform_period(data)
    if "wing" not in data:
        raise ConfigError("wing: missing; expected a path to a wing config or a wing mapping")
    data["wing"] = _resolve_wing(data["wing"], base)
    if "platform" in data:  # plain fields, or a preset with overrides
        data["platform"] = platform_config_from_mapping(data["platform"], "platform")
    if "compensation" in data:
        data["compensation"] = resolve_assumed_platform(data["compensation"], base)
    specimen = data.get("specimen")
    if isinstance(specimen, Mapping) and specimen.get("wing") is not None:
        try:
            wing = _resolve_wing(specimen["wing"], base)
        except ConfigError as exc:
            raise ConfigError(f"specimen.{exc}") from None
        data["specimen"] = {**specimen, "wing": wing}
    return from_mapping(RunConfig, data)


def load_run_config(path: str | Path | None = None) -> RunConfig:
    """Read and validate a run config (default: the shipped thesis case)."""
    path = Path(path) if path is not None else DEFAULT_RUN_CONFIG
    data = load_yaml(path)
    try:
        return run_config_from_mapping(data, path.parent)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def run_config_text(config: RunConfig) -> str:
    """The complete, resolved config as YAML (stored in bags and model artifacts)."""
    data = to_mapping(config)
    data["wing"] = beam_config_to_mapping(config.wing)
    if config.specimen.wing is not None:
        data["specimen"]["wing"] = beam_config_to_mapping(config.specimen.wing)
    return yaml.safe_dump(data, sort_keys=False)


def with_changes(config: RunConfig, **sections: Mapping[str, Any]) -> RunConfig:
    """A copy with some fields of some sections replaced, validated again, e.g.
    ``with_changes(c, flight={"speed_m_s": 22.0})``."""
    replaced = {}
    for name, changes in sections.items():
        current = getattr(config, name)
        replaced[name] = from_mapping(type(current), {**to_mapping(current), **changes}, name)
    return dataclasses.replace(config, **replaced)


def with_fields(config: RunConfig, values: Mapping[str, Any]) -> RunConfig:
    """:func:`with_changes` by ``section.field`` names, e.g.
    ``with_fields(c, {"flight.speed_m_s": 22.0, "gust.amplitude_m_s": 0.4})``."""
    sections: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        section, field = key.split(".", 1)
        sections.setdefault(section, {})[field] = value
    return with_changes(config, **sections) if sections else config


def schema_markdown() -> str:
    """The tables of ``docs/run_config.md``, generated from the config classes' metadata."""
    from sim_core.loop.assumed_platform import AssumedAxis, AssumedPlatform
    from sim_core.loop.platform_config import AxisLimits, ServoAxisConfig
    from sim_core.loop.setpoints import SetpointConfig
    from sim_core.model.aircraft import Component, TailConfig

    sections = [
        (RunConfig, "top level"),
        (AircraftConfig, "aircraft"),
        (Component, "aircraft.components[]"),
        (TailConfig, "aircraft.tail"),
        (AeroConfig, "aero"),
        (StructureConfig, "structure"),
        (FlightConfig, "flight"),
        (SpecimenConfig, "specimen"),
        (GustConfig, "gust"),
        (PlatformConfig, "platform"),
        (ServoAxisConfig, "platform.heave_servo, platform.pitch_servo"),
        (AxisLimits, "platform.heave_limits, platform.pitch_limits"),
        (BalanceConfig, "balance"),
        (ModelOptions, "model"),
        (CompensationConfig, "compensation"),
        (AssumedPlatform, "compensation.assumed_platform"),
        (AssumedAxis, "compensation.assumed_platform.heave, compensation.assumed_platform.pitch"),
        (LoopConfig, "loop"),
        (SupervisorConfig, "supervisor"),
        (GuardConfig, "guard"),
        (HoldConfig, "hold"),
        (TrackingConfig, "tracking"),
        (OverrunConfig, "overrun"),
        (LockstepConfig, "lockstep"),
        (FidelityConfig, "fidelity"),
        (FaultInjection, "faults"),
    ]
    nodes = [
        (node_options.NodeOptions, "every node"),
        (node_options.SupervisorOptions, "supervisor"),
        (node_options.RecorderOptions, "recorder"),
        (node_options.LoadSourceOptions, "load_source"),
        (node_options.ModelNodeOptions, "aeroelastic_model"),
        (node_options.ProfilePlayerOptions, "profile_player"),
        (node_options.BagPlayerOptions, "bag_player"),
        (node_options.ConsoleOptions, "console"),
    ]
    generator = describe(SetpointConfig, "node parameters: setpoint_publisher (as setpoint.FIELD)")
    return (
        "\n".join(describe(cls, title) for cls, title in sections)
        + "\n## Node parameters\n\n"
        + NODE_PARAMETERS_INTRO
        + "\n"
        + "\n".join(describe(cls, f"node parameters: {title}") for cls, title in nodes)
        + "\n"
        + generator
    )


NODE_PARAMETERS_INTRO = """\
Besides the run config's sections (parameters `section.field`, e.g.
`supervisor.heartbeat_timeout_s`), the nodes take these parameters, which say which run a process
takes part in and are not part of a run config file: plain names, set with
`--ros-args -p NAME:=VALUE` or a `--params-file`.
"""
