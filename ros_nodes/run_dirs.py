"""Where ``hybrid-tunnel run`` and ``simulate`` write: each run its own directory, and ``latest``.

``--out DIR`` is the directory that holds the runs, not the run itself: a run goes to
``DIR/<name>-<YYYYmmdd-HHMMSS>`` (UTC; ``-2``, ``-3``, ... when that name is taken), where
``<name>`` is ``<mode>-<clock>`` for ``run`` and the kind (``hybrid``, ...) for ``simulate``,
and ``DIR/latest`` is a relative symbolic link to the newest run. The directory is *made* here,
atomically (``mkdir`` fails on a name another process took between the look and the make, and
the next suffix is tried), so two runs started in the same second in one ``DIR`` get two
directories. A command repeated as is never overwrites an earlier run and never refuses to start,
the way a NASTRAN or ROS 2 bag user expects (``ros2 bag record`` names each bag by its start time).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from sim_core.errors import ConfigError

LATEST = "latest"
"""Name of the link to the newest run inside ``--out``."""
DEFAULT_PARENT = Path("runs")
MAX_SUFFIX = 10_000
"""Most suffixes tried (a bound far above any number of runs started in one second)."""


def _check_parent(parent: Path) -> None:
    if parent.exists() and not parent.is_dir():
        raise ConfigError(f"--out {parent}: exists and is not a directory; expected a directory")
    if parent.name == LATEST:
        raise ConfigError(f"--out {parent}: expected the runs' directory, not its {LATEST!r} link")


def make_run_dir(parent: Path, name: str, now_s: float | None = None) -> Path:
    """Make, atomically, a directory ``parent/<name>-<UTC stamp>[-N]`` no run has used; returns
    it (empty). ``parent`` is made when missing."""
    _check_parent(parent)
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(time.time() if now_s is None else now_s))
    base = f"{name}-{stamp}"
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {parent}: cannot create directory: {exc.strerror}") from None
    for n in range(1, MAX_SUFFIX + 1):
        candidate = parent / (base if n == 1 else f"{base}-{n}")
        if candidate.is_symlink():
            continue
        try:
            candidate.mkdir()
        except FileExistsError:
            continue  # taken, by an earlier run or by one started at the same moment
        except OSError as exc:
            message = f"--out {parent}: cannot create {candidate.name}: {exc.strerror}"
            raise ConfigError(message) from None
        return candidate
    raise ConfigError(f"--out {parent}: {MAX_SUFFIX} runs named {base} already; expected fewer")


def new_run_dir(parent: Path, mode: str, clock: str, now_s: float | None = None) -> Path:
    """The new, empty directory of a ``run`` (:func:`make_run_dir` of ``<mode>-<clock>``)."""
    return make_run_dir(parent, f"{mode}-{clock}", now_s)


def discard_if_empty(run_dir: Path) -> bool:
    """Remove ``run_dir`` when nothing was written into it (a run refused before it started);
    returns whether it was removed. A directory with anything in it is kept."""
    try:
        run_dir.rmdir()
    except OSError:
        return False
    return True


def point_latest(run_dir: Path) -> Path:
    """Make ``run_dir.parent/latest`` link to ``run_dir`` (atomically replaced); returns the link.

    A ``latest`` that is a real directory (not a link) is left alone and refused.
    """
    link = run_dir.parent / LATEST
    if link.exists() and not link.is_symlink():
        raise ConfigError(f"{link}: exists and is not a link; expected to link it to the last run")
    temporary = run_dir.parent / f".{LATEST}.{os.getpid()}"
    if temporary.is_symlink() or temporary.exists():
        temporary.unlink()
    temporary.symlink_to(run_dir.name)
    os.replace(temporary, link)
    return link


SUMMARY = "summary.json"
"""The run's summary inside its directory (docs/run_summary.md)."""


def read_summary(run_dir: Path | None) -> dict[str, Any]:
    """A run directory's summary.json as a dict; {} when there is none or it does not read."""
    if run_dir is None:
        return {}
    try:
        data = json.loads((run_dir / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def summary_value(summary: Any, *keys: str) -> Any:
    """``summary[k1][k2]...``, None where a key is missing."""
    for key in keys:
        if not isinstance(summary, dict):
            return None
        summary = summary.get(key)
    return summary
