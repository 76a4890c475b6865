"""A real RTSP camera on 127.0.0.1 for tests: RTSP 1.0 (RFC 2326) with RTP over the RTSP TCP
connection (interleaved, as ``rtsp_transport=tcp`` clients ask), payload JPEG (RFC 2435).

    with RtspCamera(frames) as cam:            # frames(i) -> BGR image
        cam.url                                 # rtsp://127.0.0.1:PORT/live
        cam.stop(); cam.start()                 # the camera dies and comes back on the same port

What a client meets is what an IP camera's Motion-JPEG RTSP stream gives it: OPTIONS, DESCRIBE
(an SDP with one ``JPEG/90000`` video track), SETUP (TCP interleaved only: a UDP request gets
461 Unsupported Transport), PLAY, GET_PARAMETER keep-alives and TEARDOWN; each frame is a
baseline JPEG (OpenCV's encoder, standard Huffman tables) cut into RTP packets with the
RFC 2435 header, the quantisation tables in-band (Q = 255) in the first packet of each frame
and the marker bit on the last.  Only the camera's side of the protocol is implemented: this is
the edge of the world for capture, whose client is OpenCV's FFmpeg.
"""
from __future__ import annotations

import random
import socket
import struct
import threading
import time
from typing import Callable

import cv2
import numpy as np

from .procs import cut_connections, free_port

PAYLOAD_TYPE = 26  # JPEG (RFC 3551)
MAX_PAYLOAD = 1400


def jpeg_parts(jpeg: bytes) -> tuple[int, int, int, bytes, bytes]:
    """(RFC 2435 type, width, height, quantisation tables (luma + chroma, zigzag), scan data) of a baseline JPEG."""
    tables: dict[int, bytes] = {}
    i, kind, width, height = 2, None, 0, 0
    while i < len(jpeg):
        if jpeg[i] != 0xFF:
            raise ValueError(f"not a JPEG marker at byte {i}")
        marker = jpeg[i + 1]
        length = struct.unpack(">H", jpeg[i + 2:i + 4])[0]
        seg = jpeg[i + 4:i + 2 + length]
        if marker == 0xDB:  # DQT: one or more tables
            j = 0
            while j < len(seg):
                pq, tq = seg[j] >> 4, seg[j] & 15
                if pq:
                    raise ValueError("16-bit quantisation tables are not baseline")
                tables[tq] = seg[j + 1:j + 65]
                j += 65
        elif marker == 0xC0:  # SOF0: baseline
            height, width = struct.unpack(">HH", seg[1:5])
            y_sampling = seg[7]
            kind = {0x21: 0, 0x22: 1}.get(y_sampling)
            if kind is None:
                raise ValueError(f"luma sampling {y_sampling:#x}: RFC 2435 carries 4:2:2 (0x21) or 4:2:0 (0x22)")
        elif marker in (0xC1, 0xC2, 0xC3, 0xDD):
            raise ValueError(f"marker {marker:#x}: not a baseline JPEG without restart intervals")
        elif marker == 0xDA:  # SOS: the entropy-coded data follows up to EOI
            end = jpeg.rindex(b"\xff\xd9")
            if kind is None or 0 not in tables or 1 not in tables:
                raise ValueError("JPEG without SOF0 or without two quantisation tables")
            return kind, width, height, tables[0] + tables[1], jpeg[i + 2 + length:end]
        i += 2 + length
    raise ValueError("JPEG without a scan")


