"""Drawing people: analytic ray-capsule intersection inside each capsule's image box, z-tested.

For a capsule (segment a-b, radius r) the first hit along a ray o + t d is the nearest of the
hits on the finite cylinder and on the two end spheres (the capsule is their union).  Only the
pixels inside the projection of the capsule's bounding box are tested, so a frame costs a few
hundred small vectorised operations whatever the resolution.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.common.camera import Camera

from .room import CameraRays, image_boxes


@dataclass
class FrameBuffers:
    """What a camera sees while a frame is drawn: RGB radiance, camera-z depth and person labels."""

    radiance: np.ndarray  # (H, W, 3) float32 BGR
    depth: np.ndarray  # (H, W) float32
    labels: np.ndarray  # (H, W) int16, 0 = no person
    own: dict[int, int]  # label -> body pixels of that person ignoring everything else (its full silhouette in the image)


def capsule_hits(o: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """First hit distance t along rays o + t d (d (..., 3) unit vectors) on a capsule; inf where missed.

    The capsule lies inside the infinite cylinder of radius r about its axis, so a ray that misses
    the cylinder misses it; a cylinder hit beyond an end of the segment becomes a hit on that end's
    sphere (or a miss).
    """
    ba, oa = b - a, o - a
    baba, baoa, oaoa = float(ba @ ba), float(ba @ oa), float(oa @ oa)
    rd_oa = d @ oa.astype(d.dtype)
    if baba < 1e-12:  # a sphere
        h = rd_oa * rd_oa - (oaoa - r * r)
        t = -rd_oa - np.sqrt(np.maximum(h, 0.0))
        return np.where((h >= 0) & (t > 0), t, np.inf)
    rd_ba = d @ ba.astype(d.dtype)
    A = baba - rd_ba * rd_ba
    B = baba * rd_oa - baoa * rd_ba
    h = B * B - A * (baba * oaoa - baoa * baoa - r * r * baba)
    t = (-B - np.sqrt(np.maximum(h, 0.0))) / np.maximum(A, 1e-9)
    y = baoa + t * rd_ba
    # beyond an end: intersect that end's sphere instead
    below = y <= 0
    rd_oc = np.where(below, rd_oa, rd_oa - rd_ba)
    oc_oc = np.where(below, oaoa, oaoa - 2 * baoa + baba)  # |o - a|^2 or |o - b|^2
    hs = rd_oc * rd_oc - (oc_oc - r * r)
    ts = -rd_oc - np.sqrt(np.maximum(hs, 0.0))
    t = np.where((y > 0) & (y < baba), t, np.where(hs >= 0, ts, np.inf))
    return np.where((h >= 0) & (t > 0), t, np.inf)


def capsule_normals(p: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """Unit surface normals at points p (N, 3) on the capsule's surface."""
    ba = b - a
    baba = ba @ ba
    s = np.clip(((p - a) @ ba) / baba, 0.0, 1.0) if baba > 1e-12 else np.zeros(len(p))
    return (p - (a + s[:, None] * ba)) / r


def draw_capsules(buf: FrameBuffers, cam: Camera, rays: CameraRays, a: np.ndarray, b: np.ndarray, r: np.ndarray,
                  albedo: np.ndarray, label: int, to_light: np.ndarray, diffuse: float) -> None:
    """Draw one person's capsules (N of them, RGB albedo (N, 3) 0-1) into the buffers with a z-test."""
    own = np.zeros(buf.labels.shape, dtype=bool)
    for i, (u0, v0, u1, v1) in enumerate(image_boxes(cam, a, b, r)):
        if u1 <= u0 or v1 <= v0:
            continue
        d = rays.dirs[v0:v1, u0:u1]
        t = capsule_hits(rays.origin, d, a[i], b[i], float(r[i]))
        hit = t < np.inf
        if not hit.any():
            continue
        own[v0:v1, u0:u1] |= hit
        z = t * rays.zscale[v0:v1, u0:u1]
        depth = buf.depth[v0:v1, u0:u1]
        near = z < depth
        if not near.any():
            continue
        depth[near] = z[near]
        buf.labels[v0:v1, u0:u1][near] = label
        n = capsule_normals(rays.origin + t[near][:, None] * d[near], a[i], b[i], float(r[i]))
        shading = (1.0 - diffuse) + diffuse * (0.5 + 0.5 * (n @ to_light))
        buf.radiance[v0:v1, u0:u1][near] = shading[:, None] * albedo[i]
    buf.own[label] = int(own.sum())
