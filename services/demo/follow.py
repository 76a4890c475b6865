"""The supervisor's own bus session: alarm events and camera states, as they arrive.

Each alarm event becomes one console line (``FALL ALARM confirmed in room living at 10:15:02
...``) and one line of ``alarms.jsonl`` in the run directory (wall time, scenario time, the
event), which is what the demo's tests read besides the console.
"""
from __future__ import annotations

import dataclasses
import json
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from services.common import keys
from services.common.buspolicy import OPERATOR
from services.common.bus import Bus
from services.common.config.site import BusConfig
from services.common.schema import AlarmEvent, CameraState

KIND_NAMES = {"fall": "FALL ALARM", "zone": "ZONE ALERT", "inactivity": "INACTIVITY ALERT", "camera_offline": "CAMERA OFFLINE"}


@dataclass
class Seen:
    wall: float
    scenario_t: float | None
    event: AlarmEvent


def alarm_line(ev: AlarmEvent, scenario_t: float | None, room_names: dict[str, str], again: bool = False) -> str:
    """``>> FALL ALARM confirmed in room living (Living room) at 10:15:02 [scenario t=27.4 s]: on the floor for 20 s (fall-...)``.

    ``again``: the same state of the same alarm was seen before (the alarm service republishes
    its open alarms when it restarts)."""
    what = KIND_NAMES.get(ev.kind, ev.kind.upper())
    where = f"room {ev.room}" + (f" ({room_names[ev.room]})" if room_names.get(ev.room) not in (None, ev.room) else "")
    if ev.camera:
        where += f", camera {ev.camera}"
    at = time.strftime("%H:%M:%S", time.localtime(ev.t_ns / 1e9)) if ev.t_ns else time.strftime("%H:%M:%S")
    clock = f" [scenario t={scenario_t:.1f} s]" if scenario_t is not None else ""
    pos = f" at x={ev.x:.2f} y={ev.y:.2f} m" if ev.x is not None and ev.y is not None else ""
    mark = ">>" if ev.state == "confirmed" and not again else "  "
    tail = " - republished (the alarm service restarted)" if again else ""
    return f"{mark} {what} {ev.state} in {where} at {at}{clock}{pos}: {ev.reason} ({ev.alarm_id}){tail}"


class Follower:
    """Subscribes to every alarm and camera state of the site; calls ``say`` with a line for each."""

    def __init__(self, site_id: str, router_endpoint: str, journal: Path, say: Callable[[str], None],
                 scenario_clock: Callable[[], float | None], room_names: dict[str, str], password_file: Path | None = None):
        self.site_id = site_id
        # the bus user ``operator`` (services.common.buspolicy): reads alarms, camera states and status, puts nothing
        self.bus = Bus(BusConfig(mode="client", connect=[router_endpoint], user=OPERATOR if password_file else None,
                                 password_file=str(password_file) if password_file else None), "demo/follow")
        self.journal = journal
        self.say = say
        self.scenario_clock = scenario_clock
        self.room_names = room_names
        self.seen: list[Seen] = []
        self.cameras: dict[str, str] = {}  # "room/camera" -> state
        self._lock = threading.Lock()

    def start(self) -> None:
        self.bus.subscribe(keys.all_alarms(self.site_id), self._on_alarm, AlarmEvent)
        self.bus.subscribe(keys.all_camera_states(self.site_id), self._on_camera, CameraState)
        self.bus.open_in_background()

    def close(self) -> None:
        self.bus.close()

    def _on_alarm(self, key: str, ev: AlarmEvent) -> None:
        seen = Seen(time.time(), self.scenario_clock(), ev)
        with self._lock:
            again = any(s.event.alarm_id == ev.alarm_id and s.event.state == ev.state for s in self.seen)
            self.seen.append(seen)
            with open(self.journal, "a") as f:
                f.write(json.dumps({"wall": round(seen.wall, 3), "scenario_t": None if seen.scenario_t is None else round(seen.scenario_t, 3),
                                    "key": key, **dataclasses.asdict(ev)}) + "\n")
        self.say(alarm_line(ev, seen.scenario_t, self.room_names, again))

    def _on_camera(self, key: str, st: CameraState) -> None:
        name = f"{st.room}/{st.camera}"
        before = self.cameras.get(name)
        self.cameras[name] = st.state
        if before is not None and before != st.state:
            self.say(f"   camera {st.camera} of room {st.room}: {before} -> {st.state}" + (f" ({st.reason})" if st.reason else ""))

    def confirmed(self, kind: str = "fall") -> list[Seen]:
        """The first confirmation of each alarm of ``kind``."""
        with self._lock:
            first: dict[str, Seen] = {}
            for s in self.seen:
                if s.event.kind == kind and s.event.state == "confirmed":
                    first.setdefault(s.event.alarm_id, s)
            return list(first.values())
