"""The MMS picture: a drawn top-down map of the room with the person's position.

Drawn from the site configuration (room outline, zones) and the alarm's coordinates only; no
camera image is involved, so nothing of what the cameras saw can be in it.
"""
from __future__ import annotations

import cv2
import numpy as np

from services.common.config.site import Room

SIZE_PX = 480
MARGIN_PX = 24
_REST, _RISKY, _WALL, _PERSON, _TEXT = (120, 200, 120), (60, 150, 250), (60, 60, 60), (40, 40, 220), (30, 30, 30)
_ZONE = {"rest": _REST, "risky": _RISKY, "door": (200, 200, 200)}


def draw_map(room: Room, x: float | None, y: float | None) -> bytes:
    """PNG bytes: the room seen from above (x to the right, y up), a red dot at (x, y)."""
    (x0, y0, _), (x1, y1, _) = room.bounds.min, room.bounds.max
    scale = (SIZE_PX - 2 * MARGIN_PX) / max(x1 - x0, y1 - y0)
    w, h = int((x1 - x0) * scale) + 2 * MARGIN_PX, int((y1 - y0) * scale) + 2 * MARGIN_PX + 20
    img = np.full((h, w, 3), 255, np.uint8)

    def px(px_x: float, px_y: float) -> tuple[int, int]:  # room metres -> image pixels (y flipped)
        return int(round(MARGIN_PX + (px_x - x0) * scale)), int(round(h - 20 - MARGIN_PX - (px_y - y0) * scale))

    for zone in room.zones:
        cv2.rectangle(img, px(zone.min[0], zone.max[1]), px(zone.max[0], zone.min[1]), _ZONE[zone.kind], -1)
        tx, ty = px(zone.min[0], zone.max[1])
        cv2.putText(img, zone.id, (tx + 3, ty + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, _TEXT, 1, cv2.LINE_AA)
    cv2.rectangle(img, px(x0, y1), px(x1, y0), _WALL, 3)
    if x is not None and y is not None:
        cx, cy = px(min(max(x, x0), x1), min(max(y, y0), y1))
        cv2.circle(img, (cx, cy), 12, _PERSON, -1, cv2.LINE_AA)
        cv2.circle(img, (cx, cy), 18, _PERSON, 2, cv2.LINE_AA)
    cv2.putText(img, room.name or room.id, (MARGIN_PX, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.55, _TEXT, 1, cv2.LINE_AA)
    ok, png = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - OpenCV always encodes a plain BGR image
        raise RuntimeError("PNG encoding failed")
    return png.tobytes()
