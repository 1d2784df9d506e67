"""A recorded run as numpy arrays: one array per control topic, aligned by header stamp.

:func:`read_bag_arrays` reads a bag (directory or ``.mcap``) with
:func:`msgs_py.bag.reader.read_bag` and converts each message with :mod:`msgs_py.convert`:

- ``/balance/wrench``: ``(n, 6)`` ``[Fx, Fy, Fz, Mx, My, Mz]`` in N and N m;
- ``/model/target``, ``/platform/setpoint``, ``/platform/measured``: ``(n, 3, 2)`` rows
  ``[positions, velocities, accelerations]``, columns ``heave`` (m), ``pitch`` (rad);
- ``/platform/joint_states``: ``(n, 2, 2)`` rows ``[position, velocity]``;
- ``/clock``: the carried time, ``(n,)`` int ns;
- ``/setpoint_publisher/command`` (std_msgs/String): the command strings.

Every topic keeps ``stamp_ns`` (the header stamp, or the carried time for /clock, or the log time
for unstamped messages), ``log_ns`` (the recorder's receive time) and ``order`` (position of the
message in the file, i.e. the recorder's receive order). Every other topic is only counted.

:meth:`BagArrays.aligned` selects the samples of several topics that share a stamp, which is how
the nodes pair their inputs (a step's messages all carry ``t_k``). The config text and the run
provenance stored in the bag come with the arrays (:func:`msgs_py.bag.reader.read_run_info`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from msgs_py import convert, topics
from msgs_py.bag.reader import read_bag, read_run_info
from sim_core.errors import DataError
from sim_core.run.timebase import S_PER_NS

SETPOINT_COMMAND_TOPIC: Final = "/setpoint_publisher/command"
"""The supervisor's latched command to the setpoint publisher (``ros_nodes.names``; the name is
repeated here because ``msgs_py`` must not import ``ros_nodes``)."""

MOTION_TOPICS: Final = (topics.MODEL_TARGET, topics.PLATFORM_SETPOINT, topics.PLATFORM_MEASURED)
ARRAY_TOPICS: Final = (
    topics.BALANCE_WRENCH,
    *MOTION_TOPICS,
    topics.PLATFORM_JOINT_STATES,
    topics.CLOCK_TOPIC,
    SETPOINT_COMMAND_TOPIC,
)
"""Topics converted to arrays; the others are counted only."""

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TopicArrays:
    """One topic's samples in file order: stamps (ns), receive times (ns), file order, values."""

    topic: str
    stamp_ns: IntArray
    log_ns: IntArray
    order: IntArray
    values: Any
    """``(n, ...)`` float array, or ``(n,)`` int ns for /clock, or a list of strings."""

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    def at_stamps(self, stamps_ns: IntArray) -> FloatArray:
        """Values at ``stamps_ns`` (each must be present; the first sample of a stamp is used)."""
        unique, first = np.unique(self.stamp_ns, return_index=True)
        position = np.searchsorted(unique, stamps_ns)
        position = np.minimum(position, max(unique.shape[0] - 1, 0))
        if unique.shape[0] == 0 or not np.array_equal(unique[position], stamps_ns):
            missing = np.setdiff1d(stamps_ns, unique)
            raise DataError(
                f"{self.topic}: no sample at {missing.size} of the requested stamps "
                f"(first {int(missing[0]) if missing.size else -1} ns)"
            )
        return np.asarray(self.values)[first[position]]


@dataclass(frozen=True)
class BagArrays:
    """A bag's control topics as arrays, its message counts, config text and provenance."""

    path: str
    topics: dict[str, TopicArrays]
    counts: dict[str, int]
    config_text: str
    run_info: dict[str, str] = field(default_factory=dict)

    def topic(self, name: str) -> TopicArrays:
        try:
            return self.topics[name]
        except KeyError:
            raise DataError(
                f"bag {self.path}: no messages on {name} (topics with messages: "
                f"{', '.join(sorted(self.topics)) or 'none'})"
            ) from None

    def duplicate_stamps(self, name: str) -> int:
        """How many samples of ``name`` repeat an earlier stamp."""
        stamps = self.topic(name).stamp_ns
        return int(stamps.shape[0] - np.unique(stamps).shape[0])

    def aligned(self, names: Iterable[str]) -> tuple[IntArray, dict[str, FloatArray]]:
        """The stamps present on every topic of ``names`` (sorted) and each topic's values there.

        A stamp seen twice on a topic uses its first sample (see :meth:`duplicate_stamps`).
        """
        wanted = list(names)
        common: IntArray | None = None
        for name in wanted:
            stamps = np.unique(self.topic(name).stamp_ns)
            common = stamps if common is None else np.intersect1d(common, stamps)
        stamps = common if common is not None else np.zeros(0, dtype=np.int64)
        return stamps, {name: self.topics[name].at_stamps(stamps) for name in wanted}


