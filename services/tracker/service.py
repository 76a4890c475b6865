"""Tracker service: one per room. Latest masks of every camera -> one iteration -> tracks.

It steps at the room's camera rate with the newest mask of each camera; a camera whose last
mask is older than ``stale_s`` (offline, stalled) does not vote.  Tracks go out on
``eldercare/<site>/<room>/tracks`` and the races' colour models on ``.../colour`` (capture
turns them into per-race colour masks).
"""
from __future__ import annotations

import dataclasses
import logging
import secrets
import threading
import time
from typing import Any

from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from ..common import keys
from ..common.clock import SteadyClock
from ..common.config import Site
from ..common.messages import DecodeError, Message
from ..common.schema import CameraState, ColourModels, MaskFrame, Masks, Tracks
from ..common.service import Service
from ..common.throttle import LogThrottle
from .core import TrackerCore

log = logging.getLogger(__name__)


TRACK_ID_SPAN = 2**31 - 2**24  # ids stay under the colour models' limit of 2**31, with 2**24 births after the first
WARN_EVERY_S = 10.0  # a flood of bad messages logs one line per this long for each kind of fault (all are counted)


def first_track_id() -> int:
    """A random first track id for this start: a new track has an id an earlier start gave with a chance of
    (that start's births) / 2**31, about one in 850,000 after a week of 15 births an hour."""
    return 1 + secrets.randbelow(TRACK_ID_SPAN)


