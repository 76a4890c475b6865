"""A real MJPEG HTTP camera on 127.0.0.1 for tests (the protocol of Axis ``/axis-cgi/mjpg/video.cgi``).

    with MjpegServer(frames) as cam:          # frames(i) -> BGR image
        cam.url                                # http://127.0.0.1:PORT/axis-cgi/mjpg/video.cgi
        cam.stop(); cam.start()                # the camera dies and comes back on the same port

``mode`` changes what it serves: ``"mjpeg"`` (default), ``"corrupt"`` (every ``corrupt_every``-th
part is garbage), ``"silent"`` (accepts connections and never answers), ``"html"`` (a web page,
not a stream).  ``no_length=True`` leaves out Content-Length so parts end at the boundary.
"""
from __future__ import annotations

import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable

import cv2
import numpy as np

from .procs import cut_connections, free_port

BOUNDARY = "myboundary"


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True


class MjpegServer:
    def __init__(self, frames: Callable[[int], np.ndarray], fps: float = 15.0, port: int | None = None,
                 mode: str = "mjpeg", corrupt_every: int = 5, no_length: bool = False,
                 path: str = "/axis-cgi/mjpg/video.cgi"):
        self.frames, self.fps, self.mode = frames, fps, mode
        self.corrupt_every, self.no_length = corrupt_every, no_length
        self.port = port or free_port()
        self.path = path
        self.url = f"http://127.0.0.1:{self.port}{path}"
        self.sent = 0
        self.connections = 0
        self._server: _Server | None = None
        self._thread: threading.Thread | None = None
        self._alive = threading.Event()
        self._socks: list[socket.socket] = []
        self._lock = threading.Lock()

    # ------------------------------------------------------------ lifecycle
    def start(self) -> "MjpegServer":
        owner = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):  # keep the test output clean
                pass

            def do_GET(self):
                owner._serve(self)

        deadline = time.monotonic() + 10
        while True:
            try:
                self._server = _Server(("127.0.0.1", self.port), Handler)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        self._alive.set()
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """The camera dies: stop listening and cut every open connection."""
        self._alive.clear()
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None
        with self._lock:
            socks, self._socks = self._socks, []
        cut_connections(socks)
        if self._thread is not None:
            self._thread.join(5)

    def __enter__(self) -> "MjpegServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -------------------------------------------------------------- serving
    def _serve(self, h: BaseHTTPRequestHandler) -> None:
        with self._lock:
            self._socks.append(h.connection)
            self.connections += 1
        if self.mode == "silent":
            while self._alive.is_set():
                time.sleep(0.05)
            return
        if h.path.split("?")[0] != self.path:
            h.send_error(404)
            return
        if self.mode == "html":
            body = b"<html><body>camera setup page</body></html>"
            h.send_response(200)
            h.send_header("Content-Type", "text/html")
            h.send_header("Content-Length", str(len(body)))
            h.end_headers()
            h.wfile.write(body)
            return
        h.send_response(200)
        h.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
        h.send_header("Cache-Control", "no-cache")
        h.end_headers()
        next_t = time.monotonic()
        i = 0
        try:
            while self._alive.is_set():
                ok, jpeg = cv2.imencode(".jpg", self.frames(self.sent), [cv2.IMWRITE_JPEG_QUALITY, 85])
                data = jpeg.tobytes()
                if self.mode == "corrupt" and i % self.corrupt_every == self.corrupt_every - 1:
                    data = b"\xff\xd8 this is not a jpeg " * 20
                head = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                if not self.no_length:
                    head += f"Content-Length: {len(data)}\r\n"
                h.wfile.write(head.encode() + b"\r\n" + data + b"\r\n")
                h.wfile.flush()
                self.sent += 1
                i += 1
                next_t = max(next_t + 1.0 / self.fps, time.monotonic() - 1.0)  # fps may change while serving
                while self._alive.is_set() and time.monotonic() < next_t:
                    time.sleep(min(0.05, max(0.0, next_t - time.monotonic())))
        except OSError:  # the client went away or the server was stopped
            pass
