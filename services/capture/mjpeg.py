"""HTTP cameras: MJPEG streams (``multipart/x-mixed-replace``) and JPEG snapshot URLs.

An MJPEG stream is one endless HTTP response made of parts::

    --BOUNDARY\\r\\n  Content-Type: image/jpeg\\r\\n  Content-Length: N\\r\\n  \\r\\n  <N bytes of JPEG>\\r\\n  --BOUNDARY ...

(Axis ``/axis-cgi/mjpg/video.cgi``, most IP cameras, ``ffmpeg -f mpjpeg``).  Parts without a
Content-Length are read up to the next boundary.  The socket has a read timeout, so a camera
that stops sending raises :class:`SourceError` instead of hanging, and a dead server surfaces
as a closed connection; the watchdog then reopens.  A part that is not a decodable JPEG raises
:class:`CorruptFrame`: the stream itself is fine, the reader just skips that frame.

Credentials come from the URI (``http://user:pass@host/...``, HTTP Basic); they never appear in
messages (see :func:`services.capture.sources.redact`).
"""
from __future__ import annotations

import base64
import http.client
import socket
import time
from urllib.parse import unquote, urlsplit

import cv2
import numpy as np

from .sources import CorruptFrame, Source, SourceError, redact

MAX_PART_BYTES = 16 << 20


def _connect(uri: str, timeout: float) -> tuple[http.client.HTTPConnection, http.client.HTTPResponse]:
    parts = urlsplit(uri)
    name = redact(uri)
    if not parts.hostname:
        raise SourceError(f"{name}: no host in the URL")
    cls = http.client.HTTPSConnection if parts.scheme.lower() == "https" else http.client.HTTPConnection
    conn = cls(parts.hostname, parts.port, timeout=timeout)
    headers = {"User-Agent": "eldercare-capture/1", "Accept": "multipart/x-mixed-replace, image/jpeg"}
    if parts.username is not None:
        token = f"{unquote(parts.username)}:{unquote(parts.password or '')}".encode()
        headers["Authorization"] = "Basic " + base64.b64encode(token).decode()
    path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
    try:
        conn.request("GET", path, headers=headers)
        resp = conn.getresponse()
    except socket.timeout:
        conn.close()
        raise SourceError(f"{name}: the camera did not answer within {timeout:g} s") from None
    except (OSError, http.client.HTTPException) as exc:
        conn.close()
        raise SourceError(f"{name}: cannot connect ({exc.__class__.__name__}: {exc})") from None
    if resp.status == 401:
        conn.close()
        raise SourceError(f"{name}: authentication failed (HTTP 401; check the user and password in the URL)")
    if resp.status != 200:
        conn.close()
        raise SourceError(f"{name}: HTTP {resp.status} {resp.reason}")
    return conn, resp


def open_http(uri: str, *, fps: float = 15.0, open_timeout_s: float = 10.0, read_timeout_s: float = 5.0) -> Source:
    conn, resp = _connect(uri, open_timeout_s)
    ctype = (resp.getheader("Content-Type") or "").lower()
    if ctype.startswith("multipart/"):
        return MjpegSource(uri, conn, resp, ctype, read_timeout_s)
    if ctype.startswith("image/"):
        return SnapshotSource(uri, conn, resp, fps, open_timeout_s)
    conn.close()
    raise SourceError(f"{redact(uri)}: not an MJPEG stream or JPEG snapshot (Content-Type {ctype or 'missing'!r})")


def _decode(data: bytes, name: str) -> np.ndarray:
    frame = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
    if frame is None:
        raise CorruptFrame(f"{name}: corrupt frame ({len(data)} bytes that are not a decodable JPEG); skipped")
    return frame


class MjpegSource(Source):
    def __init__(self, uri: str, conn: http.client.HTTPConnection, resp: http.client.HTTPResponse, ctype: str, read_timeout_s: float):
        super().__init__(uri)
        boundary = ""
        for param in ctype.split(";")[1:]:
            key, _, value = param.strip().partition("=")
            if key.strip() == "boundary":
                boundary = value.strip().strip('"')
        if not boundary:
            conn.close()
            raise SourceError(f"{self.name}: multipart stream without a boundary")
        if boundary.startswith("--"):
            boundary = boundary[2:]
        self.marker = b"--" + boundary.encode("latin-1")
        self.conn, self.resp = conn, resp
        self.read_timeout_s = read_timeout_s
        self.buf = b""
        if conn.sock is not None:
            conn.sock.settimeout(read_timeout_s)

    def _fill(self) -> None:
        try:
            chunk = self.resp.read1(65536)
        except socket.timeout:
            raise self.error(f"no data for {self.read_timeout_s:g} s (camera stalled)") from None
        except (OSError, http.client.HTTPException, ValueError, AttributeError) as exc:
            raise self.error(f"connection lost ({exc.__class__.__name__}: {exc})") from None
        if not chunk:
            raise self.error("the camera closed the stream")
        self.buf += chunk
        if len(self.buf) > MAX_PART_BYTES + 65536:
            raise self.error(f"no frame boundary in {len(self.buf)} bytes (not an MJPEG stream?)")

    def _line(self) -> bytes:
        while True:
            i = self.buf.find(b"\n")
            if i >= 0:
                line, self.buf = self.buf[:i + 1], self.buf[i + 1:]
                return line.rstrip(b"\r\n")
            self._fill()

    def read(self) -> np.ndarray | None:
        if self.conn is None:
            raise self.error("source is closed")
        while not self._line().startswith(self.marker):  # preamble, blank lines, the CRLF after a part
            pass
        length = None
        while line := self._line():
            key, _, value = line.decode("latin-1").partition(":")
            if key.strip().lower() == "content-length":
                try:
                    length = int(value.strip())
                except ValueError:
                    raise self.error(f"bad Content-Length {value.strip()!r}") from None
        if length is not None:
            if not 0 <= length <= MAX_PART_BYTES:
                raise self.error(f"frame of {length} bytes is larger than {MAX_PART_BYTES}")
            while len(self.buf) < length:
                self._fill()
            data, self.buf = self.buf[:length], self.buf[length:]
        else:  # up to the next boundary
            while (i := self.buf.find(b"\r\n" + self.marker)) < 0:
                self._fill()
            data, self.buf = self.buf[:i], self.buf[i + 2:]
        return _decode(data, self.name)

    def interrupt(self) -> None:
        sock = self.conn.sock if self.conn is not None else None
        if sock is not None:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None


class SnapshotSource(Source):
    """A URL that answers one JPEG per request, polled at most ``fps`` times a second."""

    def __init__(self, uri: str, conn, resp, fps: float, timeout_s: float):
        super().__init__(uri)
        self.conn, self.timeout_s = conn, timeout_s
        self.period = 1.0 / fps
        self.first = resp.read()
        self.next_t = time.monotonic()

    def read(self) -> np.ndarray | None:
        if self.first is not None:
            data, self.first = self.first, None
        else:
            delay = self.next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            self.conn.close()
            self.conn, resp = _connect(self.uri, self.timeout_s)
            try:
                data = resp.read()
            except (OSError, http.client.HTTPException) as exc:
                raise self.error(f"connection lost ({exc})") from None
        self.next_t = time.monotonic() + self.period
        return _decode(data, self.name)

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None
