"""Local time windows ("23:00"-"06:00") applied to epoch times in the site's timezone.

The alarm core never reads the clock: ``t`` is passed in as seconds since the Unix epoch. In
``eldercare replay`` t is scenario seconds, i.e. a few minutes after 1970-01-01 00:00 UTC;
windows are then evaluated at that (early-morning) local time, which is harmless: replays have
no camera states and no inactivity long enough to matter.
"""
from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, time, timedelta, timezone
from zoneinfo import ZoneInfo


def _parse(hhmm: str) -> time:
    h, m = hhmm.split(":")
    return time(int(h), int(m))


@dataclass(frozen=True)
class TimeWindow:
    """A daily window of local time, [start, end); it wraps past midnight when end <= start."""

    start: time
    end: time
    tz: ZoneInfo

    @classmethod
    def parse(cls, window: tuple[str, str], tz: str | ZoneInfo) -> "TimeWindow":
        return cls(_parse(window[0]), _parse(window[1]), tz if isinstance(tz, ZoneInfo) else ZoneInfo(tz))

    @property
    def wraps(self) -> bool:
        return self.end <= self.start

    def contains(self, t: float) -> bool:
        now = datetime.fromtimestamp(t, self.tz).time()
        if self.wraps:
            return now >= self.start or now < self.end
        return self.start <= now < self.end

    def seconds_within(self, t0: float, t1: float) -> float:
        """How many seconds of [t0, t1] fall inside the window (DST-aware, one loop step per day)."""
        if t1 <= t0:
            return 0.0
        total = 0.0
        day = datetime.fromtimestamp(t0, self.tz).date() - timedelta(days=1)  # a wrapping window may start the day before
        last = datetime.fromtimestamp(t1, self.tz).date()
        while day <= last:
            lo = datetime.combine(day, self.start, self.tz).timestamp()
            end_day = day + timedelta(days=1) if self.wraps else day
            hi = datetime.combine(end_day, self.end, self.tz).timestamp()
            total += max(0.0, min(hi, t1) - max(lo, t0))
            day += timedelta(days=1)
        return total


def utc_stamp(t: float) -> str:
    """Compact UTC time for alarm ids: 20261213T101502Z."""
    return datetime.fromtimestamp(t, timezone.utc).strftime("%Y%m%dT%H%M%SZ")
