"""How a run runs: its clock (realtime or lockstep) and its mode (feedback or feedforward).

Both are :class:`enum.StrEnum`: a member equals its string (``ClockMode.LOCKSTEP == "lockstep"``),
so the values read from a run config, a ROS parameter or a bag's metadata compare with them as
they are, and ``ClockMode(text)`` checks a value (``ValueError`` naming it otherwise).
"""

from __future__ import annotations

import enum


class ClockMode(enum.StrEnum):
    """The two clocks of a run (docs/design.md, "Clocks")."""

    REALTIME = "realtime"
    """Wall-clock timers at the loop rate."""
    LOCKSTEP = "lockstep"
    """A deterministic simulated clock (``/clock``, ``use_sim_time``): each step's data flow
    completes before the next."""


class RunMode(enum.StrEnum):
    """What drives the platform."""

    FEEDBACK = "feedback"
    """Measured root loads into the numerical substructure, its heave and pitch to the platform."""
    FEEDFORWARD = "feedforward"
    """A motion profile computed in advance, played back to the platform."""


CLOCK_MODES: tuple[str, ...] = tuple(mode.value for mode in ClockMode)
"""The clock names (plain strings: an error lists them as `'lockstep'`, not as enum reprs), for
parameter choices and argument parsers."""

RUN_MODES: tuple[str, ...] = tuple(mode.value for mode in RunMode)
"""The mode names, for parameter choices and argument parsers."""
