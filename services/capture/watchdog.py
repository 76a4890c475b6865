"""The camera feed: reads a source in its own thread, reopens it when it fails or stalls, hands on frames.

States (published as :class:`~services.common.schema.CameraState`):

- ``online``: frames arrive;
- ``reconnecting``: the source was lost (read error, closed stream, or a read blocked for more
  than ``stall_timeout_s``) and is being reopened;
- ``offline``: it cannot be opened (the reason says why), a file ended without ``loop``, or every
  frame of the last ``frozen_s`` was the same image to the last pixel (the camera, its encoder or
  driver hung: a sensor's noise makes two frames of a real camera differ); frames still flow and it
  is online again with the first one that differs; or every frame of the last ``blind_s`` showed no
  image of a room (the lens covered, the camera turned to a blank surface, a room too dark to see in:
  a sensor's noise still makes such frames differ); online again with the first frame that shows one;
  or the processor cannot learn the room's background (``unlearnt``, set by it: re-learnt for over
  ``learn_max_s``, the light never staying); online again once a background is learnt.

Reopening backs off from ``reconnect_backoff_s[0]`` doubling to ``reconnect_backoff_s[1]``, and
starts again from the first delay once a frame arrives.  A read that blocks longer than the
stall timeout is interrupted (sockets are shut down); one that still does not return after
another stall timeout is abandoned to a fresh reader thread (its frames, if it ever wakes, are
discarded).  A corrupt frame is counted and skipped; ``MAX_CORRUPT_IN_A_ROW`` of them in a row
count as a lost source.

Live sources hand on only the latest frame (one the processor did not take in time is counted
in ``dropped``); files and simulations read as fast as possible wait for the processor instead.
"""
from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from services.common.config.capture import CaptureParams

from .sources import CorruptFrame, Source, SourceError

log = logging.getLogger(__name__)

MAX_CORRUPT_IN_A_ROW = 30
BLIND_CHECK_S = 0.5  # how often a frame is looked at for an image of a room (blind_s)
FPS_WINDOW_S = 5.0


@dataclass
class Frame:
    image: np.ndarray
    t: float  # capture time, UTC seconds
    n: int  # frame number of this feed
    steady: float  # ... and on a clock no one sets (monotonic for a live source; a file's media time): what the background model times


