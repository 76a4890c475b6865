"""The live dashboard, served by the alarm service: rooms, people, heights, alarms, health. No images.

- :mod:`.view`: the pure core (what the page shows, what changed since a client's last look);
- :mod:`.layout`: room outlines, furniture, zones and cameras from the site file;
- :mod:`.hub`: the bus side (subscriptions -> view, under a lock);
- :mod:`.routes`: the page, its static files, ``/dashboard/state`` and the SSE stream ``/events``;
- ``static/``: the page itself (vanilla JS, SVG map, canvas charts; no build step, no CDN).
"""
from __future__ import annotations

import time
from typing import Callable

from fastapi import FastAPI

from .hub import Dashboard
from .routes import dashboard_routes

__all__ = ["Dashboard", "dashboard_routes", "mount"]


def mount(service, app: FastAPI, alarm_seed: Callable[[], list[dict]] | None = None, **kw) -> Dashboard:
    """Serve the dashboard from ``service`` (a :class:`services.common.service.Service`) on ``app``.

    Call its ``subscribe()`` from the service's ``on_bus_open``.
    """
    dash = Dashboard(service.site, service.bus, clock=getattr(service, "clock", time.time),
                     alarm_seed=alarm_seed, stopping=service.stopping, **kw)
    app.include_router(dashboard_routes(dash))
    return dash
