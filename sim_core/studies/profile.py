"""Motion profiles for feedforward playback: a CSV file of heave-pitch states, checked on load.

A profile is a time history of the platform's two axes (:data:`sim_core.loop.tick.AXES`:
``heave``
in m, ``pitch`` in rad) with their first and second derivatives, as ``hybrid-tunnel simulate
freeflight`` writes it and the profile player plays it through the setpoint generator. The file
format is documented in ``docs/motion_profile.md``: ``#`` lines at the top carry ``key: value``
metadata, then the header :data:`COLUMNS`, then one sample per line.

:func:`load_profile` refuses a bad file before anything moves, with one
:class:`~sim_core.errors.DataError` naming the file, the line and sample, and the violated bound:
empty file, missing or wrong columns, non-numeric, NaN or infinite values, fewer than two samples,
times that are not strictly increasing, and, given the platform's :class:`AxisLimits`, the first
sample (in time) that needs more than the platform can do, with the required and the available
figure. The envelope checks, per axis, with :data:`ENVELOPE_RTOL` for round-off, are

- stroke: ``stroke_min <= x_k <= stroke_max``;
- velocity and acceleration columns: ``|v_k| <= max_velocity``, ``|a_k| <= max_acceleration``;
- jumps, from finite differences between consecutive samples ``k-1, k`` (``dt = t_k - t_(k-1)``):
  ``|x_k - x_(k-1)| / dt <= max_velocity`` and ``|v_k - v_(k-1)| / dt <= max_acceleration`` (by
  the mean value theorem a motion within the limits cannot move farther in ``dt``), and the jerk
  of the acceleration column ``|a_k - a_(k-1)| / dt <= max_jerk``.

Sampling need not be uniform. :meth:`Profile.sample` interpolates linearly in time between
samples and holds the first and last sample outside ``[start_s, end_s]``; a linear interpolation
is a convex combination of two admissible samples, so every interpolated state satisfies the
stroke, velocity and acceleration bounds that the samples do, and the jerk between interpolated
acceleration values is at most the checked finite-difference jerk.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim_core.errors import DataError
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.tick import AXES

COLUMNS: Final = (
    "time_s",
    "heave_m",
    "pitch_rad",
    "heave_rate_m_s",
    "pitch_rate_rad_s",
    "heave_acc_m_s2",
    "pitch_acc_rad_s2",
)
"""The header of a profile file, in this order."""

FORMAT: Final = "hybrid-tunnel motion profile 1"
"""Value of the ``format`` metadata key that :func:`write_profile` writes (optional on load)."""

ENVELOPE_RTOL: Final = 1e-9
"""Relative tolerance on every envelope bound (round-off of the decimal text)."""

_UNITS: Final = (("m", "m/s", "m/s^2", "m/s^3"), ("rad", "rad/s", "rad/s^2", "rad/s^3"))
"""Units of position, velocity, acceleration and jerk per axis, in :data:`AXES` order."""


@dataclass(frozen=True, eq=False)
class Profile:
    """A validated motion profile; arrays are read-only, one row per sample, axes in AXES order.

    Attributes
    ----------
    times : (n,) sample times in s, strictly increasing, ``n >= 2``.
    positions, velocities, accelerations : (n, 2) heave [m, m/s, m/s^2] and pitch [rad, rad/s,
        rad/s^2].
    metadata : the file's ``key: value`` header lines.
    source : the file it was read from, if any (for messages).
    """

    times: NDArray[np.float64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    accelerations: NDArray[np.float64]
    metadata: Mapping[str, str] = field(default_factory=dict)
    source: str = "<profile>"
    _states: NDArray[np.float64] = field(init=False, repr=False)
    _scratch: NDArray[np.float64] = field(init=False, repr=False)
    _result: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] = field(
        init=False, repr=False
    )
    _cursor: list[int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        times, states = _checked_arrays(
            self.times, self.positions, self.velocities, self.accelerations, self.source
        )
        check_structure(times, self.source, _sample_locator(self.source))
        states.flags.writeable = False
        times.flags.writeable = False
        for name, value in (
            ("times", times),
            ("positions", states[:, 0]),
            ("velocities", states[:, 1]),
            ("accelerations", states[:, 2]),
        ):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))
        object.__setattr__(self, "_states", states)
        scratch = np.empty((3, 2))
        object.__setattr__(self, "_scratch", scratch)
        object.__setattr__(self, "_result", (scratch[0], scratch[1], scratch[2]))
        object.__setattr__(self, "_cursor", [0])

    @property
    def n_samples(self) -> int:
        return int(self.times.shape[0])

    @property
    def start_s(self) -> float:
        return float(self.times[0])

    @property
    def end_s(self) -> float:
        return float(self.times[-1])

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def sample(
        self, t: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(position, velocity, acceleration)`` at time ``t`` [s], each (2,) in AXES order.

        Linear interpolation between samples; the first (last) sample before ``start_s`` (after
        ``end_s``). Allocation-free: the three arrays are views of one buffer owned by the profile
        and are overwritten by the next call (copy them to keep them). Successive calls with
        increasing ``t`` (playback) find the interval in constant time.
        """
        times = self.times
        states = self._states
        out = self._scratch
        last = times.shape[0] - 1
        if not t > times[0]:  # also NaN: hold the first sample
            out[...] = states[0]
            return self._result
        if t >= times[last]:
            out[...] = states[last]
            return self._result
        cursor = self._cursor
        index = cursor[0]
        if not (times[index] <= t < times[index + 1]):
            if index + 2 <= last and times[index + 1] <= t < times[index + 2]:
                index += 1
            else:
                index = int(np.searchsorted(times, t, side="right")) - 1
            cursor[0] = index
        weight = (t - times[index]) / (times[index + 1] - times[index])
        np.subtract(states[index + 1], states[index], out=out)
        np.multiply(out, weight, out=out)
        np.add(out, states[index], out=out)
        return self._result

    def sample_ahead(
        self, t: float, leads_s: tuple[float, float], out: NDArray[np.float64]
    ) -> None:
        """Write into ``out`` (3, 2) each axis's sample at ``t`` plus that axis's lead (heave,
        pitch): a profile played ahead through unequal delays (rows position, velocity,
        acceleration). One sample when the leads are equal."""
        lead_h, lead_p = leads_s
        position, velocity, acceleration = self.sample(t + lead_h)
        out[0], out[1], out[2] = position, velocity, acceleration
        if lead_p != lead_h:
            position, velocity, acceleration = self.sample(t + lead_p)
            out[0, 1], out[1, 1], out[2, 1] = position[1], velocity[1], acceleration[1]