def _empty_values(topic: str) -> Any:
    if topic == topics.BALANCE_WRENCH:
        return np.zeros((0, 6))
    if topic in MOTION_TOPICS:
        return np.zeros((0, 3, 2))
    if topic == topics.PLATFORM_JOINT_STATES:
        return np.zeros((0, 2, 2))
    if topic == topics.CLOCK_TOPIC:
        return np.zeros(0, dtype=np.int64)
    return []


def _convert(topic: str, message: Any, log_ns: int) -> tuple[int, Any]:
    """``(stamp_ns, value)`` of one decoded message of an :data:`ARRAY_TOPICS` topic."""
    if topic == topics.BALANCE_WRENCH:
        return convert.header_stamp_ns(message), convert.wrench_from_msg(message)
    if topic in MOTION_TOPICS:
        return convert.header_stamp_ns(message), convert.joint_trajectory_from_msg(message)
    if topic == topics.PLATFORM_JOINT_STATES:
        return convert.header_stamp_ns(message), convert.joint_state_from_msg(message)
    if topic == topics.CLOCK_TOPIC:
        stamp = convert.clock_from_msg(message)
        return stamp, stamp
    return log_ns, str(message.data)


def read_bag_arrays(path: str | os.PathLike[str]) -> BagArrays:
    """Read a bag into :class:`BagArrays` (see the module docstring).

    Raises :class:`~sim_core.errors.DataError` if the bag cannot be read or a control message
    breaks the conventions of :mod:`msgs_py.topics` (the error names the topic and the message).
    """
    counts: dict[str, int] = {}
    columns: dict[str, tuple[list[int], list[int], list[int], list[Any]]] = {}
    for order, record in enumerate(read_bag(path)):
        counts[record.topic] = counts.get(record.topic, 0) + 1
        if record.topic not in ARRAY_TOPICS:
            continue
        try:
            stamp, value = _convert(record.topic, record.message, record.stamp_ns)
        except DataError as error:
            raise DataError(
                f"bag {path}: {record.topic} message {counts[record.topic]}: {error}"
            ) from error
        stamps, logs, orders, values = columns.setdefault(record.topic, ([], [], [], []))
        stamps.append(stamp)
        logs.append(record.stamp_ns)
        orders.append(order)
        values.append(value)
    arrays: dict[str, TopicArrays] = {}
    for topic, (stamps, logs, orders, values) in columns.items():
        if topic == SETPOINT_COMMAND_TOPIC:
            stacked: Any = list(values)
        elif values:
            stacked = np.array(values)
        else:
            stacked = _empty_values(topic)
        arrays[topic] = TopicArrays(
            topic,
            np.array(stamps, dtype=np.int64),
            np.array(logs, dtype=np.int64),
            np.array(orders, dtype=np.int64),
            stacked,
        )
    info, config_text = read_run_info(path)
    return BagArrays(str(path), arrays, counts, config_text, info)


# --- the inputs and outputs of a replay --------------------------------------------------------


@dataclass(frozen=True)
class RecordedRun:
    """The aligned steps of a recorded run, as :func:`sim_core.studies.replay.replay_run` takes
    them.

    ``times_s`` counts from the first balance wrench (the model node's time origin) when there
    is one, else from the first measured state; ``profile_times_s`` always from the first
    measured state (the profile player's origin). ``commands`` are the setpoint publisher's mode
    commands as ``(k, command)``: given before the target of step ``k``, the first step stamped
    after the command's receive time. (The file order cannot say: the recorder takes ready
    messages in subscription order, not arrival order. A command received during step ``j`` is
    placed before step ``j + 1``, which is exact for the supervisor's start and stop commands,
    sent between steps, and may be one step late for one sent in the middle of a step, e.g. an
    e-stop.) ``dropped`` counts, per topic, samples without a partner on the other topics.
    """

    stamps_ns: IntArray
    times_s: FloatArray
    profile_times_s: FloatArray
    targets: FloatArray
    setpoints: FloatArray
    measured: FloatArray
    wrench: FloatArray | None
    commands: tuple[tuple[int, str], ...]
    dropped: dict[str, int]


