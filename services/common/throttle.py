"""One log line per period for each kind of fault: a flood of bad messages or frames must not flood the log.

The callers count every fault themselves (their status and metrics say how many); the throttle only
says when a line is due.
"""
from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable, Hashable


class LogThrottle:
    """``due(key)`` is True at most once per ``every_s`` for each key (the first time at once).

    At most ``max_keys`` keys are remembered (the least recently logged are forgotten): keys built from
    what a message says (a camera id, an error's text) cannot grow it without bound."""

    def __init__(self, every_s: float, max_keys: int = 64, clock: Callable[[], float] = time.monotonic):
        if every_s < 0 or max_keys < 1:
            raise ValueError(f"LogThrottle: every_s must be >= 0 and max_keys >= 1, got {every_s} and {max_keys}")
        self.every_s, self.max_keys, self._clock = float(every_s), int(max_keys), clock
        self._last: OrderedDict[Hashable, float] = OrderedDict()

    def due(self, key: Hashable = "") -> bool:
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < self.every_s:
            return False
        self._last[key] = now
        self._last.move_to_end(key)
        while len(self._last) > self.max_keys:
            self._last.popitem(last=False)
        return True