# --- validation ---------------------------------------------------------------------------------

Locator = Callable[[int], str]
"""Maps a sample index to its place in messages, e.g. ``profile.csv:12: sample 10``."""


def _sample_locator(source: str, lines: NDArray[np.int64] | None = None) -> Locator:
    def locate(index: int) -> str:
        if lines is None:
            return f"{source}: sample {index}"
        return f"{source}:{int(lines[index])}: sample {index}"

    return locate


def _checked_arrays(
    times: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike,
    accelerations: ArrayLike,
    source: str,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Float copies: times (n,) and states (n, 3, 2); shapes and finiteness checked."""
    time_array = np.array(times, dtype=np.float64)
    if time_array.ndim != 1:
        raise DataError(f"{source}: times must be a 1-D array, got shape {time_array.shape}")
    n = time_array.shape[0]
    states = np.empty((n, 3, 2))
    for column, (name, values) in enumerate(
        (("positions", positions), ("velocities", velocities), ("accelerations", accelerations))
    ):
        array = np.asarray(values, dtype=np.float64)
        if array.shape != (n, 2):
            raise DataError(
                f"{source}: {name} must have shape ({n}, 2) (heave, pitch per sample), "
                f"got {array.shape}"
            )
        states[:, column] = array
    finite = np.isfinite(time_array) & np.isfinite(states).all(axis=(1, 2))
    if not finite.all():
        index = int(np.argmin(finite))
        raise DataError(f"{source}: sample {index}: NaN or infinite value")
    return time_array, states


def check_structure(times: NDArray[np.float64], source: str, locate: Locator) -> None:
    """Refuse fewer than two samples and times that are not strictly increasing."""
    if times.shape[0] < 2:
        raise DataError(f"{source}: a profile needs at least 2 samples, got {times.shape[0]}")
    steps = np.diff(times)
    bad = np.flatnonzero(~(steps > 0))
    if bad.size:
        k = int(bad[0]) + 1
        kind = "duplicate time" if steps[k - 1] == 0 else "time goes backwards"
        raise DataError(
            f"{locate(k)}: {kind}: t = {float(times[k])!r} s after t = {float(times[k - 1])!r} s; "
            "times must be strictly increasing"
        )


def check_envelope(
    profile: Profile, limits: tuple[AxisLimits, AxisLimits], locate: Locator | None = None
) -> None:
    """Refuse the first sample (in time) that needs more than ``limits`` (heave, pitch) allow.

    The message names the sample, the axis, the quantity, the required and the available figure,
    and the largest requirement of that kind over the whole profile.
    """
    locate = locate or _sample_locator(profile.source)
    found: list[tuple[int, int, int, str]] = []  # (sample, axis, check order, message)
    for axis, axis_limits in enumerate(limits):
        found += _axis_violations(profile, axis, axis_limits, locate)
    if found:
        raise DataError(min(found)[3])


def _axis_violations(
    profile: Profile, axis: int, axis_limits: AxisLimits, locate: Locator
) -> list[tuple[int, int, int, str]]:
    """The first violation of each check on one axis: ``(sample, axis, check order, message)``."""
    name, units, times = AXES[axis], _UNITS[axis], profile.times
    dt = np.diff(times)
    x = profile.positions[:, axis]
    v = profile.velocities[:, axis]
    a = profile.accelerations[:, axis]
    found: list[tuple[int, int, int, str]] = []
    span = max(abs(axis_limits.stroke_min), abs(axis_limits.stroke_max))
    low = axis_limits.stroke_min - ENVELOPE_RTOL * span
    high = axis_limits.stroke_max + ENVELOPE_RTOL * span
    outside = np.flatnonzero((x < low) | (x > high))
    if outside.size:
        k = int(outside[0])
        found.append(
            (
                k,
                axis,
                0,
                f"{locate(k)} (t = {float(times[k])!r} s): {name} position "
                f"{x[k]:.6g} {units[0]} is outside the platform's stroke "
                f"[{axis_limits.stroke_min:.6g}, {axis_limits.stroke_max:.6g}] {units[0]} "
                "(range over the profile "
                f"[{x.min():.6g}, {x.max():.6g}] {units[0]})",
            )
        )
    checks = (
        (1, "velocity", v, 0, axis_limits.max_velocity, "max_velocity", 1),
        (2, "acceleration", a, 0, axis_limits.max_acceleration, "max_acceleration", 2),
        (3, "mean velocity from the position jump", np.abs(np.diff(x)) / dt, 1,
         axis_limits.max_velocity, "max_velocity", 1),
        (4, "mean acceleration from the velocity jump", np.abs(np.diff(v)) / dt, 1,
         axis_limits.max_acceleration, "max_acceleration", 2),
        (5, "jerk (finite difference of the acceleration)", np.abs(np.diff(a)) / dt, 1,
         axis_limits.max_jerk, "max_jerk", 3),
    )  # fmt: skip
    for order, quantity, values, offset, bound, limit_name, unit_index in checks:
        magnitude = np.abs(values)
        over = np.flatnonzero(magnitude > bound * (1.0 + ENVELOPE_RTOL))
        if not over.size:
            continue
        k = int(over[0]) + offset
        unit = units[unit_index]
        between = "" if offset == 0 else f" between samples {k - 1} and {k}"
        peak = int(np.argmax(magnitude))
        found.append(
            (
                k,
                axis,
                order,
                f"{locate(k)} (t = {float(times[k])!r} s): {name} {quantity}{between} is "
                f"{magnitude[over[0]]:.6g} {unit}; the platform allows {bound:.6g} {unit} "
                f"({name} {limit_name}); the profile needs up to {magnitude[peak]:.6g} {unit} "
                f"(sample {peak + offset})",
            )
        )
    return found


# --- files --------------------------------------------------------------------------------------


def write_profile(
    path: str | os.PathLike[str],
    times: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike,
    accelerations: ArrayLike,
    *,
    metadata: Mapping[str, object] | None = None,
) -> Path:
    """Write a profile file (``docs/motion_profile.md``); values round-trip exactly.

    ``positions``, ``velocities``, ``accelerations`` are (n, 2) in AXES order; ``metadata`` values
    are written with ``str`` (e.g. source config, airspeed, gust, software version). The arrays
    are checked as :class:`Profile` checks them (shapes, finite, strictly increasing times).
    """
    path = Path(path)
    profile = Profile(
        np.asarray(times), np.asarray(positions), np.asarray(velocities),
        np.asarray(accelerations), source=str(path),
    )  # fmt: skip
    header = {"format": FORMAT, **{str(k): str(v) for k, v in (metadata or {}).items()}}
    lines = []
    for key, value in header.items():
        if not key or ":" in key or "\n" in key or key != key.strip():
            raise DataError(f"{path}: metadata key {key!r} must be non-empty, without ':' or EOL")
        if "\n" in value or "\r" in value:
            raise DataError(f"{path}: metadata value of {key!r} must be one line, got {value!r}")
        lines.append(f"# {key}: {value}")
    lines.append(",".join(COLUMNS))
    states = profile._states
    for k in range(profile.n_samples):
        row = (profile.times[k], *states[k, 0], *states[k, 1], *states[k, 2])
        lines.append(",".join(repr(float(value)) for value in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def load_profile(
    path: str | os.PathLike[str], limits: tuple[AxisLimits, AxisLimits] | None = None
) -> Profile:
    """Read and check a profile file; with ``limits`` (heave, pitch) also check the envelope.

    Raises
    ------
    DataError
        on the first problem, naming the file, the line and sample, and what was expected.
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as error:
        raise DataError(f"cannot read motion profile {source}: {error}") from error
    metadata: dict[str, str] = {}
    rows: list[list[float]] = []
    line_numbers: list[int] = []
    header_seen = False
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            if header_seen:
                raise DataError(
                    f"{source}:{number}: comment after the header; '#' lines belong at the top"
                )
            key, colon, value = line[1:].partition(":")
            if colon and key.strip():
                if key.strip() in metadata:
                    raise DataError(f"{source}:{number}: metadata key {key.strip()!r} repeated")
                metadata[key.strip()] = value.strip()
            continue
        if not header_seen:
            _check_header(line, source, number)
            header_seen = True
            continue
        rows.append(_parse_row(line, source, number, len(rows)))
        line_numbers.append(number)
    if not header_seen:
        raise DataError(
            f"{source}: empty motion profile: no header line {','.join(COLUMNS)!r} and no samples"
        )
    if metadata.get("format", FORMAT) != FORMAT:
        raise DataError(
            f"{source}: unsupported format {metadata['format']!r}; this version reads {FORMAT!r}"
        )
    if not rows:
        raise DataError(f"{source}: the header is not followed by any sample")
    data = np.array(rows)
    locate = _sample_locator(source, np.array(line_numbers))
    check_structure(data[:, 0], source, locate)
    profile = Profile(
        data[:, 0], data[:, 1:3], data[:, 3:5], data[:, 5:7], metadata=metadata, source=source
    )
    if limits is not None:
        check_envelope(profile, limits, locate)
    return profile


def _check_header(line: str, source: str, number: int) -> None:
    names = [name.strip() for name in line.split(",")]
    if tuple(names) == COLUMNS:
        return
    missing = [name for name in COLUMNS if name not in names]
    unknown = [name for name in names if name not in COLUMNS]
    detail = []
    if missing:
        detail.append(f"missing {', '.join(missing)}")
    if unknown:
        detail.append(f"unknown {', '.join(repr(name) for name in unknown)}")
    if not detail:
        detail.append(f"wrong order or repeated columns: {', '.join(names)}")
    raise DataError(
        f"{source}:{number}: wrong columns ({'; '.join(detail)}); expected the header "
        f"{','.join(COLUMNS)}"
    )


def _parse_row(line: str, source: str, number: int, index: int) -> list[float]:
    fields = line.split(",")
    if len(fields) != len(COLUMNS):
        raise DataError(
            f"{source}:{number}: sample {index}: {len(fields)} values, expected {len(COLUMNS)} "
            f"({','.join(COLUMNS)})"
        )
    row = []
    for name, text in zip(COLUMNS, fields, strict=True):
        try:
            value = float(text)
        except ValueError:
            raise DataError(
                f"{source}:{number}: sample {index}: {name} = {text.strip()!r} is not a number"
            ) from None
        if not math.isfinite(value):
            raise DataError(
                f"{source}:{number}: sample {index}: {name} = {text.strip()!r}; expected a finite "
                "number"
            )
        row.append(value)
    return row
