"""Local time windows in the site's timezone."""
from datetime import datetime
from zoneinfo import ZoneInfo

import pytest

from services.alarm.windows import TimeWindow, utc_stamp

MADRID = ZoneInfo("Europe/Madrid")


def at(*args) -> float:
    return datetime(*args, tzinfo=MADRID).timestamp()


@pytest.mark.parametrize("window, hour, minute, inside", [
    (("23:00", "06:00"), 22, 59, False), (("23:00", "06:00"), 23, 0, True), (("23:00", "06:00"), 3, 0, True),
    (("23:00", "06:00"), 6, 0, False), (("08:00", "22:00"), 7, 59, False), (("08:00", "22:00"), 12, 0, True),
    (("08:00", "22:00"), 22, 0, False),
])
def test_window_contains_local_times(window, hour, minute, inside):
    assert TimeWindow.parse(window, MADRID).contains(at(2026, 12, 13, hour, minute)) is inside


def test_seconds_within_counts_only_the_window_across_days():
    day = TimeWindow.parse(("08:00", "22:00"), "Europe/Madrid")
    assert day.seconds_within(at(2026, 12, 13, 21, 0), at(2026, 12, 14, 11, 0)) == 4 * 3600
    night = TimeWindow.parse(("23:00", "06:00"), "Europe/Madrid")
    assert night.seconds_within(at(2026, 12, 13, 12, 0), at(2026, 12, 15, 12, 0)) == 2 * 7 * 3600


def test_seconds_within_follows_daylight_saving_time():
    night = TimeWindow.parse(("00:00", "06:00"), "Europe/Madrid")
    # 2026-03-29: clocks go from 02:00 to 03:00, so that night is one hour short
    assert night.seconds_within(at(2026, 3, 28, 12, 0), at(2026, 3, 29, 12, 0)) == 5 * 3600


def test_utc_stamp_is_compact_and_in_utc():
    assert utc_stamp(at(2026, 12, 13, 11, 15, 2)) == "20261213T101502Z"
