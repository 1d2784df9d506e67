"""The lockstep clock's step rule (sim_core.ticks.step_gate): a step completes when every stage
has answered it, whatever order the answers come in (issue: feedforward faulted at random when
the clock advanced on the setpoint alone and the load source answered late)."""

from __future__ import annotations

import itertools

import pytest

from sim_core.errors import ConfigError
from sim_core.ticks.step_gate import StepGate

STAGES = ("measured", "wrench", "target", "setpoint")
PERIOD_NS = 1_000_000


def test_feedforward_order_waits_for_the_late_wrench() -> None:
    gate = StepGate(STAGES)
    gate.begin(0)
    # feedforward: the profile player answers the measured state, the setpoint follows; the
    # load source, which nothing downstream waits for, is late
    assert not gate.record("measured", 0)
    assert not gate.record("target", 0)
    assert not gate.record("setpoint", 0), "the step completed without the balance wrench"
    assert gate.missing() == ["wrench"]
    assert gate.record("wrench", 0)
    assert gate.complete and gate.missing() == []


@pytest.mark.parametrize("order", list(itertools.permutations(STAGES)))
def test_any_order_completes_exactly_once_on_the_last_answer(order: tuple[str, ...]) -> None:
    gate = StepGate(STAGES)
    for k in range(3):
        stamp = k * PERIOD_NS
        gate.begin(stamp)
        results = [gate.record(stage, stamp) for stage in order]
        assert results == [False, False, False, True], (order, results)
        assert not gate.record(order[0], stamp), "a repeated answer completed the step again"


def test_answers_of_another_step_do_not_count() -> None:
    gate = StepGate(STAGES)
    gate.begin(2 * PERIOD_NS)
    for stage in STAGES:  # re-sends of the previous step
        assert not gate.record(stage, PERIOD_NS)
    assert gate.missing() == list(STAGES)
    assert gate.last_stamp_ns == dict.fromkeys(STAGES, PERIOD_NS)


def test_an_answer_before_the_step_began_counts() -> None:
    gate = StepGate(STAGES)
    gate.record("wrench", 0)
    gate.begin(0)
    assert gate.missing() == ["measured", "target", "setpoint"]


def test_bad_stage_lists_and_unknown_stages_are_refused() -> None:
    with pytest.raises(ConfigError, match="at least one"):
        StepGate(())
    with pytest.raises(ConfigError, match="distinct"):
        StepGate(("a", "a"))
    with pytest.raises(ConfigError, match="unknown stage 'b'"):
        StepGate(("a",)).record("b", 0)