class TrackerService(Service):
    name = "tracker"
    stale_s = 1.0
    max_pending_ghosts = 64  # ghost boxes kept per camera between two steps (the newest)

    def __init__(self, site: Site, room_id: str, host: str | None = None, port: int | None = None, **kw):
        room = site.room(room_id)
        ep = site.services.tracker
        super().__init__(site, room_id, host or ep.host, port or ep.port + site.instance_index(room_id), **kw)
        self.room = room
        # track ids differ from one start to the next: the alarm follows a fallen person's place by the ids of its
        # tracks, and after a restart the first new track (the carer walking in) would have been the fallen person's
        self.core = TrackerCore(room, {c.id: site.camera_model(room_id, c.id) for c in room.cameras}, room.tracker,
                                first_id=first_track_id())
        self.clock = SteadyClock()  # the core's time never steps (a step back gave every track a negative age)
        self.rate = max(c.fps for c in room.cameras)
        self._latest: dict[str, tuple[float, MaskFrame]] = {}  # camera -> (arrival monotonic, frame)
        # camera -> the ghost boxes of the masks that arrived since the last step: a frame replaced
        # before a step would take its ghosts with it, and the race on them would live on; the same for
        # the races capture named with the room's colours on a ghost (they would keep them)
        self._ghosts: dict[str, list[tuple[int, int, int, int]]] = {}
        self._room_colours: dict[str, set[int]] = {}
        self._camera_state: dict[str, str] = {}
        self._new = threading.Event()
        self._lock = threading.Lock()
        self.steps = 0
        self.step_ms = 0.0
        self.tracks_now = 0
        self.lost_total = 0
        self.born_total = 0
        self.bad_masks = 0
        self.bad_states = 0  # camera states not believed (unknown camera, or not on its own key)
        self._warned = LogThrottle(WARN_EVERY_S)  # a flood of bad messages logs one line per WARN_EVERY_S for each kind

    # ------------------------------------------------------------------ bus
    def on_bus_open(self) -> None:
        site, room = self.site.site, self.room.id
        self.bus.subscribe(keys.all_masks(site, room), self._on_masks, Masks, maxsize=64, latest_only=True)
        self.bus.subscribe(keys.all_camera_states(site, room), self._on_state, CameraState)

    def _on_masks(self, key: str, msg: Message) -> None:
        assert isinstance(msg, Masks)
        if msg.camera not in self.core.rig.ids or msg.room != self.room.id:
            self.bad_masks += 1
            self._warn("unknown camera", "tracker %s: masks from unknown camera %r of room %r on %s", self.room.id, msg.camera, msg.room, key)
            return
        if key != keys.masks(self.site.site, self.room.id, msg.camera):  # each capture may put on its own camera's key only (ACL)
            self.bad_masks += 1
            self._warn("key", "tracker %s: masks on %s say they are camera %s's: not believed", self.room.id, key, msg.camera)
            return
        c = self.core.rig.ids.index(msg.camera)
        w, h = self.core.rig.size[c]
        if (msg.width, msg.height) != (w, h):
            self.bad_masks += 1
            self._warn(f"size {msg.camera}", "tracker %s: camera %s sends %dx%d masks, its calibration is %dx%d", self.room.id, msg.camera, msg.width, msg.height, w, h)
            return
        try:
            frame = msg.to_frame()  # inflates the masks, capped at the declared size
        except DecodeError as exc:
            self.bad_masks += 1
            self._warn(f"unpack {msg.camera}", "tracker %s: masks from %s cannot be unpacked: %s", self.room.id, msg.camera, exc)
            return
        with self._lock:
            pending = self._ghosts.setdefault(msg.camera, [])
            pending.extend(frame.ghosts)
            del pending[:-self.max_pending_ghosts]
            room = self._room_colours.setdefault(msg.camera, set())
            room.update(frame.room_colours[: max(0, self.max_pending_ghosts - len(room))])
            self._latest[msg.camera] = (time.monotonic(), frame)
        self._new.set()

    def _warn(self, what: str, fmt: str, *args) -> None:
        """A warning, once per ``WARN_EVERY_S`` for each ``what`` (the messages are counted all the same)."""
        if self._warned.due(what):
            log.warning(fmt, *args)

    def _on_state(self, key: str, msg: Message) -> None:
        assert isinstance(msg, CameraState)
        if msg.camera not in self.core.rig.ids or key != keys.camera_state(self.site.site, self.room.id, msg.camera):
            self.bad_states += 1
            self._warn("state", "tracker %s: a camera state on %s for camera %r: not believed", self.room.id, key, msg.camera)
            return
        self._camera_state[msg.camera] = msg.state

    # -------------------------------------------------------------- worker
    def start_workers(self) -> None:
        self.spawn(self._run, "tracker", heartbeat=True)

    def _current(self) -> dict[str, MaskFrame | None]:
        """The latest masks of each camera (None: stale), each carrying the ghosts healed since the
        last step (and the races that had the room's colours on them), once: a step that reuses a frame gets none."""
        now = time.monotonic()
        with self._lock:
            out: dict[str, MaskFrame | None] = {}
            for cid, (arrived, f) in self._latest.items():
                ghosts, room = self._ghosts.pop(cid, []), sorted(self._room_colours.pop(cid, set()))
                out[cid] = dataclasses.replace(f, ghosts=ghosts, room_colours=room) if now - arrived <= self.stale_s else None
            return out

    def _run(self) -> None:
        period = 1.0 / self.rate
        next_t = time.monotonic()
        while not self.stopping.is_set():
            self.beat()
            self._new.wait(timeout=period)
            self._new.clear()
            now = time.monotonic()
            if now < next_t:
                self.stopping.wait(next_t - now)
            next_t = max(next_t + period, time.monotonic())
            frames = self._current()
            if not any(f is not None for f in frames.values()) and not len(self.core.races):
                continue
            t0 = time.perf_counter()
            out = self.core.step(self.clock(), frames)
            self.step_ms = 0.9 * self.step_ms + 0.1 * (time.perf_counter() - t0) * 1000 if self.steps else (time.perf_counter() - t0) * 1000
            self.steps += 1
            self.tracks_now = len(out.tracks)
            self.lost_total += len(out.lost)
            self.born_total += len(out.born)
            src = f"tracker/{self.room.id}"
            self.bus.publish(keys.tracks(self.site.site, self.room.id),
                             Tracks(room=self.room.id, iteration=out.iteration, tracks=[t.to_dict() for t in out.tracks],
                                    lost=[t.to_dict() for t in out.lost], t_ns=int(out.t * 1e9), seq=self.steps, src=src))
            self.bus.publish(keys.colour_models(self.site.site, self.room.id),
                             ColourModels(room=self.room.id, races=[m.to_dict() for m in out.models], seq=self.steps, src=src), drop=True)

    # ------------------------------------------------------------ health
    def _camera_ages(self) -> dict[str, float | None]:
        now = time.monotonic()
        with self._lock:
            ages = {cid: round(now - a, 2) for cid, (a, _) in self._latest.items()}
        return {cid: ages.get(cid) for cid in self.core.rig.ids}

    def readiness(self) -> list[str]:
        ages = self._camera_ages()
        if not any(a is not None and a <= 5.0 for a in ages.values()):
            return [f"no masks from any camera of room {self.room.id} in the last 5 s"]
        return []

    def details(self) -> dict[str, Any]:
        ages = self._camera_ages()
        return {
            "room": self.room.id,
            "steps": self.steps,
            "step_ms": round(self.step_ms, 3),
            "iterations": self.core.iteration,
            "races": len(self.core.races),
            "tracks": [t.to_dict() for t in self.core.tracks()],
            "cameras": {cid: {"last_mask_age_s": ages[cid], "state": self._camera_state.get(cid, "unknown"),
                              "voting": ages[cid] is not None and ages[cid] <= self.stale_s} for cid in ages},
            "bad_masks": self.bad_masks, "bad_states": self.bad_states,
        }

    def metric_families(self):
        labels, values = ["room"], [self.room.id]
        c = CounterMetricFamily("eldercare_tracker_iterations", "Iterations of the evolutive algorithm", labels=labels)
        c.add_metric(values, self.core.iteration)
        yield c
        g = GaugeMetricFamily("eldercare_tracker_tracks", "People tracked now", labels=labels)
        g.add_metric(values, self.tracks_now)
        yield g
        g = GaugeMetricFamily("eldercare_tracker_step_ms", "Smoothed time of one step (ms)", labels=labels)
        g.add_metric(values, self.step_ms)
        yield g
        c = CounterMetricFamily("eldercare_tracker_tracks_lost", "Tracks that ended", labels=labels)
        c.add_metric(values, self.lost_total)
        yield c
        g = GaugeMetricFamily("eldercare_tracker_camera_mask_age_seconds", "Age of the newest mask per camera", labels=["room", "camera"])
        for cid, age in self._camera_ages().items():
            g.add_metric([self.room.id, cid], -1.0 if age is None else age)
        yield g
