"""MCAP ``ros2msg`` schemas (complete message definitions) and type hashes of the recorded types.

A complete definition is built exactly the way rosbag2's ``LocalMessageDefinitionSource`` builds it
(rosbag2 ``docs/message_definition_encoding.md``): the top-level ``.msg`` text first, unchanged,
then, depth first, each dependency not yet emitted, preceded by a line of 80 ``=`` and a line
``MSG: <type as written in the referencing .msg>`` (e.g. ``MSG: std_msgs/Header``; types from the
same package get the package prefixed). Dependencies of one definition are visited in sorted order.
``builtin_interfaces/Time`` and ``Duration`` are included like any other type.

The ``.msg`` files and the RIHS01 type hashes come from the installed common_interfaces wheels
(``<prefix>/share/<pkg>/msg/<Type>.msg`` and ``.json``); nothing here imports rclpy. The prefixes
searched are those of ``AMENT_PREFIX_PATH``, then ``sys.prefix``, then the prefix the package's
Python module is installed under.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import os
import re
import sys
from pathlib import Path
from typing import Final

from msgs_py import topics
from sim_core.errors import DataError

SEPARATOR: Final = "=" * 80
"""The line between the definitions of a complete ``ros2msg`` schema."""
SCHEMA_ENCODING: Final = "ros2msg"
MESSAGE_ENCODING: Final = "cdr"

# rosbag2's MSG_FIELD_TYPE_REGEX: the type at the start of each field or constant line.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES: Final = frozenset(
    {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
     "uint32", "int64", "uint64", "string", "wstring"}
)  # fmt: skip


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``(package, namespace, type)`` of ``pkg/msg/Type`` or ``pkg/Type`` (namespace ``msg``)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise DataError(f"message type {type_name!r} is not of the form pkg/msg/Type or pkg/Type")


def _prefixes(package: str) -> list[Path]:
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin is not None:
        # <prefix>/lib/pythonX.Y/site-packages/<package>/__init__.py
        prefixes.append(Path(spec.origin).resolve().parents[4])
    return prefixes


@functools.cache
def interface_file(type_name: str, extension: str = ".msg") -> Path:
    """Path of the installed interface file of ``type_name`` (``.msg``, ``.json``, ``.idl``)."""
    package, namespace, name = split_type_name(type_name)
    tried = []
    for prefix in _prefixes(package):
        path = prefix / "share" / package / namespace / f"{name}{extension}"
        if path.is_file():
            return path
        tried.append(str(path))
    raise DataError(f"no installed definition of {type_name}: looked for {', '.join(tried)}")


def msg_text(type_name: str) -> str:
    """The installed ``.msg`` text of one type, unchanged."""
    return interface_file(type_name).read_text(encoding="utf-8")


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text, as rosbag2 finds them, sorted."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


@functools.cache
def schema_text(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` (``pkg/msg/Type``), rosbag2 style."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DataError(f"message definition of {type_name} nests deeper than 50 levels")
        package = split_type_name(name)[0]
        text = msg_text(name)
        out = text
        for dependency in msg_dependencies(text, package):
            key = "/".join(split_type_name(dependency))
            if key in seen:
                continue
            seen.add(key)
            out += f"\n{SEPARATOR}\nMSG: {dependency}\n" + append(dependency, depth - 1)
        return out

    return append(type_name, 50)


def schema_sections(text: str) -> dict[str, str]:
    """Split a complete definition into ``{type as written: .msg text}``; first key ``""``."""
    pieces = text.split(f"\n{SEPARATOR}\nMSG: ")
    sections = {"": pieces[0]}
    for piece in pieces[1:]:
        name, _, body = piece.partition("\n")
        sections[name] = body
    return sections


@functools.cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash of ``type_name`` (rosbag2's ``type_description_hash``)."""
    path = interface_file(type_name, ".json")
    try:
        hashes = json.loads(path.read_text(encoding="utf-8"))["type_hashes"]
    except (OSError, ValueError, KeyError) as error:
        raise DataError(f"cannot read type hashes from {path}: {error}") from error
    canonical = "/".join(split_type_name(type_name))
    for entry in hashes:
        if entry.get("type_name") == canonical:
            return str(entry["hash_string"])
    raise DataError(f"{path} has no type hash for {canonical}")


def recorded_schemas() -> dict[str, str]:
    """``{type name: complete definition}`` of each of :data:`msgs_py.topics.RECORDED_TYPES`."""
    return {name: schema_text(name) for name in topics.RECORDED_TYPES}
