"""The capture service: one per camera.  Shell around :class:`~services.capture.core.CaptureCore`.

Threads: the feed's reader (:mod:`.watchdog`), a processor (frame -> core -> Masks -> bus) and a
monitor (stall checks, camera state every ``state_period_s``).  Bus:

- publishes ``Masks`` on ``eldercare/<site>/<room>/cam/<camera>/masks`` with DROP congestion
  control (a stale mask is worthless); when nobody subscribes, or the camera cannot learn the room's
  background (``learn_max_s``: offline), only the background model runs, on the steady clock;
- publishes ``CameraState`` on ``.../cam/<camera>/state`` on every change and every 2 s;
- applies the latest ``ColourModels`` of ``eldercare/<site>/<room>/colour`` (models older than
  ``MODELS_TTL_S`` are dropped: a dead tracker's races are not masked forever).

``GET /masks.png`` is the debug view: the last published masks (motion white, each race's colour
mask in its colour).  Frames are never kept, served, written or logged.
"""
from __future__ import annotations

import logging
import threading
import time
from typing import Any, Iterable

import cv2
import numpy as np
from fastapi import FastAPI, Response
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from services.common import keys
from services.common.colour import display_colour
from services.common.config.site import BusConfig, Site
from services.common.messages import encode
from services.common.schema import CAMERA_STATES, CameraState, ColourModel, ColourModels, MaskFrame, Masks
from services.common.service import Service
from services.common.throttle import LogThrottle

from .core import CaptureCore, FrameError
from .sources import open_source, redact
from .watchdog import CameraFeed

log = logging.getLogger(__name__)

MODELS_TTL_S = 30.0


