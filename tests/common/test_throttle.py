"""LogThrottle: one log line per period for each kind of fault."""
import pytest

from services.common.throttle import LogThrottle


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


def test_each_key_is_due_once_per_period_and_at_once_the_first_time():
    clock = Clock()
    th = LogThrottle(10.0, clock=clock)
    assert th.due("a") and not th.due("a")  # a flood: the first line only
    assert th.due("b")  # another fault has its own period
    clock.t += 9.9
    assert not th.due("a")
    clock.t += 0.1
    assert th.due("a") and not th.due("a")


def test_keys_from_messages_cannot_grow_it_without_bound():
    clock = Clock()
    th = LogThrottle(10.0, max_keys=3, clock=clock)
    for k in range(100):
        assert th.due(f"camera {k}")
    assert not th.due("camera 99")  # the most recent are remembered
    assert th.due("camera 0")  # the oldest were forgotten: due again


def test_a_bad_period_is_refused_with_what_is_wrong():
    with pytest.raises(ValueError, match="every_s must be >= 0"):
        LogThrottle(-1.0)
