"""One validation before any node starts: ``config --check --for run`` accepts exactly what
``run`` accepts, and a unit mistake (ms typed as s, km/h typed as m/s) is refused naming the file,
the field and the likely mistake (issue 20: a 12 s servo delay reached the rig)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from sim_core.errors import ConfigError
from sim_core.run import preflight
from sim_core.run_config import load_run_config, with_changes

REPO = Path(__file__).resolve().parent.parent
DEFAULT_RUN = REPO / "sim_core" / "data" / "default_run.yaml"


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=REPO,
    )


def _config(tmp_path: Path, section: str, changes: dict[str, object]) -> Path:
    """The default run config with ``section`` (dotted) updated; its wing path made absolute."""
    data = yaml.safe_load(DEFAULT_RUN.read_text())
    data["wing"] = str(DEFAULT_RUN.parent / data["wing"])
    node = data
    for key in section.split("."):
        node = node.setdefault(key, {})
    node.update(changes)
    path = tmp_path / "my_run.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


# field, section, value, the unit hint: 12 (ms typed as s) is also beyond every consumer's 1 s
UNIT_MISTAKES = [
    ("platform.heave_servo.delay_s", "platform.heave_servo", {"delay_s": 12}, "is it 12 ms?"),
    ("platform.pitch_servo.delay_s", "platform.pitch_servo", {"delay_s": 0.5}, "is it 0.5 ms?"),
    ("flight.speed_m_s", "flight", {"speed_m_s": 72}, "is it 72 km/h?"),
]


@pytest.mark.parametrize(("field", "section", "changes", "hint"), UNIT_MISTAKES)
def test_config_check_for_run_refuses_a_unit_mistake_naming_file_field_and_hint(
    tmp_path: Path, field: str, section: str, changes: dict[str, object], hint: str
) -> None:
    path = _config(tmp_path, section, changes)
    result = _cli("config", "--check", str(path), "--for", "run")
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stdout + result.stderr
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert str(path) in lines[0] and f"{field} = " in lines[0] and hint in lines[0], lines[0]
    assert "stroke" not in lines[0], "a km/h speed was blamed on the stroke"


def test_run_refuses_a_unit_mistake_before_any_node_starts(tmp_path: Path) -> None:
    """`run` makes the same check as `config --check --for run`, before any node or directory."""
    path = _config(tmp_path, "platform.heave_servo", {"delay_s": 12})
    out = tmp_path / "runs"
    result = _cli(
        "run", "feedback", "--clock", "lockstep", "--config", str(path), "--out", str(out)
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stdout + result.stderr
    assert len(lines) == 1 and str(path) in lines[0], result.stderr
    assert "platform.heave_servo.delay_s = 12" in lines[0] and "is it 12 ms?" in lines[0], lines
    assert "ROS_DOMAIN_ID" not in result.stdout, "nodes were started: " + result.stdout
    assert not out.exists(), "a refused run left a directory"


def test_the_servo_delay_is_bounded_as_the_assumed_platform_bounds_it() -> None:
    """Every consumer of a servo's delay (the assumed platform of the compensation, built from
    it) bounds it at 1 s; the servo's own schema says the same."""
    import dataclasses

    from sim_core.loop.assumed_platform import AssumedAxis
    from sim_core.loop.platform_config import ServoAxisConfig

    def upper(cls: type) -> object:
        return {f.name: f for f in dataclasses.fields(cls)}["delay_s"].metadata["le"]

    assert upper(ServoAxisConfig) == upper(AssumedAxis) == 1.0
    with pytest.raises(ConfigError, match=r"delay_s = 1\.5: expected a number >= 0 and <= 1"):
        ServoAxisConfig(delay_s=1.5)


def test_plausible_figures_pass_and_the_bounds_are_inclusive() -> None:
    config = load_run_config()
    preflight.check_plausible(config)  # the default: 1 ms, 20 m/s
    edge = with_changes(config, flight={"speed_m_s": preflight.TUNNEL_MAX_SPEED_M_S})
    preflight.check_plausible(edge)
    with pytest.raises(ConfigError, match=r"flight\.speed_m_s = 35\.1"):
        preflight.check_plausible(with_changes(config, flight={"speed_m_s": 35.1}))


def test_a_valid_config_passes_the_run_check_with_its_envelope(tmp_path: Path) -> None:
    path = _config(tmp_path, "flight", {})
    result = _cli("config", "--check", str(path), "--for", "run")
    assert result.returncode == 0, result.stderr
    assert "valid" in result.stdout and "needs heave" in result.stdout, result.stdout


@pytest.mark.parametrize("where", ["heave_servo", "pitch_servo", "assumed"])
def test_the_plausible_delay_bound_is_0_2_s_inclusive_for_every_delay(where: str) -> None:
    import dataclasses

    from sim_core.loop.assumed_platform import AssumedPlatform

    config = load_run_config()

    def with_delay(delay_s: float):  # type: ignore[no-untyped-def]
        if where == "assumed":
            axis = AssumedPlatform().heave
            assumed = AssumedPlatform(heave=dataclasses.replace(axis, delay_s=delay_s))
            compensation = dataclasses.replace(config.compensation, assumed_platform=assumed)
            return dataclasses.replace(config, compensation=compensation)
        servo = dataclasses.replace(getattr(config.platform, where), delay_s=delay_s)
        return dataclasses.replace(
            config, platform=dataclasses.replace(config.platform, **{where: servo})
        )

    preflight.check_plausible(with_delay(0.2))
    field = "compensation.assumed_platform.heave" if where == "assumed" else f"platform.{where}"
    with pytest.raises(ConfigError, match=rf"{field}\.delay_s = 0\.201: .*is it 0\.201 ms\?"):
        preflight.check_plausible(with_delay(0.201))
