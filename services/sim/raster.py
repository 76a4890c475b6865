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


def _sphere_t(rd_oc: np.ndarray, oc_oc: float, r: float) -> np.ndarray:
    h = rd_oc * rd_oc - (oc_oc - r * r)
    with np.errstate(invalid="ignore"):
        t = -rd_oc - np.sqrt(h)
    return np.where(h >= 0, t, np.inf)


def capsule_hits(o: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """First hit distance t (inf if missed) and unit normals for rays o + t d, d (..., 3)."""
    ba, oa = b - a, o - a
    baba, baoa, oaoa = ba @ ba, ba @ oa, oa @ oa
    rd_ba, rd_oa = d @ ba, d @ oa
    t = _sphere_t(rd_oa, oaoa, r)
    if baba > 1e-12:
        t = np.minimum(t, _sphere_t(rd_oa - rd_ba, (oa - ba) @ (oa - ba), r))
        A = baba - rd_ba * rd_ba
        B = baba * rd_oa - baoa * rd_ba
        C = baba * oaoa - baoa * baoa - r * r * baba
        h = B * B - A * C
        with np.errstate(invalid="ignore", divide="ignore"):
            tc = (-B - np.sqrt(h)) / A
        y = baoa + tc * rd_ba
        t = np.where((h >= 0) & (A > 1e-12) & (y > 0) & (y < baba) & (tc < t), tc, t)
    t = np.where(t > 0, t, np.inf)
    finite = np.where(np.isfinite(t), t, 0.0)
    p = o + finite[..., None] * d
    s = np.clip(((p - a) @ ba) / baba, 0.0, 1.0) if baba > 1e-12 else np.zeros(t.shape)
    n = (p - (a + s[..., None] * ba)) / r
    return t, n


def draw_capsules(buf: FrameBuffers, cam: Camera, rays: CameraRays, a: np.ndarray, b: np.ndarray, r: np.ndarray,
                  albedo: np.ndarray, label: int, to_light: np.ndarray, diffuse: float) -> None:
    """Draw one person's capsules (N of them, RGB albedo (N, 3) 0-1) into the buffers with a z-test."""
    own = np.zeros(buf.labels.shape, dtype=bool)
    for i, (u0, v0, u1, v1) in enumerate(image_boxes(cam, a, b, r)):
        if u1 <= u0 or v1 <= v0:
            continue
        d = rays.dirs[v0:v1, u0:u1]
        t, n = capsule_hits(rays.origin, d, a[i], b[i], float(r[i]))
        hit = np.isfinite(t)
        if not hit.any():
            continue
        own[v0:v1, u0:u1] |= hit
        z = t * rays.zscale[v0:v1, u0:u1]
        depth = buf.depth[v0:v1, u0:u1]
        near = hit & (z < depth)
        depth[near] = z[near]
        buf.labels[v0:v1, u0:u1][near] = label
        shading = (1.0 - diffuse) + diffuse * (0.5 + 0.5 * (n[near] @ to_light))
        buf.radiance[v0:v1, u0:u1][near] = shading[:, None] * albedo[i]
    buf.own[label] = int(own.sum())
