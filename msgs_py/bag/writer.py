"""The bag writer: a rosbag2-compatible MCAP bag that survives SIGKILL.

The format (what ``ros2 bag``, Foxglove, ``rosbags`` and the ``mcap`` tools expect) is in
:mod:`msgs_py.bag.layout`; :mod:`msgs_py.bag.reader` reads what this writes.

Durability
----------
Messages go into zstd-compressed chunks of about ``chunk_size_bytes`` (64 KiB default), and a chunk
is also closed ``flush_interval_ns`` of monotonic time after the previous one. Bytes are handed to
the operating system (``os.write``, no user-space buffer) as each chunk completes, so after a
SIGKILL everything up to the last completed chunk is in the file;
:func:`msgs_py.bag.reader.read_bag` reads such a file without its summary. ``metadata.yaml`` is
written on open, rewritten whenever a topic is added (atomic rename), and rewritten with counts and
duration on close.

Serialization never uses rclpy: :meth:`BagStreamWriter.write_serialized` takes CDR bytes as the
recorder receives them from a raw subscription; :meth:`BagStreamWriter.write_message` encodes a
dict, an rclpy message or a decoded message with mcap_ros2's encoder built from the schema text.

Layers: :class:`BagStreamWriter` writes the MCAP file of a bag on any binary stream (through
:class:`msgs_py.bag.mcap_writer.McapStreamWriter`, whose memory stays flat however long it
records); :class:`BagWriter` is the directory on top (``metadata.yaml``, the file's name, the
unbuffered file).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from time import monotonic_ns
from typing import IO, Any, Final, Literal

import yaml
from mcap_ros2._dynamic import EncoderFunction, serialize_dynamic

import sim_core
from msgs_py import qos, schemas, topics
from msgs_py.bag.layout import (
    CONFIG_ATTACHMENT,
    METADATA_FILE,
    PROFILE,
    ROS_DISTRO,
    ROSBAG2_VERSION,
    RUN_METADATA_NAME,
)
from msgs_py.bag.mcap_writer import Compression, McapStreamWriter
from sim_core.errors import DataError

_COMPRESSION: Final[dict[str, Compression]] = {"zstd": "zstd", "lz4": "lz4", "none": ""}


class _DirectFile:
    """Write-only file without a user-space buffer: every ``write`` is an ``os.write``."""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.position = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
            self.position += written
        return len(data)

    def tell(self) -> int:
        return self.position

    def flush(self) -> None:
        """Nothing to do: nothing is buffered."""

    def close(self) -> None:
        os.fsync(self._fd)
        os.close(self._fd)


@dataclass
class _Topic:
    type_name: str
    channel_id: int
    qos: qos.QosSpec
    message_count: int = 0
    sequence: int = 0


class BagStreamWriter:
    """The MCAP file of a bag, on a binary stream (module docstring: profile, schemas, channels,
    provenance); :class:`BagWriter` puts it in a bag directory.

    Parameters
    ----------
    stream : where the MCAP bytes go (``write``, ``flush``); the caller opens and closes it.
    config_text : the run's configuration (YAML text), stored as attachment ``config.yaml``.
    software_version : stored with the run; default the installed ``hybrid-tunnel`` version.
    custom_data : extra string pairs stored with the run provenance.
    chunk_size_bytes : uncompressed chunk size at which a chunk is closed and written.
    flush_interval_ns : monotonic time after which an open chunk is closed anyway; None: never.
    compression : chunk compression; ``zstd`` and ``lz4`` both come with the ``mcap`` package.
    spill_dir : directory of the anonymous chunk-index file (:mod:`msgs_py.bag.mcap_writer`).
    file_name : the MCAP file's name, as ``metadata.yaml`` and the rosbag2 record list it.
    on_new_topic : called after a topic is added (the directory rewrites ``metadata.yaml``).
    """

    def __init__(
        self,
        stream: IO[bytes],
        *,
        config_text: str = "",
        software_version: str | None = None,
        custom_data: Mapping[str, str] | None = None,
        chunk_size_bytes: int = 64 * 1024,
        flush_interval_ns: int | None = 500_000_000,
        compression: Literal["zstd", "lz4", "none"] = "zstd",
        spill_dir: str | os.PathLike[str] | None = None,
        file_name: str = "bag_0.mcap",
        on_new_topic: Callable[[], None] | None = None,
    ) -> None:
        if chunk_size_bytes < 1:
            raise ValueError(f"chunk_size_bytes must be >= 1 byte, got {chunk_size_bytes}")
        if flush_interval_ns is not None and flush_interval_ns < 0:
            raise ValueError(f"flush_interval_ns must be >= 0 ns or None, got {flush_interval_ns}")
        version = software_version if software_version is not None else sim_core.__version__
        self.custom_data = {
            "software_version": version,
            "config_sha256": hashlib.sha256(config_text.encode()).hexdigest(),
            **dict(custom_data or {}),
        }
        self.file_name = file_name
        self._on_new_topic = on_new_topic
        self._flush_interval_ns = flush_interval_ns
        self._topics: dict[str, _Topic] = {}
        self._schema_ids: dict[str, int] = {}
        self._encoders: dict[str, EncoderFunction] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self.message_count = 0
        self.durable_message_count = 0
        """Messages whose chunk has been handed to the stream (with an unbuffered file: survive
        a SIGKILL of this process)."""
        self.closed = False
        self._mcap = McapStreamWriter(
            stream,
            chunk_size=chunk_size_bytes,
            compression=_COMPRESSION[compression],
            spill_dir=spill_dir,
        )
        self._mcap.start(profile=PROFILE, library=f"hybrid-tunnel/{version}")
        self._mcap.add_metadata(RUN_METADATA_NAME, dict(self.custom_data))
        if config_text:
            self._mcap.add_attachment(
                0, 0, CONFIG_ATTACHMENT, "application/yaml", config_text.encode()
            )
        self._written_position = self._mcap.position
        self._last_flush_ns = monotonic_ns()

    # --- topics -------------------------------------------------------------------------------

    def add_topic(
        self, topic: str, type_name: str | None = None, offered_qos: qos.QosSpec | None = None
    ) -> None:
        """Register a topic; type and QoS default to those of :mod:`msgs_py.topics` / ``qos``."""
        self._check_open()
        if topic in self._topics:
            raise DataError(f"topic {topic} is already in bag {self.file_name}")
        if type_name is None:
            type_name = topics.topic_spec(topic).type_name
        if offered_qos is None:
            offered_qos = qos.qos_for(topic) if topic in qos.TOPIC_QOS else qos.CONTROL
        schema_id = self._schema_ids.get(type_name)
        if schema_id is None:
            text = schemas.schema_text(type_name)
            schema_id = self._mcap.register_schema(
                type_name, schemas.SCHEMA_ENCODING, text.encode()
            )
            self._schema_ids[type_name] = schema_id
        qos_yaml = yaml.safe_dump(
            [qos.to_rosbag2_dict(offered_qos)], default_flow_style=False, sort_keys=False
        ).strip()
        channel_id = self._mcap.register_channel(
            topic,
            schemas.MESSAGE_ENCODING,
            schema_id,
            {"offered_qos_profiles": qos_yaml, "topic_type_hash": schemas.type_hash(type_name)},
        )
        self._topics[topic] = _Topic(type_name, channel_id, offered_qos)
        if self._on_new_topic is not None:
            self._on_new_topic()

    def _topic(self, topic: str) -> _Topic:
        entry = self._topics.get(topic)
        if entry is None:
            if topic not in topics.TOPICS:
                raise DataError(f"topic {topic} is not a project topic; call add_topic first")
            self.add_topic(topic)
            entry = self._topics[topic]
        return entry

    # --- messages -----------------------------------------------------------------------------

    def write_serialized(
        self, topic: str, stamp_ns: int, cdr: bytes, *, publish_time_ns: int | None = None
    ) -> None:
        """Write one CDR-serialized message received at ``stamp_ns`` (project topics auto-added)."""
        self._check_open()
        entry = self._topic(topic)
        if stamp_ns < 0:
            raise DataError(f"stamp_ns must be >= 0 ns, got {stamp_ns}")
        self._mcap.add_message(
            entry.channel_id,
            log_time=stamp_ns,
            data=cdr,
            publish_time=stamp_ns if publish_time_ns is None else publish_time_ns,
            sequence=entry.sequence,
        )
        entry.sequence += 1
        entry.message_count += 1
        self.message_count += 1
        if self._start_ns is None or stamp_ns < self._start_ns:
            self._start_ns = stamp_ns
        self._end_ns = max(self._end_ns, stamp_ns)
        if self._mcap.position != self._written_position:
            self._mark_durable()
        elif (
            self._flush_interval_ns is not None
            and monotonic_ns() - self._last_flush_ns >= self._flush_interval_ns
        ):
            self.flush()

    def write_message(
        self, topic: str, stamp_ns: int, message: Any, *, publish_time_ns: int | None = None
    ) -> None:
        """Encode ``message`` (dict, rclpy message or decoded message) to CDR and write it."""
        entry = self._topic(topic)
        encoder = self._encoders.get(entry.type_name)
        if encoder is None:
            encoder = serialize_dynamic(entry.type_name, schemas.schema_text(entry.type_name))[
                entry.type_name
            ]
            self._encoders[entry.type_name] = encoder
        try:
            cdr = encoder(_plain(message))
        except (ValueError, TypeError, AttributeError) as error:
            raise DataError(
                f"cannot encode message for {topic} as {entry.type_name}: {error}"
            ) from error
        self.write_serialized(topic, stamp_ns, cdr, publish_time_ns=publish_time_ns)

    def _mark_durable(self) -> None:
        self._written_position = self._mcap.position
        self.durable_message_count = self.message_count
        self._last_flush_ns = monotonic_ns()

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS."""
        self._check_open()
        self._mcap.flush()
        self._mark_durable()

    # --- closing ------------------------------------------------------------------------------

    def close(self) -> None:
        """Finish the MCAP data (rosbag2 record, summary, indexes); the stream stays open.
        Idempotent."""
        if self.closed:
            return
        info = self.bag_info()
        self._mcap.add_metadata(
            "rosbag2",
            {
                "serialized_metadata": yaml.safe_dump(info, sort_keys=False),
                "ROS_DISTRO": ROS_DISTRO,
            },
        )
        self._mcap.finish()
        self.closed = True
        self.durable_message_count = self.message_count

    def _check_open(self) -> None:
        if self.closed:
            raise DataError(f"bag {self.file_name} is closed")

    def bag_info(self) -> dict[str, Any]:
        """The rosbag2 ``metadata.yaml`` information of what is written so far."""
        start = self._start_ns if self._start_ns is not None else 0
        duration = self._end_ns - start if self._start_ns is not None else 0
        return {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": name,
                        "type": entry.type_name,
                        "serialization_format": schemas.MESSAGE_ENCODING,
                        "offered_qos_profiles": [qos.to_rosbag2_dict(entry.qos)],
                        "type_description_hash": schemas.type_hash(entry.type_name),
                    },
                    "message_count": entry.message_count,
                }
                for name, entry in self._topics.items()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [
                {
                    "path": self.file_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": self.message_count,
                }
            ],
            "custom_data": dict(self.custom_data),
            "ros_distro": ROS_DISTRO,
        }


