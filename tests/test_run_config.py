"""Run config: the shipped default, round trips, errors, and the schema document."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from sim_core.errors import ConfigError
from sim_core.model.aircraft import placed_components, rest_of_aircraft
from sim_core.run_config import (
    load_run_config,
    run_config_from_mapping,
    run_config_text,
    schema_markdown,
    with_changes,
)


def test_default_loads_and_round_trips_through_its_text():
    config = load_run_config()
    assert config.wing.name == "thesis_equivalent_beam"
    assert run_config_from_mapping(yaml.safe_load(run_config_text(config))) == config


def test_table_3_8_cg_and_the_stated_271_mm():
    config = load_run_config()
    # Table 3.8: sum(m x) / sum(m) with the 2.0 kg wing at 250 mm = 287.75 mm
    masses = [0.12, 0.451, 0.063, 0.016, 0.016, 0.036, 0.043, 2.0, 0.01, 0.05]
    stations = [27, 400, 400, 250, 1000, 200, 200, 250, 1000, 1050]
    x_cg = sum(m * x for m, x in zip(masses, stations, strict=True)) / sum(masses)
    assert rest_of_aircraft(config.aircraft).x_cg_complete_m * 1000 == pytest.approx(x_cg)
    moved = with_changes(config, aircraft={"x_cg_mm": 271.0})
    assert rest_of_aircraft(moved.aircraft).x_cg_complete_m == pytest.approx(0.271)
    batteries = [c for c in placed_components(moved.aircraft) if c.adjustable]
    assert all(c.x_m < 0.4 for c in batteries)


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"flight": {"speed_m_s": 0}}, "flight.speed_m_s = 0"),
        ({"aero": {"n_strips": 0}}, "aero.n_strips = 0"),
        ({"gust": {"gradient_m": -1}}, "gust.gradient_m = -1"),
        ({"loop": {"period_s": 0}}, "loop.period_s = 0.0: expected a number > 0"),
    ],
)
def test_bad_values_name_the_field(change, fragment):
    with pytest.raises(ConfigError, match=fragment.replace(".", r"\.")):
        with_changes(load_run_config(), **change)


def test_schema_document_is_current(repo):
    text = (repo / "docs" / "run_config.md").read_text(encoding="utf-8")
    assert schema_markdown() in text, "docs/run_config.md is stale: hybrid-tunnel config --schema"
    # Markdown, not the docstrings' reStructuredText
    for raw in ("``", ":class:", ":func:", ":mod:", ":data:"):
        assert raw not in schema_markdown(), f"raw {raw!r} in hybrid-tunnel config --schema"


def test_config_check_command(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("wing: thesis_wing.yaml\naircraft: {}\ngust: {kind: one_minus_cosine}\n")
    result = subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", "config", "--check", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2 and "aircraft" in result.stderr and "missing" in result.stderr


def test_limits_tighter_than_the_gust_needs_are_refused():
    from sim_core.run.preflight import check_envelope

    config = load_run_config()
    need = check_envelope(config)["heave_m"]["max_abs_rate"]  # the default fits
    tight = with_changes(config, platform={"heave_limits": {"max_velocity": 0.5 * need}})
    with pytest.raises(ConfigError) as info:
        check_envelope(tight)
    message = str(info.value)
    assert "platform.heave_limits.max_velocity" in message
    assert f"{need:.4g}" in message and f"{0.5 * need:.4g}" in message


def test_partial_section_keeps_the_declared_defaults():
    from sim_core.loop.platform_config import AxisLimits

    changed = with_changes(load_run_config(), platform={"pitch_limits": {"max_jerk": 4000.0}})
    pitch = changed.platform.pitch_limits
    assert pitch.max_jerk == 4000.0
    assert pitch.stroke_max == AxisLimits.pitch_default().stroke_max  # 15 deg, not heave's 0.1 m


def test_removed_platform_period_is_accepted_when_it_is_the_loop_period():
    # configs and bags written before the loop period was held once carry platform.period_s
    data = yaml.safe_load(run_config_text(load_run_config()))
    data["loop"]["period_s"] = 0.0005
    data["platform"]["period_s"] = 0.0005
    with pytest.warns(DeprecationWarning, match=r"platform\.period_s"):
        config = run_config_from_mapping(data)
    assert config.loop.period_s == 0.0005
    data["platform"]["period_s"] = 0.001
    with pytest.raises(ConfigError, match=r"platform\.period_s = 0\.001: removed"):
        run_config_from_mapping(data)
