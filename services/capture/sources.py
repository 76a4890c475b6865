"""Frame sources: anything a camera can be, behind one small interface.

    open_source(uri, ...) -> Source;  source.read() -> BGR frame | None (end of a file);  source.close()

=====================================  ==================================================
``rtsp://host/...``                    OpenCV's FFmpeg backend, RTSP over TCP, open and read timeouts
``http(s)://host/...``                 HTTP MJPEG (``multipart/x-mixed-replace``, e.g. Axis
                                       ``/axis-cgi/mjpg/video.cgi``) read by :mod:`.mjpeg`; a single
                                       ``image/jpeg`` URL is polled as a snapshot camera
``/path/video.mp4``, ``file://...``    a video file: once or looping, real time or as fast as possible
``v4l2:///dev/videoN``, ``/dev/videoN``, ``N``   a USB/V4L2 camera (query: ``?width=&height=&fps=&fourcc=``)
``sim://SCENARIO?...#CAMERA``          a simulated camera (:mod:`services.sim.source`)
=====================================  ==================================================

Every failure is a :class:`SourceError` whose message names the URI (password hidden) and the
problem; the watchdog (:mod:`.watchdog`) reports it and reopens the source with backoff.
Frames are handed to the caller and never stored, written or logged here.
"""
from __future__ import annotations

import os
import time
from abc import ABC, abstractmethod
from pathlib import Path
from urllib.parse import parse_qs, urlsplit, urlunsplit

import cv2
import numpy as np


class SourceError(Exception):
    """A source cannot be opened or read; the message names the URI and the problem."""


class CorruptFrame(SourceError):
    """One frame could not be decoded; the source itself is still usable (the reader skips it)."""


def redact(uri: str) -> str:
    """The URI with any password replaced by ``***`` (safe for logs, /status and the bus)."""
    parts = urlsplit(uri)
    if parts.password is None:
        return uri
    host = parts.hostname or ""
    if parts.port:
        host = f"{host}:{parts.port}"
    return urlunsplit(parts._replace(netloc=f"{parts.username}:***@{host}"))


class Source(ABC):
    """A camera, file or simulator.  ``live`` sources run at their own pace (frames may be dropped
    downstream when processing falls behind); the others are read as fast as the reader asks."""

    live = True

    def __init__(self, uri: str):
        self.uri = uri
        self.name = redact(uri)

    @abstractmethod
    def read(self) -> np.ndarray | None:
        """The next frame (BGR uint8, or grey), None at the end of a file; raises SourceError."""

    def close(self) -> None:
        """Release the device, file or connection (idempotent)."""

    def interrupt(self) -> None:
        """Unblock a read stuck in I/O from another thread (where the source can)."""

    @property
    def media_time(self) -> float | None:
        """Seconds into a recording or scenario (file and sim sources), None for cameras."""
        return None

    def error(self, problem: str) -> SourceError:
        return SourceError(f"{self.name}: {problem}")

    def __enter__(self) -> "Source":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Pacer:
    """Real-time playback: frame n is due at start + n / fps."""

    def __init__(self, fps: float):
        self.period = 1.0 / fps
        self.start = time.monotonic()
        self.n = 0

    def wait(self) -> None:
        due = self.start + self.n * self.period
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif delay < -1.0:  # fell far behind (a pause): do not rush to catch up
            self.start = time.monotonic() - self.n * self.period
        self.n += 1


# ------------------------------------------------------------------ OpenCV
class CvSource(Source):
    """rtsp://, v4l2 and video files through cv2.VideoCapture."""

    def __init__(self, uri: str, cap: cv2.VideoCapture, kind: str, *, fps: float, realtime: bool = True, loop: bool = False):
        super().__init__(uri)
        self.cap, self.kind, self.loop = cap, kind, loop
        self.live = kind != "file" or realtime
        self.frames = 0
        file_fps = cap.get(cv2.CAP_PROP_FPS) if kind == "file" else 0.0
        self.fps = file_fps if 0 < file_fps <= 240 else fps
        self.pacer = _Pacer(self.fps) if kind == "file" and realtime else None
        self._pos_ms = 0.0
        self._loop_base = 0.0

    @property
    def media_time(self) -> float | None:
        return self._loop_base + self._pos_ms / 1000.0 if self.kind == "file" else None

    def read(self) -> np.ndarray | None:
        if self.cap is None:
            raise self.error("source is closed")
        if self.pacer is not None:
            self.pacer.wait()
        ok, frame = self.cap.read()
        if not ok and self.kind == "file":
            if self.frames == 0:
                raise self.error("cannot decode any frame (corrupt or unsupported video file)")
            if not self.loop:
                return None
            self._loop_base = self.media_time + 1.0 / self.fps
            self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, frame = self.cap.read()
        if not ok or frame is None:
            what = "stream ended or timed out" if self.kind == "rtsp" else "the device stopped delivering frames"
            raise self.error(f"read failed ({what})")
        self.frames += 1
        if self.kind == "file":
            self._pos_ms = self.cap.get(cv2.CAP_PROP_POS_MSEC)
        return frame

    def close(self) -> None:
        if self.cap is not None:
            self.cap.release()
            self.cap = None


