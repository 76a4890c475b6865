"""The static room seen by one camera: walls, floor, ceiling, doors and furniture, rendered once.

Every pixel's ray (from ``Camera.rays``, so distortion is honoured) is intersected with the
room box from inside (the nearest exit plane is the wall, floor or ceiling it sees), with the
door openings (a dim corridor behind them, so a person in the doorway is visible) and with the
furniture boxes (slab test).  The result is a radiance image at light level 1 (albedo times
shading), a per-pixel depth (camera z, metres) and the unit ray directions reused every frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.common.camera import Camera

from .scenario import Furniture, Lighting, RoomSpec

_CORNERS = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], dtype=np.float64)
CORRIDOR_DEPTH = 1.5  # metres behind an open door
FURNITURE_COLOURS = {"sofa": (120, 60, 50), "bed": (200, 195, 215), "table": (140, 100, 60), "chair": (110, 80, 50),
                     "wardrobe": (170, 140, 100), "cabinet": (160, 150, 140), "box": (150, 150, 150)}


@dataclass(frozen=True)
class Box:
    lo: np.ndarray
    hi: np.ndarray
    albedo: np.ndarray  # (3,) RGB 0-1


@dataclass(frozen=True)
class CameraRays:
    """Per-pixel unit ray directions (H, W, 3) in the room frame, and camera-z per metre along the ray."""

    origin: np.ndarray
    dirs: np.ndarray
    zscale: np.ndarray

    @classmethod
    def of(cls, cam: Camera) -> "CameraRays":
        v, u = np.mgrid[0:cam.height, 0:cam.width]
        origin, d = cam.rays(np.column_stack([u.ravel(), v.ravel()]).astype(np.float64))
        dirs = d.reshape(cam.height, cam.width, 3)
        # float32: half the memory traffic per frame, ample precision at room scale
        return cls(origin, dirs.astype(np.float32), (dirs @ cam.R[2]).astype(np.float32))


@dataclass(frozen=True)
class StaticScene:
    radiance: np.ndarray  # (H, W, 3) float32, BGR at light level 1
    depth: np.ndarray  # (H, W) float32 camera z


def image_boxes(cam: Camera, a: np.ndarray, b: np.ndarray, r: np.ndarray, margin: int = 2) -> np.ndarray:
    """Pixel boxes (N, 4) u0, v0, u1, v1 (exclusive ends) covering each capsule (or box a-b when r = 0).

    Without lens distortion a capsule's image lies within the union of its end spheres' images; a
    sphere at camera-frame position p (depth z) projects into an ellipse whose major semi-axis is
    f r |p| / (z^2 - r^2).  With distortion (or r = 0: boxes), the projected corners of the
    capsule's 3D bounding box are used instead.
    """
    n = len(a)
    if r.any() and not (cam.dist.size and np.any(cam.dist)):
        ends = np.vstack([a, b])
        proj = cam.project(ends)
        z = proj.depth
        rr = np.concatenate([r, r])
        dist = np.linalg.norm(ends @ cam.R.T + cam.tvec, axis=1)
        ok = z > rr * 1.05
        f = max(cam.K[0, 0], cam.K[1, 1])
        rad = np.where(ok, f * rr * dist / np.maximum(z * z - rr * rr, 1e-9), 0.0) + margin
        lo, hi = proj.uv - rad[:, None], proj.uv + rad[:, None]
        u0 = np.minimum(lo[:n, 0], lo[n:, 0])
        v0 = np.minimum(lo[:n, 1], lo[n:, 1])
        u1 = np.maximum(hi[:n, 0], hi[n:, 0]) + 1
        v1 = np.maximum(hi[:n, 1], hi[n:, 1]) + 1
        front = (ok[:n] & ok[n:])[:, None]
        any_front = (ok[:n] | ok[n:])[:, None]
    else:
        lo3 = np.minimum(a, b) - r[:, None]
        hi3 = np.maximum(a, b) + r[:, None]
        corners = lo3[:, None] + (hi3 - lo3)[:, None] * _CORNERS  # (N, 8, 3)
        proj = cam.project(corners.reshape(-1, 3))
        uv = proj.uv.reshape(-1, 8, 2)
        ok = proj.in_front.reshape(-1, 8)
        u0, v0 = uv[..., 0].min(1) - margin, uv[..., 1].min(1) - margin
        u1, v1 = uv[..., 0].max(1) + margin + 1, uv[..., 1].max(1) + margin + 1
        front, any_front = ok.all(1)[:, None], ok.any(1)[:, None]
    boxes = np.stack([np.floor(u0), np.floor(v0), np.ceil(u1), np.ceil(v1)], axis=1)
    boxes = np.where(front, boxes, np.where(any_front, [0, 0, cam.width, cam.height], 0))
    boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0, cam.width)
    boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0, cam.height)
    return boxes.astype(np.int64)


def furniture_boxes(f: Furniture) -> list[Box]:
    """A piece of furniture as boxes: tables get a top and four legs, sofas and chairs a backrest."""
    rgb = np.array(f.colour or FURNITURE_COLOURS[f.kind], dtype=np.float64) / 255.0
    lo, hi = np.array(f.min, float), np.array(f.max, float)
    if f.kind == "table":
        top = Box(np.array([lo[0], lo[1], hi[2] - 0.04]), hi, rgb)
        leg = 0.05
        legs = [Box(np.array([x, y, lo[2]]), np.array([x + leg, y + leg, hi[2] - 0.04]), rgb * 0.8)
                for x in (lo[0] + 0.03, hi[0] - 0.03 - leg) for y in (lo[1] + 0.03, hi[1] - 0.03 - leg)]
        return [top, *legs]
    boxes = [Box(lo, hi, rgb)]
    if f.back is not None and f.kind in ("sofa", "chair"):
        t = min(0.2, 0.3 * (hi - lo)[:2].min())
        blo, bhi = lo.copy(), hi.copy()
        bhi[2] = hi[2] + f.back_height
        axis, at_max = {"north": (1, True), "south": (1, False), "east": (0, True), "west": (0, False)}[f.back]
        if at_max:
            blo[axis] = hi[axis] - t
        else:
            bhi[axis] = lo[axis] + t
        boxes.append(Box(blo, bhi, rgb * 0.9))
    return boxes


def shade(normals: np.ndarray, lighting: Lighting) -> np.ndarray:
    """Half-Lambert shading: ambient share plus the key light, never fully black."""
    to_light = -np.asarray(lighting.direction, dtype=np.float64)
    to_light /= np.linalg.norm(to_light)
    k = lighting.diffuse
    return (1.0 - k) + k * (0.5 + 0.5 * (normals @ to_light))


def _hash(i: np.ndarray) -> np.ndarray:
    """Deterministic pseudo-random value in [0, 1) per integer cell."""
    x = np.sin(i.astype(np.float64) * 12.9898 + 78.233) * 43758.5453
    return x - np.floor(x)


def _floor_texture(x: np.ndarray, y: np.ndarray, room: RoomSpec) -> np.ndarray:
    base = np.array(room.floor.colour, dtype=np.float64) / 255.0
    if room.floor.texture == "planks":
        row = np.floor(y / 0.14)
        seg = np.floor((x + row * 0.37) / 1.2)
        f = 0.85 + 0.3 * _hash(row * 31 + seg) + 0.04 * np.sin(x * 37 + row)
        gap = (np.abs(y / 0.14 - np.round(y / 0.14)) < 0.04) | (np.abs((x + row * 0.37) / 1.2 - np.round((x + row * 0.37) / 1.2)) < 0.005)
        f = np.where(gap, 0.55, f)
    elif room.floor.texture == "tiles":
        i, j = np.floor(x / 0.4), np.floor(y / 0.4)
        f = 0.9 + 0.15 * _hash(i * 57 + j)
        grout = (np.abs(x / 0.4 - np.round(x / 0.4)) < 0.02) | (np.abs(y / 0.4 - np.round(y / 0.4)) < 0.02)
        f = np.where(grout, 1.25, f)
    else:  # carpet: fine speckle
        f = 0.9 + 0.2 * _hash(np.floor(x / 0.01) * 1013 + np.floor(y / 0.01))
    return f[..., None] * base


def _wall_texture(along: np.ndarray, z: np.ndarray, room: RoomSpec) -> np.ndarray:
    base = np.array(room.walls, dtype=np.float64) / 255.0
    stripe = 1.0 + 0.03 * np.sign(np.sin(along * 2 * np.pi / 0.25))
    f = stripe * (1.0 - 0.06 * z / room.size[2])
    albedo = f[..., None] * base
    skirting = z < 0.09
    albedo[skirting] = np.array([0.93, 0.93, 0.9])
    return albedo


def _slab(o: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray-box intersection: entry t, exit t and the entry axis, for N rays."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (lo - o) * inv
        t2 = (hi - o) * inv
    tmin, tmax = np.minimum(t1, t2), np.maximum(t1, t2)
    tmin = np.where(np.isnan(tmin), -np.inf, tmin)
    tmax = np.where(np.isnan(tmax), np.inf, tmax)
    return tmin.max(1), tmax.min(1), tmin.argmax(1)


def render_static(cam: Camera, rays: CameraRays, room: RoomSpec, lighting: Lighting) -> StaticScene:
    o, d = rays.origin, rays.dirs.reshape(-1, 3).astype(np.float64)
    n = len(d)
    size = np.array(room.size, dtype=np.float64)
    # the room box seen from inside: the exit plane of each ray
    with np.errstate(divide="ignore", invalid="ignore"):
        t_axes = np.where(d > 0, (size - o) / d, np.where(d < 0, -o / d, np.inf))
    axis = t_axes.argmin(1)
    t = t_axes[np.arange(n), axis]
    p = o + t[:, None] * d
    normal = np.zeros((n, 3))
    normal[np.arange(n), axis] = -np.sign(d[np.arange(n), axis])
    albedo = np.empty((n, 3))
    floor = (axis == 2) & (d[:, 2] < 0)
    ceiling = (axis == 2) & (d[:, 2] >= 0)
    wall = axis < 2
    albedo[floor] = _floor_texture(p[floor, 0], p[floor, 1], room)
    albedo[ceiling] = np.array(room.ceiling) / 255.0
    along = np.where(axis == 0, p[:, 1], p[:, 0])
    albedo[wall] = _wall_texture(along[wall], p[wall, 2], room)
    # doors: an opening with a frame and a dim corridor behind it
    for door in room.doors:
        ax = 1 if door.wall in ("north", "south") else 0
        plane_at_max = door.wall in ("north", "east")
        on_wall = wall & (axis == ax) & ((d[:, ax] > 0) == plane_at_max)
        u = p[:, 0] if ax == 1 else p[:, 1]
        inside = on_wall & (np.abs(u - door.at) < door.width / 2) & (p[:, 2] < door.height)
        frame = inside & ((np.abs(u - door.at) > door.width / 2 - 0.05) | (p[:, 2] > door.height - 0.05))
        opening = inside & ~frame
        t[opening] += CORRIDOR_DEPTH / np.abs(d[opening, ax])
        albedo[frame] = np.array([0.9, 0.88, 0.85])
        depth_fade = np.clip(1.0 - 0.25 * (o + t[opening, None] * d[opening])[:, 2], 0.4, 1.0)
        albedo[opening] = np.array([0.35, 0.33, 0.3]) * depth_fade[:, None]
    # furniture
    for f in room.furniture:
        for box in furniture_boxes(f):
            (u0, v0, u1, v1), = image_boxes(cam, box.lo[None], box.hi[None], np.zeros(1))
            if u1 <= u0 or v1 <= v0:
                continue
            idx = (np.arange(v0, v1)[:, None] * cam.width + np.arange(u0, u1)).ravel()  # only the pixels that can see it
            t_in, t_out, ax = np.full(n, np.inf), np.zeros(n), np.zeros(n, dtype=np.int64)
            t_in[idx], t_out[idx], ax[idx] = _slab(o, d[idx], box.lo, box.hi)
            hit = (t_in > 0) & (t_in < t_out) & (t_in < t)
            t[hit] = t_in[hit]
            nrm = np.zeros((hit.sum(), 3))
            nrm[np.arange(len(nrm)), ax[hit]] = -np.sign(d[hit, ax[hit]])
            normal[hit] = nrm
            ph = o + t_in[hit, None] * d[hit]
            edge = np.minimum(ph - box.lo, box.hi - ph)
            edge[np.arange(len(edge)), ax[hit]] = np.inf  # distance to the face's own edges only
            albedo[hit] = box.albedo * np.where(edge.min(1) < 0.02, 0.7, 1.0)[:, None]
    radiance = (albedo * shade(normal, lighting)[:, None])[:, ::-1]  # RGB -> BGR, OpenCV's order
    depth = t * rays.zscale.reshape(-1)
    return StaticScene(radiance.reshape(cam.height, cam.width, 3).astype(np.float32), depth.reshape(cam.height, cam.width).astype(np.float32))
