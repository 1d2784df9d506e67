"""A test campaign: a matrix of test points over one run config, as a wind-tunnel run log has them.

A campaign file (YAML) names a base run config and the fields it varies; its test points are
every combination of the values given, in the order written (the last field varies fastest)::

    base: my_run.yaml            # optional: the embedded default; relative to this file
    mode: feedback               # feedback (default) or feedforward
    clock: lockstep              # lockstep (default) or realtime
    duration_s: 2.0              # optional: the base config's loop.duration_s
    vary:
      flight.speed_m_s: [18.0, 20.0]
      gust.amplitude_m_s: [0.2, 0.3, 0.4]

Each point is the base config with its values set (``section.field``, as a run config file
writes them) and validated as a run config is: a point outside its field's bounds refuses the
campaign before anything runs, naming the point and the field. A point's name says its place and
its values (``03_speed_m_s-18_amplitude_m_s-0.4``), so its run directory is recognisable.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim_core.config.schema import load_yaml
from sim_core.errors import ConfigError
from sim_core.run.modes import CLOCK_MODES, RUN_MODES
from sim_core.run_config import RunConfig, load_run_config, with_changes, with_fields

KEYS = ("base", "mode", "clock", "duration_s", "vary")
"""The keys of a campaign file."""

Value = float | int | str | bool


@dataclass(frozen=True)
class TestPoint:
    """One test point: its place, its name, the values it sets and the run config they make."""

    index: int
    name: str
    values: dict[str, Value]
    """``section.field`` -> value, in the order of the campaign's ``vary``."""
    config: RunConfig


@dataclass(frozen=True)
class Campaign:
    """A campaign file, read and checked (module docstring)."""

    path: Path
    mode: str
    clock: str
    duration_s: float | None
    base: RunConfig
    vary: tuple[tuple[str, tuple[Value, ...]], ...]
    points: tuple[TestPoint, ...]

    @property
    def varied(self) -> tuple[str, ...]:
        """The varied fields, ``section.field``."""
        return tuple(key for key, _ in self.vary)


def _value_text(value: Value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def point_name(index: int, values: Mapping[str, Value]) -> str:
    """``03_speed_m_s-18_amplitude_m_s-0.4``: the place (from 1) and each field's value, in
    characters every file system takes."""
    parts = [f"{key.split('.', 1)[1]}-{_value_text(value)}" for key, value in values.items()]
    name = "_".join([f"{index + 1:02d}", *parts])
    return re.sub(r"[^A-Za-z0-9._-]", "-", name)


def _section_field(key: Any, where: str, base: RunConfig) -> tuple[str, str]:
    if not isinstance(key, str) or key.count(".") != 1:
        raise ConfigError(f"{where}: {key!r}: expected section.field, e.g. flight.speed_m_s")
    section, field = key.split(".")
    names = {f.name for f in dataclasses.fields(RunConfig)}
    if section not in names or section in ("wing", "aircraft", "specimen", "platform"):
        raise ConfigError(
            f"{where}: {key!r}: expected a field of one of the run config's sections "
            f"({', '.join(sorted(n for n in names if n not in ('wing', 'aircraft')))}), "
            "not wing, aircraft, specimen or platform (give those in the base config)"
        )
    fields = {f.name for f in dataclasses.fields(getattr(base, section))}
    if field not in fields:
        raise ConfigError(
            f"{where}: {key!r}: {section} has no field {field!r}; expected one of "
            f"{', '.join(sorted(fields))}"
        )
    return section, field


def _values(key: str, raw: Any, where: str) -> tuple[Value, ...]:
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{where}: {key}: expected a non-empty list of values, got {raw!r}")
    for value in raw:
        if not isinstance(value, int | float | str | bool) or (
            isinstance(value, float) and not math.isfinite(value)
        ):
            raise ConfigError(f"{where}: {key}: {value!r}: expected a finite number or a word")
    if len(set(map(repr, raw))) != len(raw):
        raise ConfigError(f"{where}: {key}: a value is given twice: {raw!r}")
    return tuple(raw)


def load_campaign(path: str | Path) -> Campaign:
    """Read and check a campaign file (module docstring); every point's config is built and
    validated here, so a bad point refuses the campaign before it starts."""
    path = Path(path)
    data = load_yaml(path)
    where = str(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping with the keys {', '.join(KEYS)}")
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown keys {unknown}; expected some of {', '.join(KEYS)}")
    base_path = data.get("base")
    if base_path is not None and not isinstance(base_path, str):
        raise ConfigError(f"{where}: base: {base_path!r}: expected a path to a run config")
    base = load_run_config(None if base_path is None else path.parent / base_path)
    mode = data.get("mode", "feedback")
    clock = data.get("clock", "lockstep")
    if mode not in RUN_MODES:
        raise ConfigError(f"{where}: mode: {mode!r}: expected one of {', '.join(RUN_MODES)}")
    if clock not in CLOCK_MODES:
        raise ConfigError(f"{where}: clock: {clock!r}: expected one of {', '.join(CLOCK_MODES)}")
    duration = data.get("duration_s")
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, int | float) or duration <= 0:
            raise ConfigError(f"{where}: duration_s: {duration!r}: expected a number > 0 (s)")
        base = with_changes(base, loop={"duration_s": float(duration)})
    vary_raw = data.get("vary")
    if not isinstance(vary_raw, dict) or not vary_raw:
        raise ConfigError(f"{where}: vary: expected a mapping section.field -> list of values")
    vary: list[tuple[str, tuple[Value, ...]]] = []
    for key, raw in vary_raw.items():
        _section_field(key, f"{where}: vary", base)
        vary.append((key, _values(key, raw, f"{where}: vary")))
    points = []
    for index, combination in enumerate(itertools.product(*(values for _, values in vary))):
        values = {key: value for (key, _), value in zip(vary, combination, strict=True)}
        name = point_name(index, values)
        try:
            config = with_fields(base, values)
        except ConfigError as exc:
            raise ConfigError(f"{where}: point {name}: {exc}") from None
        points.append(TestPoint(index, name, values, config))
    return Campaign(
        path=path,
        mode=str(mode),
        clock=str(clock),
        duration_s=None if duration is None else float(duration),
        base=base,
        vary=tuple(vary),
        points=tuple(points),
    )
