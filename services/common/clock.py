"""Time for rules that wait: a wall clock that never steps, and message times put on it.

An edge box's wall clock steps: NTP corrects it at boot (a board with no RTC starts days off) or
after drift, and two boxes of one flat disagree. A dwell measured across such a step is wrong
(a step back froze a fall's samples for as long as the step; a step forward raised inactivity and
offline alerts at once). ``SteadyClock`` is the wall time at start plus the monotonic time since,
so it never steps; ``Stamps`` puts a sender's message times on it, keeping their spacing (the
samples of one descent) but not a step or a skew of the sender's clock.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable


class SteadyClock:
    """Seconds since the epoch as the wall clock read at start, moved on by ``time.monotonic``.

    ``offset()`` is how far the wall clock now is from it (positive: the wall is ahead), which a
    service reports: the times it stamps stay off the wall by that much until it restarts."""

    def __init__(self, wall: Callable[[], float] = time.time, mono: Callable[[], float] = time.monotonic):
        self._wall, self._mono = wall, mono
        self._base_wall, self._base_mono = wall(), mono()

    def __call__(self) -> float:
        return self._base_wall + (self._mono() - self._base_mono)

    def offset(self) -> float:
        return self._wall() - self()


@dataclass
class Stamps:
    """A sender's message times on the receiver's clock.

    A message sent at ``sent`` (the sender's clock) and received at ``now`` (the receiver's) is at
    ``sent + offset``, where offset is the sender's clock against the receiver's as measured by its
    least delayed message: a message's own offset replaces it when it is smaller (less delay on the
    way) or larger by more than ``jump_s`` (the sender's clock stepped back, or a message's time is
    nonsense); a message delayed by less than that keeps its place in time. Never later than
    ``now``, and never earlier than the last time given for the same sender."""

    jump_s: float = 2.0
    _offset: dict[str, float] = field(default_factory=dict)
    _last: dict[str, float] = field(default_factory=dict)
    steps: int = 0  # re-measured offsets after the first (clock steps, skews, bad times)

    def at(self, sender: str, sent: float, now: float) -> float:
        off = now - sent
        known = self._offset.get(sender)
        if known is None or off < known or off - known > self.jump_s:
            self.steps += known is not None and abs(off - known) > self.jump_s
            self._offset[sender] = known = off
        t = min(max(sent + known, self._last.get(sender, -float("inf"))), now)
        self._last[sender] = t
        return t
