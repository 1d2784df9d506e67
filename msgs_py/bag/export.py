"""A recorded run as one table, one row per loop tick: for CSV and MAT files a lab's own tools
read (``hybrid-tunnel bag export``).

The rows are the ticks of the platform's measured state (``/platform/measured``, by stamp); each
other control topic is placed on the row of its own stamp (the stamp of the tick it answers or
commands, as every stage stamps its output), NaN where the bag holds none. Time ``time_s`` is the
stamp less the first measured state's. The supervisor's state is held from its change on (a
string column; in a MAT file its transitions, times and states, are their own variables). A topic
of a namespaced run (``/rig_a/platform/measured``) is that run's: the namespace is kept in
:attr:`RunTable.namespace`.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from msgs_py import convert, topics
from msgs_py.bag.reader import read_bag
from msgs_py.topics import WRENCH_COMPONENTS
from sim_core.model.assembly import ACCELERATIONS, MOTION, RATES

MOTION_COLUMNS = (*MOTION, *RATES, *ACCELERATIONS)
"""A motion's six columns (position, rate, acceleration of heave and pitch), as the model's."""
WRENCH_COLUMNS = WRENCH_COMPONENTS
MOTION_TOPICS = {
    topics.PLATFORM_MEASURED: "measured",
    topics.PLATFORM_SETPOINT: "setpoint",
    topics.MODEL_TARGET: "target",
}
"""Motion topics -> their columns' prefix."""
WRENCH_PREFIX = "balance"


@dataclass
class RunTable:
    """The table of a run (module docstring)."""

    stamps_ns: NDArray[np.int64]
    columns: dict[str, NDArray[np.float64]]
    """Column name -> values per row (``time_s`` first)."""
    states: list[tuple[int, str]] = field(default_factory=list)
    """The supervisor's (stamp_ns, state) changes."""
    namespace: str = ""

    def state_column(self) -> list[str]:
        """The supervisor's state at each row, held from its change ("" before the first)."""
        out, i, current = [], 0, ""
        for stamp in self.stamps_ns:
            while i < len(self.states) and self.states[i][0] <= stamp:
                current = self.states[i][1]
                i += 1
            out.append(current)
        return out


def _split(topic: str) -> tuple[str, str]:
    """(namespace, the topic's own name) of a recorded topic."""
    for name in (*MOTION_TOPICS, topics.BALANCE_WRENCH, topics.SUPERVISOR_STATE):
        if topic.endswith(name):
            return topic[: -len(name)], name
    return "", topic


def run_table(bag: str | Path) -> RunTable:
    """The table of the bag (a run directory, a bag directory or an ``.mcap``)."""
    samples: dict[str, dict[int, NDArray[np.float64]]] = {}
    states: list[tuple[int, str]] = []
    namespace = ""
    for record in read_bag(bag):
        space, name = _split(record.topic)
        if name in MOTION_TOPICS or name == topics.BALANCE_WRENCH:
            namespace = namespace or space
            message = record.message
            if name in MOTION_TOPICS:
                values = convert.joint_trajectory_from_msg(message).ravel()  # (p, v, a) x axes
            else:
                values = convert.wrench_from_msg(message, frame_id=None)
            samples.setdefault(name, {})[convert.header_stamp_ns(message)] = values  # re-sent
        elif name == topics.SUPERVISOR_STATE:
            state = str(record.message.data)
            if not states or states[-1][1] != state:
                states.append((record.stamp_ns, state))
    measured = samples.get(topics.PLATFORM_MEASURED, {})
    if not measured:
        raise ValueError(f"{bag}: no {topics.PLATFORM_MEASURED} in the bag: no ticks to export")
    stamps = np.array(sorted(measured), dtype=np.int64)
    columns: dict[str, NDArray[np.float64]] = {"time_s": (stamps - stamps[0]) * 1e-9}
    for name, prefix in (*MOTION_TOPICS.items(), (topics.BALANCE_WRENCH, WRENCH_PREFIX)):
        by_stamp = samples.get(name)
        if by_stamp is None:
            continue
        names = WRENCH_COLUMNS if name == topics.BALANCE_WRENCH else MOTION_COLUMNS
        nan = np.full(len(names), np.nan)
        block = np.array([by_stamp.get(int(s), nan) for s in stamps], dtype=float)
        for j, column in enumerate(names):
            columns[f"{prefix}_{column}"] = block[:, j]
    return RunTable(stamps, columns, states, namespace)


def write_csv(table: RunTable, path: Path) -> Path:
    """One row per tick: ``time_s``, ``stamp_ns``, the columns, ``supervisor_state``."""
    names = list(table.columns)
    states = table.state_column()
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow([names[0], "stamp_ns", *names[1:], "supervisor_state"])
        for i, stamp in enumerate(table.stamps_ns):
            row = [repr(float(table.columns[n][i])) for n in names]
            writer.writerow([row[0], int(stamp), *row[1:], states[i]])
    return path


def write_mat(table: RunTable, path: Path) -> Path:
    """A MATLAB file (``scipy.io.savemat``, format 5): every column a vector of its name,
    ``stamp_ns`` (int64), and the supervisor's changes as ``state_time_s`` and ``state``."""
    import scipy.io

    data: dict[str, Any] = dict(table.columns)
    data["stamp_ns"] = table.stamps_ns
    first = int(table.stamps_ns[0])
    data["state_time_s"] = np.array([(t - first) * 1e-9 for t, _ in table.states], dtype=float)
    data["state"] = np.array([state for _, state in table.states], dtype=object)
    scipy.io.savemat(path, data, do_compression=True, oned_as="column")
    return path