class BagWriter:
    """One rosbag2/MCAP bag directory: ``<path>/metadata.yaml`` and ``<path>/<name>_0.mcap``
    (written by a :class:`BagStreamWriter` on an unbuffered file), see the module docstring.

    ``path`` is the bag directory to create (must not exist, or be an empty directory; its
    parent is created);
    ``options`` are :class:`BagStreamWriter`'s keywords (``config_text``, ``chunk_size_bytes``,
    ...) but for the three the directory sets (``spill_dir``, ``file_name``, ``on_new_topic``).
    """

    def __init__(self, path: str | os.PathLike[str], **options: Any) -> None:
        self.path = Path(path)
        try:
            self.path.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            # an empty directory (a run's, made atomically by its launcher) holds nothing to
            # overwrite; the MCAP file is opened exclusively all the same
            if not self.path.is_dir() or any(self.path.iterdir()):
                raise DataError(
                    f"bag directory {self.path} exists already and is not empty; not overwriting"
                ) from None
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self._file = _DirectFile(self.mcap_path)
        self.stream = BagStreamWriter(
            self._file,  # type: ignore[arg-type]
            **options,
            spill_dir=self.path,
            file_name=self.mcap_path.name,
            on_new_topic=self._write_metadata_yaml,
        )
        self.add_topic = self.stream.add_topic
        self.write_serialized = self.stream.write_serialized
        self.write_message = self.stream.write_message
        self.flush = self.stream.flush
        self._write_metadata_yaml()

    @property
    def message_count(self) -> int:
        """Messages written."""
        return self.stream.message_count

    @property
    def durable_message_count(self) -> int:
        """Messages whose chunk has been handed to the OS (survive a SIGKILL of this process)."""
        return self.stream.durable_message_count

    def close(self) -> None:
        """Finish the MCAP file, close it and rewrite ``metadata.yaml``. Idempotent."""
        if self.stream.closed:
            return
        self.stream.close()
        self._file.close()
        self._write_metadata_yaml()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _write_metadata_yaml(self) -> None:
        info = self.stream.bag_info()
        text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
        temporary = self.path / f".{METADATA_FILE}.tmp"
        temporary.write_text(text, encoding="utf-8")
        os.replace(temporary, self.path / METADATA_FILE)


def _plain(message: Any) -> Any:
    """rclpy messages as dicts mcap_ros2 can encode (``byte`` fields as ints); others unchanged."""
    fields = getattr(message, "get_fields_and_field_types", None)
    if fields is None:
        if isinstance(message, list):
            return [_plain(item) for item in message]
        return message
    plain: dict[str, Any] = {}
    for name, kind in fields().items():
        value = getattr(message, name)
        if kind == "octet":
            plain[name] = value[0] if isinstance(value, bytes) else int(value)
        elif kind.startswith(("sequence<octet", "octet[")):
            plain[name] = b"".join(value) if isinstance(value, list) else bytes(value)
        else:
            plain[name] = _plain(value)
    return plain
