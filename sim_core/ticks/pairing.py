"""The model's two inputs of one tick: each balance wrench with the measured state of its stamp.

Topics are not ordered against each other, so a wrench stamped ``t_k`` may arrive before the
measured platform state stamped ``t_k``: it waits for it (the acceleration at the time the balance
sampled, not a later or earlier one). In realtime, where a state may be lost, a waiting wrench is
answered when a later state arrives, with the newest state before its stamp (counted in
:attr:`InputPairing.older_states`). At most ``keep`` states and ``keep`` waiting wrenches are held;
the oldest go first.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from sim_core.loop.tick import FloatArray

KEEP = 64
"""States kept, and wrenches kept waiting, by default."""


class InputPairing:
    """Wrenches paired with the measured state of their stamp (module docstring)."""

    def __init__(self, keep: int = KEEP) -> None:
        self.keep = keep
        self.older_states = 0  # wrenches answered with an older state (theirs lost)
        self._states: OrderedDict[int, FloatArray] = OrderedDict()
        self._waiting: OrderedDict[int, FloatArray] = OrderedDict()

    def state(self, stamp_ns: int, state: FloatArray) -> list[tuple[int, FloatArray, FloatArray]]:
        """Keep a copy of the measured ``state`` of ``stamp_ns``; the waiting wrenches it
        answers, oldest first, as ``(stamp, wrench, state)``: their own state, or (lost) the
        newest held before their stamp."""
        kept = np.array(state, dtype=np.float64)
        self._states[stamp_ns] = kept
        while len(self._states) > self.keep:
            self._states.popitem(last=False)
        answered = []
        while self._waiting and next(iter(self._waiting)) <= stamp_ns:
            waiting_ns, wrench = self._waiting.popitem(last=False)
            if waiting_ns != stamp_ns:
                self.older_states += 1
                older = [s for s in self._states if s <= waiting_ns]
                answered.append((waiting_ns, wrench, self._states[older[-1]] if older else kept))
            else:
                answered.append((waiting_ns, wrench, kept))
        return answered

    def wrench(self, stamp_ns: int, wrench: FloatArray) -> FloatArray | None:
        """The measured state of ``stamp_ns``, or None: a copy of ``wrench`` waits for it."""
        state = self._states.get(stamp_ns)
        if state is None:
            self._waiting[stamp_ns] = np.array(wrench, dtype=np.float64)
            while len(self._waiting) > self.keep:
                self._waiting.popitem(last=False)
        return state
