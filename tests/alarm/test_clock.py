"""The rules' clock never steps, and the trackers' times are put on it (services/common/clock.py).

A step of a box's wall clock (NTP at boot or after drift) or a tracker on another box whose clock
is off froze the samples of a fall for as long as the step (a step back of 300 s: confirmed 355 s
after the fall with a 60 s dwell), or made every watch time out at each tick."""
from __future__ import annotations

import numpy as np
import pytest

from services.common import keys
from services.common.clock import Stamps, SteadyClock

from .conftest import FakeClock, tracks_message
from .streams import Person, fall, stream


def test_the_steady_clock_follows_the_monotonic_time_not_the_wall_steps():
    wall, mono = FakeClock(1_800_000_000.0), FakeClock(50.0)
    clock = SteadyClock(wall, mono)
    mono.t += 10.0
    wall.t += 10.0 - 300.0  # NTP stepped the wall back by 300 s
    assert clock() == pytest.approx(1_800_000_010.0)
    assert clock.offset() == pytest.approx(-300.0)


def test_stamps_keep_a_senders_spacing_but_not_its_steps_or_skew_and_never_run_ahead():
    s = Stamps(jump_s=2.0)
    now = 1000.0
    # a sender 8 s behind the receiver (another box), 20 ms on the way: its spacing is kept, on the receiver's clock
    ts = [s.at("a", now + k / 15 - 8.0, now + k / 15 + 0.02) for k in range(30)]
    assert np.allclose(np.diff(ts), 1 / 15) and ts[0] == pytest.approx(now + 0.02)
    # its clock steps back 300 s: the times go on, one frame apart
    after = s.at("a", now + 30 / 15 - 308.0, now + 30 / 15 + 0.02)
    assert after == pytest.approx(ts[-1] + 1 / 15, abs=0.01) and s.steps == 1
    # a time in the far future (a bad clock at boot): no later than now, and the next normal one is not before it
    odd = s.at("a", 7e9, now + 2.2)
    assert odd == pytest.approx(now + 2.2)
    assert s.at("a", now + 2.3 - 8.0, now + 2.3 + 0.02) >= odd
    # a burst of delayed messages (a network hiccup) keeps the spacing they were sent with
    base = now + 10.0
    burst = [s.at("a", base + k / 15 - 8.0, base + 1.0 + k * 0.001) for k in range(10)]
    assert np.allclose(np.diff(burst), 1 / 15) and burst[-1] <= base + 1.0 + 0.009 + 1e-9
    assert s.at("b", 5.0, now) == pytest.approx(now)  # every sender has its own offset
    # a first message delayed 1.5 s: the next, less delayed, sets the offset, and one delayed 0.5 s after
    # it keeps its place in time (not its arrival)
    s = Stamps(jump_s=2.0)
    assert s.at("c", 100.0, now + 1.5) == pytest.approx(now + 1.5)
    assert s.at("c", 101.6, now + 1.61) == pytest.approx(now + 1.61)
    assert s.at("c", 101.7, now + 1.71 + 0.5) == pytest.approx(now + 1.71) and s.steps == 0


@pytest.mark.parametrize("step_s", [-300.0, +2 * 86400.0, -8.0])
def test_a_fall_is_confirmed_at_the_dwell_whatever_the_trackers_clock_does(bare_alarm, step_s):
    """The tracker's clock steps (or is off) 5 s before a fall; the alarm's own clock runs on."""
    svc, now = bare_alarm(dwell_s=20.0)
    key = keys.tracks(svc.site.site, "living")
    frames = stream([Person(3, (2.5, 1.5), fall(at=10.0))], until=45.0)
    t0 = now.t
    for i, fr in enumerate(frames):
        now.t = t0 + fr.t
        sent = t0 + fr.t + (step_s if fr.t >= 5.0 else 0.0)
        svc._on_tracks(key, tracks_message("living", i, fr, sent - fr.t))
        svc.emitted += svc.engine.tick(now.t) if i % 7 == 0 else []
    falls = [c for c in svc.emitted if c.kind == "fall"]
    assert [c.state for c in falls][:2] == ["suspected", "confirmed"], [(c.state, c.reason) for c in falls]
    suspected, confirmed = falls[0], falls[1]
    assert confirmed.t - suspected.started == pytest.approx(20.0, abs=1.0)
    assert suspected.started - t0 == pytest.approx(10.8, abs=1.5)
    assert svc.engine.dropped_samples == 0


def test_a_room_whose_tracks_the_rules_fail_on_is_not_watched(bare_alarm):
    """The room counts as watched once the rules took a tracks message in, not on its arrival: a
    message they raise on (the bus counts the handler error) leaves the room to go unwatched."""
    svc, now = bare_alarm()
    key = keys.tracks(svc.site.site, "living")
    frames = stream([Person(3, (2.5, 1.5), [(0.0, 1.1)])], until=1.0)
    svc._on_tracks(key, tracks_message("living", 0, frames[0], now.t))
    seen = svc.watch.rooms["living"].last_tracks
    assert seen == now.t

    def broken(*a, **k):
        raise RuntimeError("a bug in the rules")
    svc.engine.observe = broken
    now.t += 1.0
    with pytest.raises(RuntimeError):
        svc._on_tracks(key, tracks_message("living", 1, frames[1], now.t))
    assert svc.watch.rooms["living"].last_tracks == seen
