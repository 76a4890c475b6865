"""The static part of the dashboard: each room's outline, furniture, zones and cameras, from the site file."""
from __future__ import annotations

import logging
from typing import Any

import numpy as np

from services.common.camera import CalibrationError
from services.common.config.site import Room, Site

log = logging.getLogger(__name__)


def _camera(site: Site, room: Room, camera_id: str) -> dict[str, Any]:
    """Where a camera hangs and which way it looks on the floor plan (None where its calibration cannot be read)."""
    out: dict[str, Any] = {"id": camera_id, "position": None, "direction": None}
    try:
        cam = site.camera_model(room.id, camera_id)
    except (CalibrationError, OSError, ValueError) as exc:
        log.warning("dashboard: camera %s/%s has no usable calibration for the map: %s", room.id, camera_id, exc)
        return out
    axis = cam.R.T @ np.array([0.0, 0.0, 1.0])  # optical axis in the room frame
    flat = np.hypot(axis[0], axis[1])
    out["position"] = [round(float(v), 3) for v in cam.center]
    out["direction"] = [round(float(axis[0] / flat), 3), round(float(axis[1] / flat), 3)] if flat > 1e-6 else None
    return out


def room_layout(site: Site, room: Room) -> dict[str, Any]:
    return {
        "id": room.id,
        "name": room.name or room.id,
        "bounds": {"min": list(room.bounds.min), "max": list(room.bounds.max)},
        "floor_height_m": site.floor_height(room.id),
        "zones": [{"id": z.id, "kind": z.kind, "min": list(z.min), "max": list(z.max), "active": z.active} for z in room.zones],
        "furniture": [{"id": f.id, "kind": f.kind, "min": list(f.min), "max": list(f.max)} for f in room.furniture],
        "cameras": [_camera(site, room, c.id) for c in room.cameras],
    }


def site_layout(site: Site, trail_s: float, height_s: float) -> dict[str, Any]:
    return {"site": site.site, "trail_s": trail_s, "height_s": height_s, "rooms": [room_layout(site, r) for r in site.rooms]}