def recorded_run(arrays: BagArrays, *, with_wrench: bool | None = None) -> RecordedRun:
    """The steps present on every control topic of the run, with their run times.

    ``with_wrench``: include ``/balance/wrench`` (the model's input); default: if the bag has it.
    """
    if with_wrench is None:
        with_wrench = topics.BALANCE_WRENCH in arrays.topics
    names = [topics.PLATFORM_MEASURED, topics.MODEL_TARGET, topics.PLATFORM_SETPOINT]
    if with_wrench:
        names.append(topics.BALANCE_WRENCH)
    stamps, values = arrays.aligned(names)
    if stamps.size == 0:
        raise DataError(f"bag {arrays.path}: no step has a message on every one of {names}")
    dropped = {name: len(arrays.topic(name)) - int(stamps.size) for name in names}
    measured_origin = int(arrays.topic(topics.PLATFORM_MEASURED).stamp_ns.min())
    origin = int(arrays.topic(topics.BALANCE_WRENCH).stamp_ns.min()) if with_wrench else None
    times = (stamps - (measured_origin if origin is None else origin)) * S_PER_NS
    commands: list[tuple[int, str]] = []
    if SETPOINT_COMMAND_TOPIC in arrays.topics:
        command_topic = arrays.topics[SETPOINT_COMMAND_TOPIC]
        for log_ns, command in zip(command_topic.log_ns, command_topic.values, strict=True):
            step = int(np.searchsorted(stamps, log_ns, side="right"))
            commands.append((step, str(command)))
    return RecordedRun(
        stamps_ns=stamps,
        times_s=np.asarray(times, dtype=np.float64),
        profile_times_s=np.asarray((stamps - measured_origin) * S_PER_NS, dtype=np.float64),
        targets=values[topics.MODEL_TARGET],
        setpoints=values[topics.PLATFORM_SETPOINT],
        measured=values[topics.PLATFORM_MEASURED],
        wrench=values[topics.BALANCE_WRENCH] if with_wrench else None,
        commands=tuple(commands),
        dropped=dropped,
    )


BEFORE_COMPENSATION: Final = (
    "its config has no compensation section (recorded before the compensation existed): "
    "replayed without compensation, as it ran"
)


def recorded_config(arrays: BagArrays) -> tuple[Any, str]:
    """The :class:`~sim_core.run_config.RunConfig` a bag was recorded with, and a note
    ("" or :data:`BEFORE_COMPENSATION`).

    A bag records its whole resolved config. One without a ``compensation`` section was recorded
    before the compensation existed, so it ran without: read with today's default (on), it would
    be replayed with stages it never had.
    """
    import dataclasses

    import yaml

    from sim_core.run_config import run_config_from_mapping

    if not arrays.config_text:
        raise DataError(
            f"bag {arrays.path}: no config.yaml attachment (not recorded by hybrid-tunnel?)"
        )
    try:
        data = yaml.safe_load(arrays.config_text)
    except yaml.YAMLError as error:
        raise DataError(f"bag {arrays.path}: config.yaml attachment is not YAML: {error}") from None
    config = run_config_from_mapping(data)
    if isinstance(data, dict) and "compensation" not in data:
        off = dataclasses.replace(config.compensation, enabled=False)
        return dataclasses.replace(config, compensation=off), BEFORE_COMPENSATION
    return config, ""


# --- the platform's record: what was commanded and what was measured ---------------------------


def platform_record(arrays: BagArrays) -> Any:
    """The :class:`~sim_core.studies.identify.Record` of a run's platform: the setpoints
    (``/platform/setpoint``, the command sent at ``t_k``) and the measured states
    (``/platform/measured`` at ``t_k``) at the stamps both topics have, the first ``n + 1`` of
    them: ``command`` the first ``n`` setpoints, ``measured`` all ``n + 1`` states. Stamps off
    the loop grid (a step missing on a topic) are kept, for the identification to refuse."""
    from sim_core.studies.identify import Record

    stamps, values = arrays.aligned((topics.PLATFORM_SETPOINT, topics.PLATFORM_MEASURED))
    if stamps.size < 2:
        raise DataError(
            f"bag {arrays.path}: {stamps.size} steps with both a setpoint and a measured state "
            f"({len(arrays.topics.get(topics.PLATFORM_SETPOINT, ()))} on "
            f"{topics.PLATFORM_SETPOINT}); expected a run's record"
        )
    steps = np.diff(stamps)
    period_ns = int(np.median(steps))
    return Record(
        command=np.asarray(values[topics.PLATFORM_SETPOINT][:-1], dtype=np.float64),
        measured=np.asarray(values[topics.PLATFORM_MEASURED], dtype=np.float64),
        stamps_ns=stamps,
        period_s=period_ns * S_PER_NS,
    )
