"""sim_core.ticks.tick_order: a lockstep target is stepped with its own tick's verdict, in order."""

from __future__ import annotations

import numpy as np

from sim_core.ticks.tick_order import TickOrder


def _motion(value: float) -> np.ndarray:
    return np.full((3, 2), value)


def test_targets_wait_for_their_verdict_and_go_in_stamp_order() -> None:
    order = TickOrder()
    target = _motion(2.0)
    order.target(2, target, "")
    target[:] = 0.0  # the order keeps a copy
    order.target(1, _motion(1.0), "bad")
    order.verdict(2, "track")
    assert list(order.ready()) == []  # tick 1 has no verdict yet: tick 2 waits behind it
    assert order.waiting(1) and order.waiting(2)
    order.verdict(1, "brake")
    ready = list(order.ready())
    assert [(stamp, problem, command) for stamp, _, problem, command in ready] == [
        (1, "bad", "brake"),
        (2, "", "track"),
    ]
    assert np.array_equal(ready[1][1], _motion(2.0))
    assert not order.waiting(2)


def test_a_stepped_tick_drops_the_verdicts_up_to_it() -> None:
    order = TickOrder()
    order.verdict(1, "track")  # its target never came
    order.verdict(3, "brake")
    order.target(3, _motion(0.0), "")
    assert [command for *_, command in order.ready()] == ["brake"]
    order.target(1, _motion(0.0), "")  # late: its verdict went with tick 3
    assert list(order.ready()) == []
