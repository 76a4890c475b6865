"""HTTP side of the dashboard: the page, its two static files, a JSON snapshot and the SSE stream.

``GET /events`` is a ``text/event-stream``: on connecting a client gets ``layout``, then the
``alarms``, ``health`` and one full ``room`` event per room; after that, every ``1/rate_hz``
seconds at most, the topics that changed (a room event then carries only the new samples).
``health`` also goes out once a second so ages stay current.  A stream ends by itself after
``max_stream_s`` (the browser's EventSource reconnects and gets a fresh snapshot) and as soon
as the server shuts down, so an open page never holds up a Ctrl-C.
"""
from __future__ import annotations

import asyncio
import json
import logging
import time
from importlib import resources
from typing import Any, Callable

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import HTMLResponse, Response, StreamingResponse

from .hub import Dashboard
from .view import Seen

log = logging.getLogger(__name__)

STATIC = {"app.js": "text/javascript; charset=utf-8", "app.css": "text/css; charset=utf-8"}
# The page may talk to its own origin only, and may show no image at all: not from a camera, not from anywhere.
SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; "
                               "img-src 'none'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}


def _static(name: str) -> bytes:
    return resources.files(__package__).joinpath("static", name).read_bytes()


def sse(event: str, data: Any) -> str:
    """One server-sent event (``data`` as one line of JSON)."""
    return f"event: {event}\ndata: {json.dumps(data, separators=(',', ':'), allow_nan=False)}\n\n"


def _shutdown_probe(request: Request) -> Callable[[], bool]:
    """True once uvicorn has begun a graceful shutdown.

    uvicorn asks each open connection to finish by clearing its cycle's ``keep_alive`` and then
    waits for every response to end; an endless event stream would wait forever.  The ASGI
    ``receive`` is a bound method of that cycle, so the flip can be seen from here.  Other
    servers: the probe never fires and ``max_stream_s`` bounds the wait instead.
    """
    cycle = getattr(request.receive, "__self__", None)
    if cycle is None or not isinstance(getattr(cycle, "keep_alive", None), bool) or not cycle.keep_alive:
        return lambda: False
    return lambda: not cycle.keep_alive


def dashboard_routes(dash: Dashboard, max_stream_s: float = 300.0, keepalive_s: float = 15.0) -> APIRouter:
    router = APIRouter(tags=["dashboard"])
    period = 1.0 / dash.rate_hz

    def page() -> HTMLResponse:
        return HTMLResponse(_static("index.html"), headers=SECURITY_HEADERS)

    router.get("/", response_class=HTMLResponse, summary="The dashboard page")(page)
    router.get("/dashboard", response_class=HTMLResponse, summary="The dashboard page")(page)

    @router.get("/dashboard/static/{name}", summary="The page's script and style sheet", include_in_schema=False)
    def static(name: str):
        if name not in STATIC:
            raise HTTPException(404, f"no dashboard file {name!r} (files: {', '.join(STATIC)})")
        return Response(_static(name), media_type=STATIC[name], headers=SECURITY_HEADERS)

    @router.get("/dashboard/state", summary="Everything the page shows, as one JSON object",
                description="`layout` (rooms, furniture, zones, cameras), `alarms`, `health` and per room the people "
                            "with their samples `[t, x, y, z]` of the last minute. No image, ever.")
    def state():
        return dash.snapshot()

    @router.get("/events", summary="Live updates (server-sent events)", response_class=StreamingResponse,
                description="Events `layout`, `alarms`, `health`, `room` (JSON in `data`); at most "
                            f"{dash.rate_hz:g} updates per second per room.")
    async def events(request: Request):
        shutting_down = _shutdown_probe(request)

        async def stream():
            seen = Seen()
            dash.clients += 1
            try:
                yield f"retry: 1000\n\n{sse('layout', dash.layout)}"
                start = last = time.monotonic()
                while not dash.stopping.is_set() and not shutting_down():
                    chunks = []
                    for name, data in dash.changes(seen):
                        try:
                            chunks.append(sse(name, data))
                        except (TypeError, ValueError) as exc:  # a value JSON cannot carry: skip it, say so
                            dash.skipped[f"{name}: not JSON ({str(exc)[:60]})"] += 1
                    now = time.monotonic()
                    if chunks:
                        dash.events_sent += len(chunks)
                        last = now
                        yield "".join(chunks)
                    elif now - last >= keepalive_s:
                        last = now
                        yield ": keepalive\n\n"
                    if now - start >= max_stream_s:
                        return
                    await asyncio.sleep(period)
            finally:
                dash.clients -= 1

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    return router
