import threading
import time

import pytest
import yaml

from helpers.procs import free_port
from services.common import keys
from services.alarm.service import AlarmService
from services.common.bus import Bus
from services.common.config import load_site
from services.common.schema import AlarmEvent, Tracks

from .streams import Person, example_dict, stream


@pytest.fixture
def write_site(tmp_path, router):
    """Write a test site (the example, on the test router, data in tmp_path, a free alarm port); returns its path."""
    def write(**fall):
        data = example_dict()
        data["bus"] = router.bus_section()
        data["storage"] = {"data_dir": str(tmp_path / "data")}
        data["services"]["alarm"] = {"host": "127.0.0.1", "port": free_port()}
        data["rules"]["fall"].update(fall)
        path = tmp_path / "site.yaml"
        path.write_text(yaml.safe_dump(data))
        return path
    return write


@pytest.fixture
def peer(router):
    """The test's sessions on the router: each key said as the service that owns it (helpers.key_owners)."""
    return router.owners()


class Events:
    """Every alarm event on the bus, as it arrives."""

    def __init__(self, bus: Bus, site: str):
        self.items: list[AlarmEvent] = []
        bus.subscribe(keys.all_alarms(site), lambda k, m: self.items.append(m), AlarmEvent)

    def of(self, state: str | None = None, alarm_id: str | None = None) -> list[AlarmEvent]:
        return [e for e in self.items if (state is None or e.state == state) and (alarm_id is None or e.alarm_id == alarm_id)]


@pytest.fixture
def events(peer):
    return Events(peer, "grandma-flat")


def tracks_message(room: str, i: int, frame, t0: float) -> Tracks:
    return Tracks(room=room, iteration=i, tracks=[t.to_dict() for t in frame.tracks], lost=[t.to_dict() for t in frame.lost],
                  t_ns=int((t0 + frame.t) * 1e9), seq=i, src="tracker/test")


class Feeder:
    """Publishes a synthetic stream on the bus in real time, from a thread (as a tracker would)."""

    def __init__(self, bus: Bus, people: list[Person], until: float, room: str = "living", site: str = "grandma-flat"):
        self.bus, self.room, self.key = bus, room, keys.tracks(site, room)
        self.frames = stream(people, until)
        self.stop = threading.Event()
        self.t0 = time.time()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        for i, f in enumerate(self.frames):
            delay = self.t0 + f.t - time.time()
            if self.stop.wait(max(0.0, delay)):
                return
            self.bus.publish(self.key, tracks_message(self.room, i, f, self.t0))

    def close(self):
        self.stop.set()
        self.thread.join(5)


@pytest.fixture
def feed(peer):
    feeders = []

    def start(people, until, room="living"):
        f = Feeder(peer, people, until, room)
        feeders.append(f)
        return f
    yield start
    for f in feeders:
        f.close()


class FakeClock:
    """A clock a test moves by hand."""

    def __init__(self, t: float):
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def bare_alarm(tmp_path):
    """An AlarmService of the example site on a hand-moved clock, not started (no bus, no HTTP): what its
    bus handlers do, called directly; its changes land in ``svc.emitted`` instead of the store and the bus."""
    def make(**fall):
        data = example_dict()
        data["storage"] = {"data_dir": str(tmp_path / "data")}
        data["rules"]["fall"].update(fall)
        (tmp_path / "site.yaml").write_text(yaml.safe_dump(data))
        clock = FakeClock(1_800_000_000.0)
        svc = AlarmService(load_site(tmp_path / "site.yaml"), data_dir=tmp_path / "data", clock=clock)
        svc.emitted = []
        svc._emit = svc.emitted.extend
        return svc, clock
    return make
