"""Running a test campaign (:mod:`sim_core.campaign`): one ``hybrid-tunnel run`` per test point, an
index of the points in SQLite, resumable.

The campaign's directory holds ``matrix.yaml`` (the campaign file it runs, copied at its first
run: a directory is one campaign), ``campaign.sqlite`` (the index: one row per point, its values,
its run directory, how it ended and its figures), ``points/NAME.yaml`` (each point's complete run
config) and ``runs/NAME/`` (each point's runs, as ``run --out`` makes them, ``latest`` the last).

A point is complete when its run ended ``done`` (within or out of tolerance); a resumed campaign
skips complete points and runs the others again (a fault, an e-stop, an interruption). Each run is
its own process (and session); a Ctrl-C (SIGINT or SIGTERM) of the campaign is passed on to it:
the run stops as a run's end does (exit 130; a second Ctrl-C brakes it, as for ``run``) and the
campaign stops after it, its point left to run again. A point that ends
otherwise stops the campaign, unless ``continue_on_fault``. The run's ``summary.json`` records
the point (``campaign``: the campaign file, the point's name and values).
"""

from __future__ import annotations

import contextlib
import json
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from ros_nodes.run_dirs import SUMMARY, read_summary, summary_value
from sim_core.campaign import Campaign, TestPoint
from sim_core.errors import ConfigError
from sim_core.run.preflight import check_run
from sim_core.run_config import run_config_text

INDEX = "campaign.sqlite"
MATRIX = "matrix.yaml"
COMPLETE = ("done", "out_of_tolerance")
"""End states of a point that a resumed campaign skips."""
EXIT_STATES = {0: "done", 7: "out_of_tolerance", 6: "estopped", 130: "interrupted", 2: "refused"}
"""The run's exit code -> the point's state (1: ``fault`` or ``failed``, from its summary)."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS points (
    name TEXT PRIMARY KEY,
    position INTEGER NOT NULL,
    point_values TEXT NOT NULL,
    state TEXT NOT NULL,
    exit_code INTEGER,
    run_dir TEXT,
    started_utc TEXT,
    wall_s REAL,
    final_state TEXT,
    reason TEXT,
    peak_root_bending_moment_nm REAL,
    moment_error REAL,
    estimated_moment_error REAL,
    within_tolerance INTEGER
)
"""
COLUMNS = (
    "name",
    "position",
    "point_values",
    "state",
    "exit_code",
    "run_dir",
    "started_utc",
    "wall_s",
    "final_state",
    "reason",
    "peak_root_bending_moment_nm",
    "moment_error",
    "estimated_moment_error",
    "within_tolerance",
)


@contextlib.contextmanager
def open_index(out: Path) -> Iterator[sqlite3.Connection]:
    """The campaign's index (created with its table when new); committed on leaving."""
    connection = sqlite3.connect(out / INDEX)
    try:
        connection.execute(_SCHEMA)
        yield connection
        connection.commit()
    finally:
        connection.close()


def index_rows(out: Path) -> list[dict[str, Any]]:
    """Every point of the index, in the campaign's order, its values decoded."""
    if not (out / INDEX).is_file():
        raise ConfigError(f"{out}: no campaign here ({INDEX} missing): run `campaign run` first")
    with open_index(out) as index:
        rows = index.execute(f"SELECT {', '.join(COLUMNS)} FROM points ORDER BY position")
        found = [dict(zip(COLUMNS, row, strict=True)) for row in rows]
    for row in found:
        row["point_values"] = json.loads(row["point_values"])
    return found


def _claim(out: Path, campaign: Campaign) -> None:
    """Make ``out`` this campaign's directory, or refuse one that holds another."""
    out.mkdir(parents=True, exist_ok=True)
    text = campaign.path.read_text(encoding="utf-8")
    matrix = out / MATRIX
    if matrix.exists() and matrix.read_text(encoding="utf-8") != text:
        raise ConfigError(
            f"{out} holds another campaign ({matrix} differs from {campaign.path}): give the "
            "campaign its own --out, or the same file to resume it"
        )
    matrix.write_text(text, encoding="utf-8")
    (out / "points").mkdir(exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)


def _state_of(index: sqlite3.Connection, name: str) -> str | None:
    row = index.execute("SELECT state FROM points WHERE name = ?", (name,)).fetchone()
    return None if row is None else str(row[0])