def _open_rtsp(uri: str, open_timeout_s: float, read_timeout_s: float, fps: float) -> CvSource:
    # TCP transport (no UDP packet loss tearing frames); the option string is read when a capture opens
    os.environ.setdefault("OPENCV_FFMPEG_CAPTURE_OPTIONS", "rtsp_transport;tcp")
    params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, int(open_timeout_s * 1000), cv2.CAP_PROP_READ_TIMEOUT_MSEC, int(read_timeout_s * 1000)]
    cap = cv2.VideoCapture(uri, cv2.CAP_FFMPEG, params)
    if not cap.isOpened():
        cap.release()
        raise SourceError(f"{redact(uri)}: cannot open the RTSP stream (no answer within {open_timeout_s:g} s, refused, or not a stream)")
    return CvSource(uri, cap, "rtsp", fps=fps)


def _open_v4l2(uri: str, device: str | int, query: dict[str, list[str]], fps: float) -> CvSource:
    if isinstance(device, str) and not Path(device).exists():
        raise SourceError(f"{uri}: no such video device {device}")
    cap = cv2.VideoCapture(device, cv2.CAP_V4L2)
    if not cap.isOpened():
        cap.release()
        raise SourceError(f"{uri}: cannot open the video device (busy, no permission, or not a camera)")
    q = {k: v[-1] for k, v in query.items()}
    if "fourcc" in q and len(q["fourcc"]) == 4:
        cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*q["fourcc"]))
    for key, prop in (("width", cv2.CAP_PROP_FRAME_WIDTH), ("height", cv2.CAP_PROP_FRAME_HEIGHT)):
        if key in q:
            cap.set(prop, float(q[key]))
    cap.set(cv2.CAP_PROP_FPS, float(q.get("fps", fps)))
    return CvSource(uri, cap, "v4l2", fps=fps)


def _open_file(uri: str, path: Path, *, fps: float, realtime: bool, loop: bool) -> CvSource:
    if not path.exists():
        raise SourceError(f"{uri}: no such file {path}")
    if not path.is_file():
        raise SourceError(f"{uri}: {path} is not a file")
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not cap.isOpened():
        cap.release()
        raise SourceError(f"{uri}: cannot open {path} as a video (corrupt or unsupported format)")
    return CvSource(uri, cap, "file", fps=fps, realtime=realtime, loop=loop)


# ---------------------------------------------------------------- simulator
class SimCameraSource(Source):
    """A simulated camera; its failure windows surface as SourceError like a real camera's."""

    def __init__(self, uri: str, realtime: bool):
        super().__init__(uri)
        try:
            from services.sim.source import SimSource
        except ImportError as exc:
            raise SourceError(f"{uri}: the simulator is not available ({exc})") from None
        if realtime is False and "realtime=" not in uri:
            base, _, frag = uri.partition("#")
            uri = base + ("&" if "?" in base else "?") + "realtime=0" + (f"#{frag}" if frag else "")
        try:
            self.sim = SimSource(uri)
        except (OSError, ValueError, KeyError) as exc:
            raise SourceError(f"{self.name}: {exc}") from None
        self.fps = float(self.sim.fps)
        self.live = bool(self.sim.realtime)
        self.colour = bool(self.sim.colour)

    @property
    def media_time(self) -> float | None:
        return float(self.sim.t)

    def read(self) -> np.ndarray | None:
        try:
            return self.sim.read()
        except OSError as exc:  # SimCameraFailure: the simulated camera is down
            raise self.error(f"camera failure ({exc})") from None

    def close(self) -> None:
        self.sim.close()


# ------------------------------------------------------------------- opening
def open_source(uri: str, *, resolution: tuple[int, int] = (320, 240), fps: float = 15.0, realtime: bool = True,
                loop: bool = False, base_dir: str | Path = ".", open_timeout_s: float = 10.0,
                read_timeout_s: float = 5.0) -> Source:
    """Open a source by URI (see the module docstring).  Raises SourceError naming the URI and the problem.

    ``resolution`` is the processing resolution: the core resizes every frame to it, so sources
    deliver their native size (asking a camera for another mode can change its field of view and
    break the calibration); v4l2 takes an explicit mode from its URI query instead.
    """
    del resolution  # see the docstring: sources keep their native size
    uri = str(uri).strip()
    if not uri:
        raise SourceError("empty source URI")
    if uri.isdigit():
        return _open_v4l2(uri, int(uri), {}, fps)
    parts = urlsplit(uri)
    scheme = parts.scheme.lower()
    if scheme == "rtsp" or scheme == "rtsps":
        return _open_rtsp(uri, open_timeout_s, read_timeout_s, fps)
    if scheme in ("http", "https"):
        from .mjpeg import open_http
        return open_http(uri, fps=fps, open_timeout_s=open_timeout_s, read_timeout_s=read_timeout_s)
    if scheme == "sim":
        return SimCameraSource(uri, realtime)
    if scheme == "v4l2":
        device = parts.path or parts.netloc
        return _open_v4l2(uri, int(device) if device.isdigit() else device, parse_qs(parts.query), fps)
    if scheme == "file":
        path = Path(parts.netloc + parts.path)
    elif scheme == "":
        path = Path(uri)
    else:
        raise SourceError(f"{redact(uri)}: unknown source scheme {scheme!r} (expected rtsp://, http(s)://, file path or file://, "
                          "v4l2:///dev/videoN, /dev/videoN, a device number, or sim://)")
    if str(path).startswith("/dev/video"):
        return _open_v4l2(uri, str(path), {}, fps)
    if not path.is_absolute():
        path = Path(base_dir) / path
    return _open_file(uri, path, fps=fps, realtime=realtime, loop=loop)
