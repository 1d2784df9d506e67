"""Checks before anything moves: is the config one a run accepts, plausible, and does the
platform have the envelope the test needs?

:func:`check_run` is the one validation of ``run`` and of ``config --check --for run``, made
before any node starts: the plausibility of the figures a unit mistake typically spoils
(:func:`check_plausible`), every stage of the loop built from the config as the nodes build it
(the offline loop's stages are the nodes' own kernels), and the envelope (:func:`check_envelope`):
the free-flight response to the configured gust (the offline reference, fast) gives the stroke,
velocity, acceleration and jerk each axis must deliver; a platform whose limits are tighter is
refused with the first violated bound, the required and the available figure.
"""

from __future__ import annotations

from sim_core.errors import ConfigError
from sim_core.run_config import RunConfig
from sim_core.studies.simulation import simulate_freeflight

PLAUSIBLE_DELAY_S = 0.2
"""Largest platform or assumed transport delay taken as meant (s). A rig's delay is a few ms to
some tens of ms (docs/compensation.md); the bare loop is unstable from about 3 ms and the
compensated one is scanned to 50 ms, so a delay above 0.2 s is a time in ms typed as s."""

TUNNEL_MAX_SPEED_M_S = 35.0
"""Largest airspeed taken as meant (m/s): the top speed of the Open Jet Facility the default
config is of (TU Delft, "about 35 m/s"). A speed above it is most likely km/h typed as m/s."""

LONG_RUN_S = 20.0
"""Feedback runs longer than this without a heave washout get a warning (:func:`drift_warning`)."""

_BOUNDS = (
    ("max_abs", "stroke", "stroke_max"),
    ("max_abs_rate", "velocity", "max_velocity"),
    ("max_abs_acceleration", "acceleration", "max_acceleration"),
    ("max_abs_jerk", "jerk", "max_jerk"),
)


def check_envelope(config: RunConfig, *, margin: float = 1.0) -> dict[str, dict[str, float]]:
    """Raise ConfigError if the free-flight motion needs more than the platform's limits (times
    ``margin``); return the required envelope otherwise."""
    envelope = simulate_freeflight(config).summary["platform_envelope"]
    for axis, limits, unit in (
        ("heave_m", config.platform.heave_limits, "m"),
        ("pitch_rad", config.platform.pitch_limits, "rad"),
    ):
        need = envelope[axis]
        for key, what, field in _BOUNDS:
            available = getattr(limits, field)
            if field == "stroke_max":
                available = min(limits.stroke_max, -limits.stroke_min)
            required = need[key] * margin
            if required > available:
                name = axis.split("_")[0]
                raise ConfigError(
                    f"platform.{name}_limits.{field}: the free-flight response to this gust needs "
                    f"{what} {required:.4g} ({unit} and derivatives per s), the platform allows "
                    f"{available:.4g}; expected a smaller gust or a larger platform envelope"
                )
    return envelope


def drift_warning(config: RunConfig, duration_s: float | None = None) -> str | None:
    """A warning for a long feedback run without heave washout, or None.

    The hybrid loop keeps the free flight's neutrally stable heave, and the platform's measurement
    noise fed back to the model makes it wander (offline, the default platform's run reaches the
    stroke end near 70 s). ``model.heave_washout_s`` bounds it (:mod:`sim_core.model.washout`).
    """
    duration = config.loop.duration_s if duration_s is None else duration_s
    if duration <= LONG_RUN_S or config.model.heave_washout_s > 0:
        return None
    return (
        f"warning: a {duration:g} s feedback run without heave washout: the heave is neutrally "
        "stable and drifts towards the stroke end; set model.heave_washout_s (10 s suggested, "
        "docs/safety.md)"
    )


def check_plausible(config: RunConfig) -> None:
    """``ConfigError`` naming the field and the likely unit mistake for a figure no run means:
    a transport delay above :data:`PLAUSIBLE_DELAY_S`, an airspeed above
    :data:`TUNNEL_MAX_SPEED_M_S`."""
    delays = [
        (f"platform.{axis}_servo.delay_s", getattr(config.platform, f"{axis}_servo").delay_s)
        for axis in ("heave", "pitch")
    ]
    assumed = config.compensation.assumed_platform
    if assumed is not None:
        delays += [
            (f"compensation.assumed_platform.{axis}.delay_s", getattr(assumed, axis).delay_s)
            for axis in ("heave", "pitch")
        ]
    for field, delay in delays:
        if delay > PLAUSIBLE_DELAY_S:
            raise ConfigError(
                f"{field} = {delay:g}: expected a transport delay of at most "
                f"{PLAUSIBLE_DELAY_S:g} s (a rig's is a few ms); is it {delay:g} ms? the unit is s "
                f"({delay / 1000:g} s)"
            )
    speed = config.flight.speed_m_s
    if speed > TUNNEL_MAX_SPEED_M_S:
        raise ConfigError(
            f"flight.speed_m_s = {speed:g}: expected at most the tunnel's {TUNNEL_MAX_SPEED_M_S:g} "
            f"m/s (the Open Jet Facility's top speed); is it {speed:g} km/h? the unit is m/s "
            f"({speed / 3.6:.3g} m/s)"
        )


def check_run(
    config: RunConfig, source: str | None = None, *, envelope: bool = True
) -> dict[str, dict[str, float]] | None:
    """The one validation of a run's config, before any node starts: :func:`check_plausible`,
    every stage of the loop built as the nodes build it, then (``envelope``) :func:`check_envelope`,
    whose required envelope it returns. ``source`` (the config file) prefixes the error."""
    from sim_core.model.assembly import build_parts
    from sim_core.studies.hybrid_loop import HybridLoop
    from sim_core.studies.simulation import check_run_times

    try:
        check_plausible(config)
        parts = build_parts(config)
        check_run_times(config, parts)
        HybridLoop(config, parts)  # the load source, model, compensation, guard and platform
        return check_envelope(config) if envelope else None
    except ConfigError as error:
        if source is None or str(error).startswith(f"{source}: "):
            raise
        raise ConfigError(f"{source}: {error}") from None
