"""ros2msg schemas: the installed definitions, parsed by mcap_ros2 and rosbags, encoding right."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosidl_parser.definition import AbstractNestedType, NamespacedType

from msgs_py import schemas, topics

REPO = Path(__file__).resolve().parents[1]

SAMPLES: dict[str, dict[str, Any]] = {
    topics.WRENCH_STAMPED: {
        "header": {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "balance"},
        "wrench": {
            "force": {"x": 1.25, "y": -2.5, "z": 30.0},
            "torque": {"x": 4.75, "y": -0.125, "z": 6e-3},
        },
    },
    topics.JOINT_TRAJECTORY: {
        "header": {"stamp": {"sec": 1, "nanosec": 2}, "frame_id": "platform_base"},
        "joint_names": ["heave", "pitch"],
        "points": [
            {
                "positions": [0.01, -0.02],
                "velocities": [0.1, 0.2],
                "accelerations": [1.5, -2.5],
                "effort": [],
                "time_from_start": {"sec": 0, "nanosec": 0},
            }
        ],
    },
    topics.JOINT_STATE: {
        "header": {"stamp": {"sec": 3, "nanosec": 4}, "frame_id": "platform_base"},
        "name": ["heave", "pitch"],
        "position": [0.5, 0.25],
        "velocity": [-1.0, 2.0],
        "effort": [],
    },
    topics.DIAGNOSTIC_ARRAY: {
        "header": {"stamp": {"sec": 5, "nanosec": 6}, "frame_id": ""},
        "status": [
            {
                "level": 1,
                "name": "platform",
                "message": "near stroke limit",
                "hardware_id": "sim",
                "values": [{"key": "heave_m", "value": "0.125"}],
            },
            {"level": 0, "name": "model", "message": "ok", "hardware_id": "", "values": []},
        ],
    },
    topics.CLOCK: {"clock": {"sec": 7, "nanosec": 8}},
    topics.LOG: {
        "stamp": {"sec": 9, "nanosec": 10},
        "level": 20,
        "name": "supervisor",
        "msg": "state RUNNING",
        "file": "supervisor.py",
        "function": "on_start",
        "line": 42,
    },
    topics.STRING: {"data": "RUNNING"},
}


def _message_class(type_name: str) -> Any:
    package, namespace, name = schemas.split_type_name(type_name)
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


def _closure(type_name: str) -> set[str]:
    """Nested types of ``type_name`` from the generated Python classes, not from the .msg text."""
    found: set[str] = set()
    pending = [type_name]
    while pending:
        for slot in _message_class(pending.pop()).SLOT_TYPES:
            member = slot.value_type if isinstance(slot, AbstractNestedType) else slot
            if isinstance(member, NamespacedType):
                name = "/".join([*member.namespaces, member.name])
                if name not in found:
                    found.add(name)
                    pending.append(name)
    return found


def _as_dict(value: Any) -> Any:
    """Decoded mcap_ros2 / rosbags message as plain data for comparison."""
    if hasattr(value, "__slots__") and not isinstance(value, str | bytes):
        return {k: _as_dict(getattr(value, k)) for k in value.__slots__ if not k.startswith("_")}
    if hasattr(value, "__dataclass_fields__"):
        names = [k for k in value.__dataclass_fields__ if not k.startswith("_") and not k.isupper()]
        return {k: _as_dict(getattr(value, k)) for k in names}
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_as_dict(v) for v in value]
    return value


@pytest.mark.parametrize("type_name", topics.RECORDED_TYPES)
def test_schema_sections_are_the_installed_msg_files(type_name: str) -> None:
    text = schemas.schema_text(type_name)
    sections = schemas.schema_sections(text)
    assert sections[""] == schemas.interface_file(type_name).read_text(encoding="utf-8")
    for written, body in sections.items():
        if written:
            assert written.count("/") == 1, f"MSG: line must name pkg/Type as written: {written}"
            assert body == schemas.msg_text(written), f"section {written} of {type_name}"
    nested = {"/".join(schemas.split_type_name(name)) for name in sections if name}
    assert nested == _closure(type_name), f"nested types of {type_name}"
    assert len(nested) == len(sections) - 1, "a nested type appears twice"


@pytest.mark.parametrize("type_name", topics.RECORDED_TYPES)
def test_schema_round_trips_through_mcap_ros2(type_name: str) -> None:
    text = schemas.schema_text(type_name)
    encoded = serialize_dynamic(type_name, text)[type_name](SAMPLES[type_name])
    decoded = generate_dynamic(type_name, text)[type_name](encoded)
    assert _as_dict(decoded) == SAMPLES[type_name]


@pytest.mark.parametrize("type_name", topics.RECORDED_TYPES)
def test_schema_parses_in_rosbags_with_the_installed_type_hash(type_name: str) -> None:
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(schemas.schema_text(type_name), type_name))
    expected = json.loads(schemas.interface_file(type_name, ".json").read_text())["type_hashes"][0]
    assert expected["type_name"] == type_name
    assert store.hash_rihs01(type_name) == expected["hash_string"] == schemas.type_hash(type_name)
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    assert jazzy.hash_rihs01(type_name) == schemas.type_hash(type_name)


@pytest.mark.parametrize("type_name", topics.RECORDED_TYPES)
def test_mcap_ros2_cdr_equals_rosbags_cdr(type_name: str) -> None:
    encoded = serialize_dynamic(type_name, schemas.schema_text(type_name))[type_name](
        SAMPLES[type_name]
    )
    store = get_typestore(Stores.ROS2_JAZZY)
    message = store.deserialize_cdr(encoded, type_name)
    assert _as_dict(message) == SAMPLES[type_name]
    assert store.serialize_cdr(message, type_name).tobytes() == encoded


_RCLPY_CHECK = r"""
import importlib
import json
import sys
from rclpy.serialization import deserialize_message, serialize_message
from mcap_ros2._dynamic import serialize_dynamic
from msgs_py import schemas
from msgs_py.bag.writer import _plain