def _record(
    out: Path,
    campaign: Campaign,
    point: TestPoint,
    code: int,
    *,
    started: str,
    wall_s: float,
    interrupted: bool,
) -> str:
    """File the point's run in the index (and the point in its summary.json); its state."""
    latest = out / "runs" / point.name / "latest"
    run_dir = latest.resolve() if latest.exists() else None
    summary = read_summary(run_dir)
    state = EXIT_STATES.get(code)
    if state is None:
        state = "fault" if summary.get("final_state") == "fault" else "failed"
    if interrupted and state not in COMPLETE:
        state = "interrupted"  # whatever the run made of it (a signal before its handlers...)
    if run_dir is not None and summary:
        summary["campaign"] = {
            "file": str(campaign.path),
            "point": point.name,
            "values": point.values,
        }
        (run_dir / SUMMARY).write_text(json.dumps(summary, indent=2), encoding="utf-8")
    j_metrics = summary.get("j_metrics", {})
    row = (
        point.name,
        point.index,
        json.dumps(point.values),
        state,
        code,
        None if run_dir is None else str(run_dir),
        started,
        wall_s,
        summary.get("final_state"),
        summary.get("reason"),
        summary_value(j_metrics, "peak_root_bending_moment_nm"),
        summary_value(j_metrics, "vs_freeflight_moment_x_nm", "normalized_peak_error"),
        summary_value(summary, "fidelity", "estimated_error", "moment_x_nm"),
        summary_value(summary, "fidelity", "within_tolerance"),
    )
    with open_index(out) as index:
        index.execute(
            f"INSERT OR REPLACE INTO points ({', '.join(COLUMNS)}) "
            f"VALUES ({', '.join('?' * len(COLUMNS))})",
            row,
        )
    return state


def _say(line: str) -> None:
    print(line, flush=True)  # between the runs' own lines, in order, on a pipe too


def run_command(campaign: Campaign, point: TestPoint, out: Path) -> list[str]:
    """The ``hybrid-tunnel run`` of ``point``."""
    config = out / "points" / f"{point.name}.yaml"
    config.write_text(run_config_text(point.config), encoding="utf-8")
    command = [sys.executable, "-m", "ros_nodes.cli.main", "run", campaign.mode]
    command += ["--clock", campaign.clock, "--config", str(config)]
    return [*command, "--out", str(out / "runs" / point.name)]


def run_campaign(
    campaign: Campaign,
    out: Path,
    *,
    continue_on_fault: bool = False,
    printer: Callable[[str], None] | None = None,
) -> int:
    """Run every point not yet complete (module docstring), every point's config first checked
    as ``run`` checks it (a ``ConfigError`` naming the point before anything runs); the exit code:
    0 every point complete, 1 a point that ended otherwise, 130 interrupted."""
    if printer is None:
        printer = _say
    for point in campaign.points:  # the run's own check, every point before the first runs
        check_run(
            point.config,
            f"{campaign.path}: point {point.name}",
            envelope=campaign.mode == "feedback",
        )
    _claim(out, campaign)
    interrupted = False
    running: list[subprocess.Popen[bytes]] = []

    def on_signal(signum: int, frame: object) -> None:
        # the run is in a session of its own (a terminal's Ctrl-C reaches only this process):
        # each signal is passed on once, so a first stops the run as its end does and a second
        # brakes it, as for `run` itself; then the campaign stops
        nonlocal interrupted
        interrupted = True
        for process in running:
            if process.poll() is None:
                process.send_signal(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    stopped = False
    try:
        total = len(campaign.points)
        for point in campaign.points:
            with open_index(out) as index:
                state = _state_of(index, point.name)
            if state in COMPLETE:
                printer(f"campaign: point {point.index + 1}/{total} {point.name}: {state}, skipped")
                continue
            if interrupted:  # between two points
                printer("campaign: interrupted; run it again to resume from this point")
                return 130
            printer(f"campaign: point {point.index + 1}/{total} {point.name}")
            started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
            begin = time.monotonic()
            process = subprocess.Popen(run_command(campaign, point, out), start_new_session=True)
            running[:] = [process]
            if interrupted:  # a signal came while the run was being started: pass it on
                process.send_signal(signal.SIGINT)
            code = process.wait()
            running.clear()
            state = _record(
                out,
                campaign,
                point,
                code,
                started=started,
                wall_s=time.monotonic() - begin,
                interrupted=interrupted,
            )
            printer(f"campaign: point {point.name}: {state} (exit {code})")
            if interrupted:
                printer("campaign: interrupted; run it again to resume from this point")
                return 130
            if state not in COMPLETE and not continue_on_fault:
                printer(
                    f"campaign: stopped at {point.name} ({state}); --continue-on-fault runs "
                    "the other points anyway, and a run again retries it"
                )
                stopped = True
                break
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    rows = index_rows(out)
    complete = sum(row["state"] in COMPLETE for row in rows)
    printer(f"campaign: {complete} of {len(campaign.points)} points complete, index {out / INDEX}")
    return 1 if stopped or complete < len(campaign.points) else 0
