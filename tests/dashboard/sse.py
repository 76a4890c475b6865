"""A server-sent-events client for tests: reads ``/events`` on a thread and keeps every event with its arrival time."""
from __future__ import annotations

import json
import threading
import time

import httpx


class EventStream:
    def __init__(self, url: str):
        self.url = url
        self.events: list[tuple[float, str, object]] = []  # (monotonic arrival, name, data)
        self.comments = 0
        self.ended = threading.Event()
        self._stop = threading.Event()
        self.status: int | None = None
        self.content_type = ""
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> "EventStream":
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self.thread.join(5)

    def _run(self) -> None:
        try:
            with httpx.stream("GET", self.url, timeout=httpx.Timeout(5.0, read=20.0)) as resp:
                self.status, self.content_type = resp.status_code, resp.headers.get("content-type", "")
                name, data = None, []
                for line in resp.iter_lines():
                    if self._stop.is_set():
                        return
                    if line.startswith(":"):
                        self.comments += 1
                    elif line.startswith("event:"):
                        name = line[6:].strip()
                    elif line.startswith("data:"):
                        data.append(line[5:].strip())
                    elif line == "" and name:
                        self.events.append((time.monotonic(), name, json.loads("\n".join(data))))
                        name, data = None, []
        except httpx.HTTPError:
            pass
        finally:
            self.ended.set()

    def of(self, name: str, room: str | None = None) -> list[tuple[float, object]]:
        return [(t, d) for t, n, d in list(self.events) if n == name and (room is None or d.get("room") == room)]

    def names(self) -> list[str]:
        return [n for _, n, _ in list(self.events)]