samples = json.loads(sys.stdin.read())
report = {}

def fill(message, data):
    for key, value in data.items():
        current = getattr(message, key)
        if isinstance(value, dict):
            fill(current, value)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            index = list(message.get_fields_and_field_types()).index(key)
            item_type = type(message).SLOT_TYPES[index]
            module = importlib.import_module(".".join(item_type.value_type.namespaces))
            cls = getattr(module, item_type.value_type.name)
            items = []
            for entry in value:
                item = cls()
                fill(item, entry)
                items.append(item)
            setattr(message, key, items)
        elif message.get_fields_and_field_types()[key] == "octet":
            setattr(message, key, bytes([value]))
        else:
            setattr(message, key, value)

for type_name, data in samples.items():
    package, namespace, name = schemas.split_type_name(type_name)
    cls = getattr(importlib.import_module(f"{package}.{namespace}"), name)
    message = cls()
    fill(message, data)
    ours = serialize_dynamic(type_name, schemas.schema_text(type_name))[type_name](_plain(message))
    theirs = serialize_message(message)
    report[type_name] = {
        "ours": ours.hex(),
        "theirs": theirs.hex(),
        "rclpy_decodes_ours": deserialize_message(ours, cls) == message,
    }
print(json.dumps(report))
"""


def test_mcap_ros2_cdr_matches_rclpy_serialization() -> None:
    """rclpy's bytes equal ours except alignment padding, which Fast CDR leaves uninitialized
    (and up to 7 trailing pad bytes); rclpy decodes our bytes to an equal message."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="95")
    env["PYTHONPATH"] = str(REPO)
    result = subprocess.run(
        [sys.executable, "-c", _RCLPY_CHECK],
        input=json.dumps(SAMPLES),
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert set(report) == set(topics.RECORDED_TYPES)
    for type_name, entry in report.items():
        ours, theirs = bytes.fromhex(entry["ours"]), bytes.fromhex(entry["theirs"])
        assert entry["rclpy_decodes_ours"], type_name
        assert 0 <= len(theirs) - len(ours) < 8, f"{type_name}: {len(theirs)} vs {len(ours)} bytes"
        mismatched = [i for i, (a, b) in enumerate(zip(ours, theirs, strict=False)) if a != b]
        assert all(ours[i] == 0 for i in mismatched), f"{type_name}: non-padding bytes differ"
        assert ours[:4] == theirs[:4] == b"\x00\x01\x00\x00", "CDR little-endian header"
