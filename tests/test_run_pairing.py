"""sim_core.ticks.pairing: each wrench meets the measured state of its own stamp."""

from __future__ import annotations

import numpy as np

from sim_core.ticks.pairing import InputPairing


def _state(value: float) -> np.ndarray:
    return np.full((3, 2), value)


def test_a_wrench_after_its_state_is_answered_at_once_with_that_state() -> None:
    pairing = InputPairing()
    source = _state(1.0)
    assert pairing.state(10, source) == []
    source[:] = 9.0  # the pairing keeps its own copy
    found = pairing.wrench(10, np.ones(6))
    assert found is not None and np.array_equal(found, _state(1.0))
    assert pairing.wrench(20, np.ones(6)) is None  # no state of 20 yet: it waits


def test_a_waiting_wrench_is_answered_by_its_state_or_the_newest_older_one() -> None:
    pairing = InputPairing()
    pairing.state(10, _state(1.0))
    wrench = np.full(6, 2.0)
    assert pairing.wrench(20, wrench) is None
    wrench[:] = 0.0  # the waiting wrench is a copy
    assert pairing.wrench(30, np.full(6, 3.0)) is None
    answered = pairing.state(30, _state(3.0))  # the state of 20 was lost
    assert [stamp for stamp, _, _ in answered] == [20, 30]
    (_, w20, s20), (_, w30, s30) = answered
    assert np.array_equal(w20, np.full(6, 2.0)) and np.array_equal(s20, _state(1.0))
    assert np.array_equal(w30, np.full(6, 3.0)) and np.array_equal(s30, _state(3.0))
    assert pairing.older_states == 1


def test_only_keep_states_and_waiting_wrenches_are_held() -> None:
    pairing = InputPairing(keep=2)
    for stamp in (1, 2, 3):
        pairing.state(stamp, _state(stamp))
    assert pairing.wrench(1, np.zeros(6)) is None  # state 1 was dropped: the wrench waits
    for stamp in (4, 5):
        assert pairing.wrench(stamp, np.zeros(6)) is None
    answered = pairing.state(6, _state(6.0))  # wrench 1 was dropped, 4 and 5 are answered
    assert [stamp for stamp, _, _ in answered] == [4, 5]
    assert all(np.array_equal(state, _state(3.0)) for _, _, state in answered)  # newest <= 5
