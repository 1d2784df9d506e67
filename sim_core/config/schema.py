"""Typed, frozen, validated configuration dataclasses, read from YAML and ROS parameters alike.

A config class is a frozen dataclass whose fields are declared with :func:`param`, which records a
description, a unit and bounds. :func:`from_mapping` builds an instance from plain data (a YAML
mapping, or ROS parameters gathered into a dict), rejecting unknown keys, missing fields, wrong
types and out-of-bound values with a :class:`~sim_core.errors.ConfigError` that names the field,
the value and what was expected. Direct construction validates the same bounds (``__post_init__``
of :class:`Validated`). The same metadata later produces ROS parameter descriptors, so one schema
serves both front ends.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin

import yaml

from sim_core.errors import ConfigError

T = TypeVar("T")

_MISSING = dataclasses.MISSING


def param(
    default: Any = _MISSING,
    *,
    description: str,
    unit: str = "",
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Any:
    """Declare a config field with description, unit and bounds (``gt``/``ge``/``lt``/``le``)."""
    metadata = {"description": description, "unit": unit, "gt": gt, "ge": ge, "lt": lt, "le": le}
    if isinstance(default, list | dict):
        raise TypeError("use tuples, not mutable defaults, in config dataclasses")
    return dataclasses.field(default=default, metadata=metadata)


def bounds_text(meta: Mapping[str, Any]) -> str:
    """Human text of a field's bounds, e.g. ``> 0`` or ``>= 0 and < 1``."""
    parts = [
        f"{op} {meta[key]:g}"
        for key, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
        if meta.get(key) is not None
    ]
    return " and ".join(parts)


def _expected(meta: Mapping[str, Any], kind: str) -> str:
    text = kind
    bounds = bounds_text(meta)
    if bounds:
        text += " " + bounds
    if meta.get("unit"):
        text += f" ({meta['unit']})"
    return text


def _fail(where: str, value: Any, expected: str) -> ConfigError:
    return ConfigError(f"{where} = {value!r}: expected {expected}")


def _check_number(where: str, value: float, meta: Mapping[str, Any], kind: str) -> None:
    if not math.isfinite(value):
        raise _fail(where, value, _expected(meta, f"a finite {kind}"))
    ok = (
        (meta.get("gt") is None or value > meta["gt"])
        and (meta.get("ge") is None or value >= meta["ge"])
        and (meta.get("lt") is None or value < meta["lt"])
        and (meta.get("le") is None or value <= meta["le"])
    )
    if not ok:
        raise _fail(where, value, _expected(meta, f"a {kind}") + unit_hint(value, meta))


def unit_hint(value: float, meta: Mapping[str, Any]) -> str:
    """The likely unit mistake behind a value above a field's upper bound: a time in s that fits
    the bound as ms (``12`` for 12 ms); else ``""``."""
    upper = meta.get("le") if meta.get("le") is not None else meta.get("lt")
    if meta.get("unit") == "s" and upper is not None and value > upper and value / 1000 <= upper:
        return f"; is it {value:g} ms? the unit is s ({value / 1000:g} s)"
    return ""


def _convert(where: str, value: Any, hint: Any, meta: Mapping[str, Any]) -> Any:
    """Convert plain ``value`` to type ``hint``, validating it; ``where`` names it in errors."""
    origin = get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        members = [a for a in get_args(hint) if a is not type(None)]
        if value is None:
            if type(None) in get_args(hint):
                return None
            raise _fail(where, value, _expected(meta, "a value"))
        return _convert(where, value, members[0], meta)
    if origin is Literal:
        choices = get_args(hint)
        if value not in choices:
            raise _fail(where, value, "one of " + ", ".join(repr(c) for c in choices))
        return value
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            names = ", ".join(repr(member.value) for member in hint)
            raise _fail(where, value, "one of " + names) from None
    if origin is tuple:
        args = get_args(hint)
        if not isinstance(value, list | tuple):
            raise _fail(where, value, "a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(f"{where}[{i}]", v, args[0], meta) for i, v in enumerate(value))
        if len(value) != len(args):
            raise _fail(where, value, f"a list of {len(args)} items")
        return tuple(
            _convert(f"{where}[{i}]", item, arg, meta)
            for i, (item, arg) in enumerate(zip(value, args, strict=True))
        )
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        if dataclasses.is_dataclass(value) and isinstance(value, hint):
            return value
        return from_mapping(hint, value, where)
    if hint is bool:
        if not isinstance(value, bool):
            raise _fail(where, value, "true or false")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(where, value, _expected(meta, "an integer"))
        _check_number(where, value, meta, "integer")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(where, value, _expected(meta, "a number"))
        _check_number(where, float(value), meta, "number")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise _fail(where, value, "a string")
        return value
    raise TypeError(f"unsupported config type {hint!r} at {where}")


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def from_mapping(cls: type[T], data: Any, where: str = "") -> T:
    """Build config dataclass ``cls`` from a mapping, validating every field.

    Raises :class:`ConfigError` for a non-mapping, unknown keys, missing required fields, wrong
    types and out-of-bound values; the message starts with the dotted path of the field.
    """
    label = where or cls.__name__
    if not isinstance(data, Mapping):
        raise _fail(label, data, f"a mapping of {cls.__name__} fields")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"{label}: unknown key {unknown[0]!r}; expected one of: " + ", ".join(sorted(fields))
        )
    hints = _hints(cls)
    kwargs: dict[str, Any] = {}
    for name, field in fields.items():
        path = f"{where}.{name}" if where else name
        if name not in data:
            if field.default is _MISSING and field.default_factory is _MISSING:
                meta = field.metadata
                what = _expected(meta, meta.get("description", "a value"))
                raise ConfigError(f"{path}: missing; expected {what}")
            continue
        value = data[name]
        default = field.default
        if (
            isinstance(value, Mapping)
            and dataclasses.is_dataclass(default)
            and not isinstance(default, type)
        ):
            # a partial mapping overrides fields of the declared default instance (e.g. the
            # pitch envelope's own defaults, not the class's)
            value = {**to_mapping(default), **value}
        kwargs[name] = _convert(path, value, hints[name], field.metadata)
    try:
        return cls(**kwargs)
    except ConfigError as exc:  # from __post_init__: messages start with the field name
        if where:
            raise ConfigError(f"{where}.{exc}") from None
        raise