class CameraFeed:
    def __init__(self, camera: str, opener: Callable[[], Source], params: CaptureParams, *,
                 on_state: Callable[[str, str], None] | None = None,
                 spawn: Callable[[Callable[[], None], str], object] | None = None):
        self.camera = camera
        self.opener = opener
        self.params = params
        self.on_state = on_state or (lambda state, reason: None)
        self._spawn = spawn or (lambda fn, name: threading.Thread(target=fn, name=name, daemon=True).start())
        self.stopping = threading.Event()
        self.state = "offline"
        self.reason = "starting"
        self.frames = 0
        self.dropped = 0  # live frames the processor did not take in time
        self.corrupt = 0
        self.opens = 0
        self.stalls = 0
        self.last_error = ""
        self._last_frame: float | None = None  # monotonic
        self._times: deque[float] = deque(maxlen=2048)
        self._cond = threading.Condition()
        self._slot: Frame | None = None
        self._gen = 0
        self._source: Source | None = None
        self._in_read_since: float | None = None
        self._interrupted = False
        self._origin: float | None = None  # wall time of media time 0 (files and simulations read fast)
        self._delay = params.reconnect_backoff_s[0]
        self._logged: tuple[str, float] = ("", 0.0)
        self._previous: np.ndarray | None = None  # the last frame's image ...
        self._same_since: float | None = None  # ... and since when (monotonic) every frame was that image
        self._blind_since: float | None = None  # since when (monotonic) every frame looked at showed no image of a room ...
        self._blind_checked = -np.inf  # ... looked at every BLIND_CHECK_S
        self.unlearnt: str | None = None  # why the processor cannot learn the room's background (set by it: learn_max_s), else None

    # ------------------------------------------------------------- reporting
    @property
    def reconnects(self) -> int:
        return max(0, self.opens - 1)

    def last_frame_age(self) -> float | None:
        return None if self._last_frame is None else time.monotonic() - self._last_frame

    def fps(self) -> float:
        now = time.monotonic()
        times = [t for t in list(self._times) if now - t <= FPS_WINDOW_S]
        if len(times) < 2:
            return 0.0
        return (len(times) - 1) / max(times[-1] - times[0], 1e-6)

    def _set(self, state: str, reason: str) -> None:
        if (state, reason) == (self.state, self.reason):
            return
        self.state, self.reason = state, reason
        now = time.monotonic()
        if state == "online":
            log.info("camera %s: online", self.camera)
        elif reason != self._logged[0] or now - self._logged[1] > 60.0:  # one line per new problem
            self._logged = (reason, now)
            log.warning("camera %s: %s: %s", self.camera, state, reason)
        try:
            self.on_state(state, reason)
        except Exception:
            log.exception("camera %s: state handler failed", self.camera)

    # --------------------------------------------------------------- reading
    def start(self) -> None:
        self._spawn(self._reader(self._gen), f"feed:{self.camera}")

    def stop(self) -> None:
        self.stopping.set()
        with self._cond:
            self._cond.notify_all()
        src = self._source
        if src is not None:
            src.interrupt()

    def _current(self, gen: int) -> bool:
        return gen == self._gen and not self.stopping.is_set()

    def _reader(self, gen: int) -> Callable[[], None]:
        def run() -> None:
            while self._current(gen):
                try:
                    self.opens += 1
                    src = self.opener()
                except SourceError as exc:
                    self.last_error = str(exc)
                    self._set("offline", str(exc))
                    self._backoff()
                    continue
                except Exception as exc:  # an unexpected failure of a backend: report, retry
                    self.last_error = f"{exc.__class__.__name__}: {exc}"
                    self._set("offline", f"cannot open the source ({self.last_error})")
                    self._backoff()
                    continue
                self._source = src
                try:
                    ended = self._read_all(src, gen)
                except SourceError as exc:
                    self.last_error = str(exc)
                    if self._current(gen):
                        self._set("reconnecting", str(exc))
                    ended = False
                finally:
                    if self._source is src:
                        self._source = None
                    src.close()
                if ended:
                    self._set("offline", f"{src.name}: end of file")
                    return
                self._backoff()
        return run

    def _backoff(self) -> None:
        self.stopping.wait(self._delay)
        self._delay = min(self._delay * 2.0, self.params.reconnect_backoff_s[1])

    def _read_all(self, src: Source, gen: int) -> bool:
        """Read until the source fails (raises), ends (True) or this reader is retired (False)."""
        corrupt_run = 0
        while self._current(gen):
            self._in_read_since, self._interrupted = time.monotonic(), False
            try:
                image = src.read()
            except CorruptFrame as exc:
                self.corrupt += 1
                corrupt_run += 1
                self.last_error = str(exc)
                if corrupt_run == 1 or self.corrupt % 100 == 0:
                    log.warning("camera %s: %s (corrupt frames so far: %d)", self.camera, exc, self.corrupt)
                if corrupt_run >= MAX_CORRUPT_IN_A_ROW:
                    raise SourceError(f"{src.name}: {corrupt_run} corrupt frames in a row") from None
                continue
            except SourceError:
                if self._interrupted:
                    raise SourceError(f"{src.name}: no frame for {self.params.stall_timeout_s:g} s (stalled)") from None
                raise
            finally:
                if gen == self._gen:
                    self._in_read_since = None
            if image is None:
                return True
            if not self._current(gen):
                return False
            corrupt_run = 0
            self._deliver(src, image, gen)
        return False

    def _deliver(self, src: Source, image: np.ndarray, gen: int) -> None:
        now = time.monotonic()
        media = src.media_time
        if src.live or media is None:
            t, steady = time.time(), now
        else:
            if self._origin is None:
                self._origin = time.time() - media
            t = steady = self._origin + media
        self.frames += 1
        self._last_frame = now
        self._times.append(now)
        self._delay = self.params.reconnect_backoff_s[0]
        unlearnt = self.unlearnt  # once: the processor's thread sets it
        if self._frozen(image, now):
            self._set("offline", f"frozen: the same image for over {self.params.frozen_s:g} s (the camera, its encoder or its driver hung)")
        elif self._blind(image, now):
            self._set("offline", f"blind: no image of the room for over {self.params.blind_s:g} s (the lens covered, the camera turned "
                                 "to a blank surface, or too dark to see)")
        elif unlearnt:
            self._set("offline", unlearnt)
        else:
            self._set("online", "")
        frame = Frame(image, t, self.frames, steady)
        with self._cond:
            if src.live:
                if self._slot is not None:
                    self.dropped += 1
            else:
                while self._slot is not None and self._current(gen):
                    self._cond.wait(0.1)
            self._slot = frame
            self._cond.notify_all()

    def _frozen(self, image: np.ndarray, now: float) -> bool:
        """Whether every frame for ``frozen_s`` up to this one was this image (a sparse grid first: a live
        camera's frames differ there at once)."""
        prev, self._previous = self._previous, image
        same = (prev is not None and prev is not image and prev.shape == image.shape  # (a buffer the source reuses: not comparable)
                and np.array_equal(prev[::7, ::7], image[::7, ::7])
                and np.array_equal(prev, image))
        if not same:
            self._same_since = None
            return False
        self._same_since = now if self._same_since is None else self._same_since
        return now - self._same_since >= self.params.frozen_s

    def _blind(self, image: np.ndarray, now: float) -> bool:
        """Whether every frame looked at (one per ``BLIND_CHECK_S``) for ``blind_s`` up to this one showed no image
        of a room: its 1/16-scale grey image (the sensor's noise averaged away) varies by less than
        ``blind_contrast`` of its mean and than ``blind_min_grey`` grey levels at least."""
        if now - self._blind_checked >= BLIND_CHECK_S:
            self._blind_checked = now
            h, w = image.shape[:2]
            small = cv2.resize(image, (max(1, w // 16), max(1, h // 16)), interpolation=cv2.INTER_AREA).astype(np.float32)
            grey = small.mean(axis=2) if small.ndim == 3 else small
            flat = float(grey.std()) < max(self.params.blind_contrast * float(grey.mean()), self.params.blind_min_grey)
            self._blind_since = None if not flat else now if self._blind_since is None else self._blind_since
        return self._blind_since is not None and now - self._blind_since >= self.params.blind_s

    def take(self, timeout: float = 0.5) -> Frame | None:
        """The next frame for the processor (None when none came within ``timeout``)."""
        with self._cond:
            if self._slot is None:
                self._cond.wait(timeout)
            frame, self._slot = self._slot, None
            self._cond.notify_all()
            return frame

    # ------------------------------------------------------------ watchdog
    def check(self) -> None:
        """Called periodically: interrupt a read blocked past the stall timeout, retire a stuck reader."""
        since = self._in_read_since
        if since is None or self.stopping.is_set():
            return
        blocked = time.monotonic() - since
        limit = self.params.stall_timeout_s
        if blocked > limit and not self._interrupted:
            self._interrupted = True
            self.stalls += 1
            self._set("reconnecting", f"no frame for {blocked:.1f} s (stalled); reopening")
            src = self._source
            if src is not None:
                src.interrupt()
        elif blocked > 2 * limit and self._interrupted:
            self._gen += 1  # the stuck reader retires when (if) its read returns
            self._in_read_since = None
            self._set("reconnecting", f"the source did not return from a read for {blocked:.1f} s; using a new reader")
            self.start()