class CaptureService(Service):
    name = "capture"
    state_period_s = 2.0

    def __init__(self, site: Site, room: str, camera: str, host: str | None = None, port: int | None = None,
                 bus_cfg: BusConfig | None = None):
        self.cfg = site.camera(room, camera)  # KeyError naming the room/camera when unknown
        self.room, self.camera = room, camera
        self.params = self.cfg.capture
        self.core = CaptureCore(self.params, camera, tuple(self.cfg.resolution), self.cfg.fps, self.cfg.colour)
        self.masks_key = keys.masks(site.site, room, camera)
        self.state_key = keys.camera_state(site.site, room, camera)
        self.colour_key = keys.colour_models(site.site, room)
        self.feed = CameraFeed(camera, self._open, self.params, on_state=self._state_changed, spawn=self.spawn)
        self.models: list[ColourModel] = []
        self.models_at = 0.0
        self.last_masks: MaskFrame | None = None
        self.processed = 0
        self.skipped = 0  # frames seen while nobody subscribed: background only
        self.published = 0
        self.publish_dropped = 0  # masks the bus refused (no session, or a Zenoh error)
        self.bytes_published = 0
        self.corrupt_frames = 0
        self.lighting_changes = 0
        self.process_s = 0.0
        self._state_lock = threading.Lock()
        self._corrupt_log = LogThrottle(10.0)  # corrupt frames: one line per 10 s (all counted)
        endpoint = site.services.capture  # last: the base class's metrics registry reads the fields above
        super().__init__(site, f"{room}.{camera}", host or endpoint.host,
                         port if port is not None else endpoint.port + site.instance_index(room, camera), bus_cfg)

    # ----------------------------------------------------------------- source
    def _open(self):
        return open_source(self.cfg.source, resolution=tuple(self.cfg.resolution), fps=self.cfg.fps,
                           realtime=self.cfg.realtime, loop=self.cfg.loop, base_dir=self.site._base_dir,
                           open_timeout_s=self.params.open_timeout_s, read_timeout_s=self.params.stall_timeout_s)

    # -------------------------------------------------------------------- bus
    def on_bus_open(self) -> None:
        self.bus.subscribe(self.colour_key, self._on_models, ColourModels, maxsize=4, latest_only=True)
        self._publish_state()

    def _on_models(self, key: str, msg: ColourModels) -> None:
        self.models = msg.models()
        self.models_at = time.monotonic()

    def current_models(self) -> list[ColourModel]:
        if self.models and time.monotonic() - self.models_at > MODELS_TTL_S:
            self.models = []
        return self.models

    def _state_changed(self, state: str, reason: str) -> None:
        self._publish_state()

    def _publish_state(self) -> None:
        if not self.bus.is_open:
            return
        f = self.feed
        age = f.last_frame_age()
        msg = CameraState(room=self.room, camera=self.camera, state=f.state, reason=f.reason, fps=round(f.fps(), 2),
                          last_frame_age_s=None if age is None else round(age, 3), reconnects=f.reconnects,
                          seq=self.next_seq(), src=f"capture/{self.instance}")
        with self._state_lock:
            self.bus.publish(self.state_key, msg)

    # ---------------------------------------------------------------- workers
    def start_workers(self) -> None:
        self.feed.start()
        self.spawn(self._process_loop, f"process:{self.camera}", heartbeat=True)
        self.spawn(self._monitor, f"monitor:{self.camera}", heartbeat=True)

    def stop_workers(self) -> None:
        self.feed.stop()

    def _monitor(self) -> None:
        next_state = time.monotonic()
        while not self.stopping.wait(0.25):
            self.beat()
            self.feed.check()
            if time.monotonic() >= next_state:
                next_state = time.monotonic() + self.state_period_s
                self._publish_state()

    def _process_loop(self) -> None:
        while not self.stopping.is_set():
            self.beat()
            frame = self.feed.take(0.5)
            if frame is not None and (self.feed.state == "online" or self.feed.unlearnt):  # not a frozen or blind camera's: as good as none
                self.handle(frame.image, frame.t, frame.n, frame.steady)

    def handle(self, image: np.ndarray, t: float, seq: int, steady: float | None = None) -> None:
        """One frame at ``t`` (wall clock; ``steady``: a clock no one sets, by default ``t``): run the core; publish its
        masks when somebody listens and the camera is online.  A background learnt for longer than ``learn_max_s``
        (re-learnt after every lighting change: a light that never stays) makes the camera offline (``feed.unlearnt``,
        told with its next frame); its frames go on being learnt from, and no masks are published meanwhile."""
        start = time.perf_counter()
        steady = t if steady is None else steady
        try:
            if self.feed.unlearnt or not (self.bus.is_open and self.bus.has_subscribers(self.masks_key)):
                self.core.update(image, steady)
                self.skipped += not self.feed.unlearnt
                return
            mf = self.core.process(image, t, seq, self.current_models(), steady=steady)
        except FrameError as exc:
            self.corrupt_frames += 1
            if self._corrupt_log.due():
                log.warning("camera %s: corrupt frame skipped: %s (so far: %d)", self.camera, exc, self.corrupt_frames)
            return
        finally:
            self.process_s += time.perf_counter() - start
            self.feed.unlearnt = (f"cannot learn the room: its background has been re-learnt for over {self.core.params.learn_max_s:g} s "
                                  "(the light changes all the time: a flickering light, a television in a dark room)"
                                  if self.core.learning_for(steady) > self.core.params.learn_max_s else None)
        self.processed += 1
        self.lighting_changes += int(mf.lighting_change)
        payload = encode(Masks.from_frame(mf, self.room, src=f"capture/{self.instance}"))
        if self.bus.publish(self.masks_key, payload, drop=True):
            self.published += 1
            self.bytes_published += len(payload)
        else:
            self.publish_dropped += 1
        self.last_masks = mf

    # ----------------------------------------------------------------- health
    def readiness(self) -> list[str]:
        f = self.feed
        return [] if f.state == "online" else [f"camera {self.camera}: {f.state}: {f.reason}"]

    def camera_status(self) -> dict[str, Any]:
        f = self.feed
        age = f.last_frame_age()
        return {
            "id": self.camera, "room": self.room, "source": redact(self.cfg.source), "state": f.state, "reason": f.reason,
            "fps": round(f.fps(), 2), "last_frame_age_s": None if age is None else round(age, 3),
            "frames": f.frames, "frames_dropped": f.dropped, "frames_corrupt": f.corrupt + self.corrupt_frames,
            "reconnects": f.reconnects, "stalls": f.stalls, "last_error": f.last_error,
            "resolution": list(self.core.resolution), "source_size": list(self.core.source_size) if self.core.source_size else None,
            "aspect_mismatch": self.core.aspect_mismatch, "greyscale": bool(self.last_masks.greyscale) if self.last_masks else (not self.cfg.colour),
        }

    def details(self) -> dict[str, Any]:
        return {
            "camera": self.camera_status(),
            "masks": {
                "key": self.masks_key, "processed": self.processed, "skipped_no_subscribers": self.skipped,
                "published": self.published, "publish_dropped": self.publish_dropped, "bytes_published": self.bytes_published,
                "lighting_changes": self.lighting_changes,
                "ms_per_frame": round(1000 * self.process_s / max(1, self.processed + self.skipped), 3),
            },
            "colour": {"races": [m.race for m in self.current_models()], "rejected": {str(k): v for k, v in self.core.rejected_models.items()}},
        }

    def metric_families(self) -> Iterable:
        labels, values = ["room", "camera"], [self.room, self.camera]
        f = self.feed

        def gauge(name, doc, value):
            g = GaugeMetricFamily(name, doc, labels=labels)
            g.add_metric(values, float(value))
            return g

        def counter(name, doc, value):
            c = CounterMetricFamily(name, doc, labels=labels)
            c.add_metric(values, float(value))
            return c

        state = GaugeMetricFamily("eldercare_camera_state", "1 for the camera's current state", labels=[*labels, "state"])
        for s in CAMERA_STATES:
            state.add_metric([*values, s], 1.0 if f.state == s else 0.0)
        yield state
        age = f.last_frame_age()
        yield gauge("eldercare_capture_fps", "Frames per second from the source (last 5 s)", f.fps())
        yield gauge("eldercare_capture_last_frame_age_seconds", "Seconds since the last frame (-1: none yet)", -1.0 if age is None else age)
        yield counter("eldercare_capture_frames", "Frames read from the source", f.frames)
        yield counter("eldercare_capture_frames_dropped", "Live frames not processed in time (only the newest is kept)", f.dropped)
        yield counter("eldercare_capture_frames_corrupt", "Frames that could not be decoded or read", f.corrupt + self.corrupt_frames)
        yield counter("eldercare_capture_reconnects", "Times the source was reopened", f.reconnects)
        yield counter("eldercare_capture_stalls", "Reads that blocked past the stall timeout", f.stalls)
        yield counter("eldercare_capture_masks_published", "Masks messages published", self.published)
        yield counter("eldercare_capture_masks_dropped", "Masks messages the bus refused", self.publish_dropped)
        yield counter("eldercare_capture_bytes_published", "Bytes of masks messages published", self.bytes_published)
        yield counter("eldercare_capture_skipped", "Frames with no subscriber (background model only)", self.skipped)
        yield counter("eldercare_capture_lighting_changes", "Frames detected as a lighting change", self.lighting_changes)

    # ------------------------------------------------------------ debug view
    def add_routes(self, app: FastAPI) -> None:
        @app.get("/masks.png", tags=["debug"], summary="The last published masks (never a frame)",
                 responses={200: {"content": {"image/png": {}}}, 404: {"description": "no masks yet"}})
        def masks_png():
            mf = self.last_masks
            if mf is None:
                return Response(status_code=404, content=b"no masks yet")
            return Response(content=render_masks(mf, {m.race: display_colour(m.boxes) for m in self.current_models()}),
                            media_type="image/png")


def render_masks(mf: MaskFrame, colours: dict[int, str]) -> bytes:
    """PNG of a MaskFrame's masks: motion white, colour masks in their race colour.  Masks only."""
    out = np.zeros((*mf.shape, 3), np.uint8)
    for race, mask in mf.colour.items():
        hexa = colours.get(race, "#808080").lstrip("#")
        out[mask] = (int(hexa[4:6], 16), int(hexa[2:4], 16), int(hexa[0:2], 16))
    out[mf.motion] = 255
    ok, png = cv2.imencode(".png", out)
    if not ok:  # pragma: no cover - OpenCV always encodes a plain BGR image
        raise RuntimeError("PNG encoding failed")
    return png.tobytes()