def rtp_packets(jpeg: bytes, seq: int, timestamp: int, ssrc: int) -> list[bytes]:
    """One frame as RTP/JPEG packets (RFC 2435), sequence numbers from ``seq``."""
    kind, width, height, qtables, scan = jpeg_parts(jpeg)
    packets, offset = [], 0
    while offset < len(scan) or not packets:
        head = struct.pack(">B", 0) + struct.pack(">I", offset)[1:] + struct.pack(">BBBB", kind, 255, width // 8, height // 8)
        if offset == 0:
            head += struct.pack(">BBH", 0, 0, len(qtables)) + qtables
        chunk = scan[offset:offset + MAX_PAYLOAD - len(head)]
        offset += len(chunk)
        marker = offset >= len(scan)
        rtp = struct.pack(">BBHII", 0x80, (0x80 if marker else 0) | PAYLOAD_TYPE, (seq + len(packets)) & 0xFFFF, timestamp & 0xFFFFFFFF, ssrc)
        packets.append(rtp + head + chunk)
    return packets


class RtspCamera:
    def __init__(self, frames: Callable[[int], np.ndarray], fps: float = 15.0, port: int | None = None, path: str = "/live",
                 quality: int = 85):
        self.frames, self.fps, self.quality = frames, fps, quality
        self.port = port or free_port()
        self.path = path
        self.url = f"rtsp://127.0.0.1:{self.port}{path}"
        self.sent = 0  # frames sent, all clients
        self.connections = 0
        self.requests: list[str] = []  # methods received, in order
        self._listener: socket.socket | None = None
        self._alive = threading.Event()
        self._socks: list[socket.socket] = []
        self._lock = threading.Lock()

    # ------------------------------------------------------------ lifecycle
    def start(self) -> "RtspCamera":
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        deadline = time.monotonic() + 10
        while True:
            try:
                s.bind(("127.0.0.1", self.port))
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        s.listen(8)
        s.settimeout(0.1)
        self._listener = s
        self._alive.set()
        threading.Thread(target=self._accept, args=(s,), daemon=True).start()
        return self

    def stop(self) -> None:
        """The camera dies: stop listening and cut every open connection."""
        self._alive.clear()
        if self._listener is not None:
            self._listener.close()
            self._listener = None
        with self._lock:
            socks, self._socks = self._socks, []
        cut_connections(socks)
        for c in socks:
            c.close()

    def __enter__(self) -> "RtspCamera":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------ protocol
    def _accept(self, listener: socket.socket) -> None:
        while self._alive.is_set():
            try:
                conn, _ = listener.accept()
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return
            with self._lock:
                self._socks.append(conn)
                self.connections += 1
            threading.Thread(target=self._session, args=(conn,), daemon=True).start()

    def _session(self, conn: socket.socket) -> None:
        conn.settimeout(None)
        reader = conn.makefile("rb")
        send_lock = threading.Lock()
        playing = threading.Event()
        session = f"{random.getrandbits(32):08X}"
        base = f"rtsp://127.0.0.1:{self.port}{self.path}"
        try:
            while self._alive.is_set():
                first = reader.read(1)
                if not first:
                    return
                if first == b"$":  # the client's RTCP on the interleaved channels: read and drop
                    _, length = struct.unpack(">BH", reader.read(3))
                    reader.read(length)
                    continue
                lines = [first + reader.readline()]
                while lines[-1] not in (b"\r\n", b"\n", b""):
                    lines.append(reader.readline())
                method, uri = lines[0].decode("latin-1").split()[:2]
                headers = {k.strip().lower(): v.strip() for k, _, v in (ln.decode("latin-1").partition(":") for ln in lines[1:-1])}
                body_len = int(headers.get("content-length", 0))
                if body_len:
                    reader.read(body_len)
                self.requests.append(method)
                cseq = headers.get("cseq", "0")
                extra, body, status = {}, b"", "200 OK"
                if not uri.startswith(base) and uri != "*":
                    status = "404 Not Found"
                elif method == "OPTIONS":
                    extra["Public"] = "OPTIONS, DESCRIBE, SETUP, PLAY, TEARDOWN, GET_PARAMETER"
                elif method == "DESCRIBE":
                    body = (f"v=0\r\no=- 0 0 IN IP4 127.0.0.1\r\ns=eldercare test camera\r\nc=IN IP4 127.0.0.1\r\nt=0 0\r\n"
                            f"m=video 0 RTP/AVP {PAYLOAD_TYPE}\r\na=rtpmap:{PAYLOAD_TYPE} JPEG/90000\r\n"
                            f"a=framerate:{self.fps:g}\r\na=control:track1\r\n").encode()
                    extra.update({"Content-Base": base + "/", "Content-Type": "application/sdp"})
                elif method == "SETUP":
                    transport = headers.get("transport", "")
                    if "RTP/AVP/TCP" not in transport:
                        status = "461 Unsupported Transport"
                    else:
                        extra.update({"Transport": "RTP/AVP/TCP;unicast;interleaved=0-1", "Session": session})
                elif method == "PLAY":
                    extra.update({"Session": session, "Range": "npt=0.000-"})
                elif method in ("GET_PARAMETER", "TEARDOWN"):
                    extra["Session"] = session
                else:
                    status = "405 Method Not Allowed"
                reply = f"RTSP/1.0 {status}\r\nCSeq: {cseq}\r\n" + "".join(f"{k}: {v}\r\n" for k, v in extra.items())
                reply += f"Content-Length: {len(body)}\r\n\r\n" if body else "\r\n"
                with send_lock:
                    conn.sendall(reply.encode() + body)
                if method == "PLAY" and status.startswith("200") and not playing.is_set():
                    playing.set()
                    threading.Thread(target=self._stream, args=(conn, send_lock), daemon=True).start()
                if method == "TEARDOWN":
                    return
        except (OSError, ValueError, struct.error):
            return
        finally:
            conn.close()

    def _stream(self, conn: socket.socket, send_lock: threading.Lock) -> None:
        seq, ssrc, i = random.getrandbits(16), random.getrandbits(32), 0
        t0 = time.monotonic()
        while self._alive.is_set():
            fps = self.fps
            due = t0 + i / fps if fps > 0 else time.monotonic() + 0.1
            if due > time.monotonic():
                time.sleep(min(0.1, due - time.monotonic()))
                continue
            ok, jpeg = cv2.imencode(".jpg", self.frames(i), [cv2.IMWRITE_JPEG_QUALITY, self.quality])
            packets = rtp_packets(jpeg.tobytes(), seq, int(i * 90000 / fps), ssrc)
            seq += len(packets)
            data = b"".join(b"$\x00" + struct.pack(">H", len(p)) + p for p in packets)
            try:
                with send_lock:
                    conn.sendall(data)
            except OSError:
                return
            self.sent += 1
            i += 1
