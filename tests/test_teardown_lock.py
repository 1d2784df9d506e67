"""The domain's teardown lock (ros_nodes.teardown): one participant torn down at a time, bounded."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ros_nodes import teardown


@pytest.fixture
def lock_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(teardown, "LOCK_DIR", tmp_path)
    return tmp_path


def _holder(lock_dir: Path, domain: str) -> subprocess.Popen[str]:
    """Another process holding ``domain``'s teardown lock until its stdin closes."""
    code = (
        "import sys; from pathlib import Path; from ros_nodes import teardown\n"
        f"teardown.LOCK_DIR = Path({str(lock_dir)!r})\n"
        f"with teardown.participant_teardown({domain!r}) as held:\n"
        "    print(held, flush=True); sys.stdin.read()\n"
    )
    process = subprocess.Popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert process.stdout is not None
    assert process.stdout.readline().strip() == "True"
    return process


def test_a_second_teardown_of_the_domain_waits_for_the_first(lock_dir: Path) -> None:
    holder = _holder(lock_dir, "171")
    try:
        with teardown.participant_teardown("171", wait_s=0.2) as held:
            assert not held, "took the lock another process holds"
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=10)
    with teardown.participant_teardown("171", wait_s=5.0) as held:
        assert held, "the lock was not free once its holder exited"


def test_another_domain_is_not_held_up(lock_dir: Path) -> None:
    holder = _holder(lock_dir, "172")
    try:
        with teardown.participant_teardown("173", wait_s=0.0) as held:
            assert held
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=10)


def test_a_killed_holder_frees_the_lock(lock_dir: Path) -> None:
    holder = _holder(lock_dir, "174")
    holder.kill()
    holder.wait(timeout=10)
    with teardown.participant_teardown("174", wait_s=5.0) as held:
        assert held, "a killed holder's lock was not freed"


def test_the_domain_comes_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ROS_DOMAIN_ID", "42")
    assert teardown.teardown_lock_path().name == "42.teardown.lock"
    monkeypatch.delenv("ROS_DOMAIN_ID")
    assert teardown.teardown_lock_path().name == "0.teardown.lock"
