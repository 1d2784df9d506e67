"""Run directories of ``hybrid-tunnel run`` and ``simulate`` (ros_nodes.run_dirs): each run its
own directory under ``--out``, made atomically, ``latest`` linking to the newest; never
overwriting, never refusing a repeated command, never two runs in one directory."""

from __future__ import annotations

import calendar
import multiprocessing
import time
from pathlib import Path

import pytest

from ros_nodes import run_dirs
from sim_core.errors import ConfigError

NOON = calendar.timegm(time.strptime("2026-12-16 12:00:05", "%Y-%m-%d %H:%M:%S"))


def test_the_name_is_mode_clock_and_the_utc_start(tmp_path: Path) -> None:
    run = run_dirs.new_run_dir(tmp_path / "runs", "feedback", "lockstep", NOON)
    assert run == tmp_path / "runs" / "feedback-lockstep-20261216-120005"
    assert run.is_dir() and not any(run.iterdir()), "the run's directory is made, empty"


def test_runs_started_in_the_same_second_get_their_own_directories(tmp_path: Path) -> None:
    # issue 20: two runs in one second took the same name (the name was picked, not made)
    first = run_dirs.new_run_dir(tmp_path, "feedforward", "realtime", NOON)
    second = run_dirs.new_run_dir(tmp_path, "feedforward", "realtime", NOON)
    third = run_dirs.make_run_dir(tmp_path, "feedforward-realtime", NOON)
    assert [first.name + "-2", first.name + "-3"] == [second.name, third.name]
    assert all(run.is_dir() for run in (first, second, third))


def _make_in(parent: str, queue: multiprocessing.Queue) -> None:  # type: ignore[type-arg]
    queue.put(str(run_dirs.make_run_dir(Path(parent), "hybrid", NOON)))


def test_processes_racing_for_one_name_each_get_a_directory(tmp_path: Path) -> None:
    """Several processes make their run directory at once (one stamp): each gets its own."""
    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    workers = [context.Process(target=_make_in, args=(str(tmp_path), queue)) for _ in range(4)]
    for worker in workers:
        worker.start()
    made = sorted(queue.get(timeout=60) for _ in workers)
    for worker in workers:
        worker.join(timeout=60)
    assert len(set(made)) == 4, made
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(Path(m).name for m in made)


def test_an_empty_refused_run_leaves_nothing_and_a_written_one_stays(tmp_path: Path) -> None:
    empty = run_dirs.make_run_dir(tmp_path, "x", NOON)
    assert run_dirs.discard_if_empty(empty) and not empty.exists()
    kept = run_dirs.make_run_dir(tmp_path, "x", NOON)
    (kept / "summary.json").write_text("{}")
    assert not run_dirs.discard_if_empty(kept) and (kept / "summary.json").is_file()


def test_latest_follows_the_newest_run_and_is_relative(tmp_path: Path) -> None:
    runs = []
    for offset in (0, 1):
        run = run_dirs.new_run_dir(tmp_path, "feedback", "lockstep", NOON + offset)
        (run / "summary.json").write_text(str(offset))
        link = run_dirs.point_latest(run)
        runs.append(run)
        assert link == tmp_path / "latest" and link.readlink() == Path(run.name)
        assert (link / "summary.json").read_text() == str(offset)
    assert all(run.is_dir() for run in runs), "an earlier run was removed"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*(r.name for r in runs), "latest"])


def test_a_latest_directory_or_a_file_as_out_is_refused(tmp_path: Path) -> None:
    (tmp_path / "latest").mkdir()
    run = tmp_path / "feedback-lockstep-x"
    run.mkdir()
    with pytest.raises(ConfigError, match="latest: exists and is not a link"):
        run_dirs.point_latest(run)
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match="not a directory"):
        run_dirs.new_run_dir(tmp_path / "file", "feedback", "lockstep")
    with pytest.raises(ConfigError, match="not its 'latest' link"):
        run_dirs.new_run_dir(tmp_path / "latest", "feedback", "lockstep")