def to_mapping(obj: Any) -> Any:
    """Plain data (dicts, lists, numbers, strings) of a config dataclass, for YAML and JSON."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_mapping(item) for item in obj]
    if isinstance(obj, enum.Enum):
        return obj.value
    return obj


class Validated:
    """Mixin for frozen config dataclasses: checks declared bounds on direct construction too."""

    def __post_init__(self) -> None:
        hints = _hints(type(self))
        for field in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, field.name)
            hint = hints[field.name]
            if hint in (float, int) and not isinstance(value, bool):
                _check_number(field.name, float(value), field.metadata, "number")
        self.validate()

    def validate(self) -> None:
        """Cross-field checks; override and raise :class:`ConfigError`."""


class _Yaml12Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-3`` and ``7.1e10`` as floats, as YAML 1.2 does (PyYAML's 1.1
    resolver would make them strings)."""


_Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def load_yaml(path: str | Path) -> Any:
    """Read a YAML file, turning unreadable or malformed files into a one-line ConfigError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        return yaml.load(text, Loader=_Yaml12Loader)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: {yaml_error_text(exc)}") from None


def yaml_error_text(error: yaml.YAMLError) -> str:
    """One line for a YAML parser error: ``malformed YAML at line L, column C: problem``."""
    mark = getattr(error, "problem_mark", None)
    at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    if not mark and isinstance(getattr(error, "position", None), int):
        at = f" at character {error.position + 1}"  # type: ignore[attr-defined]
    problem = getattr(error, "problem", None) or (str(error).splitlines() or ["?"])[0]
    return f"malformed YAML{at}: {' '.join(str(problem).split())}"


def load_config(cls: type[T], path: str | Path) -> T:
    """Load and validate config ``cls`` from a YAML file; errors are prefixed with the file name."""
    data = load_yaml(path)
    try:
        return from_mapping(cls, data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def _type_text(hint: Any) -> str:
    origin = get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        members = [a for a in get_args(hint) if a is not type(None)]
        return _type_text(members[0]) + " or null"
    if origin is Literal:
        return " \\| ".join(f"`{c}`" for c in get_args(hint))
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return " \\| ".join(f"`{member.value}`" for member in hint)
    if origin is tuple:
        return "list of " + _type_text(get_args(hint)[0])
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return f"mapping ({hint.__name__})"
    return getattr(hint, "__name__", str(hint))


def markdown(text: str) -> str:
    """A docstring's reStructuredText roles and literals as Markdown: ``:class:`~a.B``` -> `B`,
    double backticks -> single."""
    text = re.sub(r":[a-z]+:`~?(?:[\w.]*\.)?([\w]+)`", r"`\1`", text)
    return text.replace("``", "`")


def describe(cls: type, title: str | None = None, exclude: tuple[str, ...] = ()) -> str:
    """Markdown table of a config dataclass's fields (but ``exclude``): name, type, default,
    unit, bounds, description (used to write and check ``docs/run_config.md``)."""
    hints = _hints(cls)
    rows = [
        f"### {title or cls.__name__}",
        "",
        markdown((cls.__doc__ or "").strip().splitlines()[0]) if cls.__doc__ else "",
        "",
        "| key | type | default | unit | bounds | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for field in dataclasses.fields(cls):
        if field.name in exclude:
            continue
        meta = field.metadata
        if field.default is not _MISSING and not dataclasses.is_dataclass(field.default):
            shown = field.default.value if isinstance(field.default, enum.Enum) else field.default
            default = f"`{shown!r}`" if shown != () else "`[]`"
        elif field.default is not _MISSING:
            default = "see its section"
        else:
            default = "required"
        meaning = markdown(meta.get("description", ""))
        rows.append(
            f"| `{field.name}` | {_type_text(hints[field.name])} | {default} | "
            f"{meta.get('unit', '')} | {bounds_text(meta)} | {meaning} |"
        )
    return "\n".join(rows) + "\n"
