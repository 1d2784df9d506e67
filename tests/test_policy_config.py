"""The run config's sections of a run's rules (supervisor, guard, hold, tracking, overrun,
lockstep, faults): read from a file like every section, validated, with the defaults docs/safety.md
gives."""

from __future__ import annotations

import pytest

from sim_core.config.schema import load_yaml
from sim_core.errors import ConfigError
from sim_core.run.supervisor import SupervisorConfig
from sim_core.run_config import (
    DEFAULT_RUN_CONFIG,
    RunConfig,
    load_run_config,
    run_config_from_mapping,
)


def _with(**sections: dict) -> RunConfig:
    """The shipped default run with ``sections`` written into its file's mapping."""
    data = load_yaml(DEFAULT_RUN_CONFIG)
    for name, values in sections.items():
        data[name] = {**data.get(name, {}), **values}
    return run_config_from_mapping(data, DEFAULT_RUN_CONFIG.parent)


def test_sections_read_from_a_run_config() -> None:
    config = _with(
        supervisor={"heartbeat_timeout_s": 5.0, "fault_reaction": "return_to_neutral"},
        guard={"stopping_time_s": 0.2},
        tracking={"tracking_n_consecutive": 7},
        lockstep={"run_until_done": True},
        faults={"nan_wrench_at_s": 0.1, "nan_wrench_count": 3},
    )
    assert config.supervisor.heartbeat_timeout_s == 5.0
    assert config.supervisor.fault_reaction == "return_to_neutral"
    assert config.guard.stopping_time_s == 0.2
    assert config.tracking.tracking_n_consecutive == 7
    assert config.lockstep.run_until_done
    assert (config.faults.nan_wrench_at_s, config.faults.nan_wrench_count) == (
        0.1,
        3,
    )


def test_defaults_are_those_of_docs_safety() -> None:
    """docs/safety.md: heartbeat 3 s, stop within 0.15 s, 1 s stale-setpoint hold, 20 ticks of
    following error beyond 0.02 m / 0.1 rad, fault injection off."""
    config = load_run_config()
    assert config.supervisor.heartbeat_timeout_s == 3.0
    assert config.guard.stopping_time_s == 0.15
    assert config.hold.setpoint_timeout_s == 1.0
    assert config.tracking.tracking_n_consecutive == 20
    assert (config.tracking.tracking_error_heave_m, config.tracking.tracking_error_pitch_rad) == (
        0.02,
        0.1,
    )
    assert config.faults.nan_wrench_at_s < 0


@pytest.mark.parametrize(
    ("sections", "expected"),
    [
        ({"supervisor": {"heartbeat_timeout_s": 0.0}}, "supervisor.heartbeat_timeout_s = 0.0"),
        ({"supervisor": {"stop_reaction": "coast"}}, "one of 'brake', 'return_to_neutral'"),
        ({"supervisor": {"heartbeat_s": 1.0}}, "unknown key 'heartbeat_s'"),
        ({"tracking": {"tracking_n_consecutive": 0}}, "tracking_n_consecutive = 0"),
        ({"overrun": {"overrun_max_late_fraction": 1.5}}, "<= 1"),
        ({"lockstep": {"resend_period_s": 20.0}}, "expected <= step_timeout_s"),
        ({"faults": {"nan_wrench_count": -1}}, "nan_wrench_count = -1"),
    ],
)
def test_bad_values_are_refused_naming_the_field(sections: dict, expected: str) -> None:
    with pytest.raises(ConfigError) as caught:
        _with(**sections)
    assert expected in str(caught.value), str(caught.value)


def test_wrench_timeout_default_follows_the_clock() -> None:
    """0 means the clock's default: 10 loop periods in lockstep, 0.5 s in realtime."""
    default = SupervisorConfig()
    assert default.wrench_timeout(True, 0.002) == pytest.approx(0.02)
    assert default.wrench_timeout(False, 0.002) == 0.5
    assert SupervisorConfig(wrench_timeout_s=30.0).wrench_timeout(True, 0.001) == 30.0


def test_the_offline_loop_follows_the_config_sections() -> None:
    """simulate's loop takes its rules from the run config, as the nodes do (the builder)."""
    from sim_core.hybrid.builder import LoopBuilder

    config = _with(
        supervisor={"fault_reaction": "return_to_neutral"},
        guard={"target_timeout_s": 0.3},
        hold={"setpoint_timeout_s": 0.4},
        tracking={"tracking_n_consecutive": 9},
    )
    policy = LoopBuilder(config).policy
    assert policy.supervisor.fault_reaction == "return_to_neutral"
    assert policy.guard.target_timeout_s == 0.3
    assert policy.hold.setpoint_timeout_s == 0.4
    assert policy.tracking.tracking_n_consecutive == 9
    # the hold's default, as the platform node takes it too: 20 periods at 1 kHz
    assert load_run_config().hold.late_setpoint_extrapolation_s == 0.02


def test_a_stopping_time_the_envelope_cannot_keep_is_refused_by_the_file() -> None:
    """The default envelope needs 0.1 s for its worst-case jerk-limited stop (test_faults), so
    0.05 s is refused on load, as the setpoint publisher refuses it (the same check)."""
    with pytest.raises(ConfigError) as caught:
        _with(guard={"stopping_time_s": 0.05})
    assert "guard.stopping_time_s = 0.05 s" in str(caught.value)
    assert "needs up to 0.1000 s" in str(caught.value)
    assert _with(guard={"stopping_time_s": 0.1}).guard.stopping_time_s == 0.1
