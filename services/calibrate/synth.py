"""Synthetic calibration captures: a board or floor markers seen by a known camera.

Every output pixel's ray (through its undistorted normalised coordinates, so lens distortion is
honoured) is intersected with the plane of a printed texture (board, marker sheets on the floor) and the texture sampled
there, ``supersample`` x ``supersample`` rays per pixel averaged (anti-aliasing); then a little
blur and sensor noise.  Floor markers can be laid into a simulator room (``services.sim``): the
room's static render is the background and a marker pixel shows only where the floor is the
visible surface (furniture occludes markers).  Tests and docs/CALIBRATION.md use these as the
"installer's captures" of a camera whose calibration is known exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..common.camera import Camera
from .boards import Board
from .markers import MarkerSet


@dataclass(frozen=True)
class PlanarTexture:
    """A grey texture on a plane: texture pixel (col, row) centre = origin + ((col + 0.5), (row + 0.5)) / ppm
    in plane coordinates (x, y); plane point (x, y, 0) is world ``R @ (x, y, 0) + t``."""

    image: np.ndarray  # (h, w) uint8
    ppm: float
    origin: np.ndarray  # (2,) plane coordinates of the image's top-left corner
    R: np.ndarray  # (3, 3) plane -> world rotation
    t: np.ndarray  # (3,) plane origin in world


_GRIDS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _normalized(cam: Camera, box: tuple[int, int, int, int], s: int) -> tuple[np.ndarray, np.ndarray]:
    """Undistorted normalised image coordinates (x, y), each (rows, cols) float32, of the sub-pixel
    samples in a supersampled pixel box.  With lens distortion they come from ``cv2.undistortPoints``
    over the whole image once per camera (cached): slow, but a test renders many views of one camera."""
    r0, r1, c0, c1 = box
    u = ((np.arange(c0, c1) + 0.5) / s - 0.5).astype(np.float64)
    v = ((np.arange(r0, r1) + 0.5) / s - 0.5).astype(np.float64)
    K = cam.K
    if not (cam.dist.size and np.any(cam.dist)):
        y = ((v - K[1, 2]) / K[1, 1])[:, None]
        x = (u[None, :] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        return x.astype(np.float32), np.broadcast_to(y, x.shape).astype(np.float32)
    key = (K.tobytes(), cam.dist.tobytes(), cam.width, cam.height, s)
    if key not in _GRIDS:
        H, W = cam.height * s, cam.width * s
        uu, vv = np.meshgrid((np.arange(W) + 0.5) / s - 0.5, (np.arange(H) + 0.5) / s - 0.5)
        n = cv2.undistortPoints(np.stack([uu, vv], axis=-1).reshape(-1, 1, 2), K, cam.dist).reshape(H, W, 2)
        if len(_GRIDS) >= 2:
            _GRIDS.pop(next(iter(_GRIDS)))
        _GRIDS[key] = (n[..., 0].astype(np.float32), n[..., 1].astype(np.float32))
    gx, gy = _GRIDS[key]
    return gx[r0:r1, c0:c1], gy[r0:r1, c0:c1]


def _image_box(cam: Camera, tex: PlanarTexture, s: int) -> tuple[int, int, int, int] | None:
    """Supersampled pixel box (r0, r1, c0, c1) that holds the texture's image (its outline sampled densely)."""
    h, w = tex.image.shape
    edge = np.linspace(0.0, 1.0, 33)
    xs = np.concatenate([edge * w, np.full_like(edge, w), edge[::-1] * w, np.zeros_like(edge)])
    ys = np.concatenate([np.zeros_like(edge), edge * h, np.full_like(edge, h), edge[::-1] * h])
    plane = np.column_stack([tex.origin[0] + xs / tex.ppm, tex.origin[1] + ys / tex.ppm, np.zeros_like(xs)])
    proj = cam.project(plane @ tex.R.T + tex.t)
    if not proj.in_front.any():
        return None
    if not proj.in_front.all():  # the plane passes behind the camera: search the whole image
        return 0, cam.height * s, 0, cam.width * s
    uv = proj.uv
    c0 = int(np.clip(np.floor((uv[:, 0].min() - 3) * s), 0, cam.width * s))
    c1 = int(np.clip(np.ceil((uv[:, 0].max() + 4) * s), 0, cam.width * s))
    r0 = int(np.clip(np.floor((uv[:, 1].min() - 3) * s), 0, cam.height * s))
    r1 = int(np.clip(np.ceil((uv[:, 1].max() + 4) * s), 0, cam.height * s))
    return (r0, r1, c0, c1) if r1 > r0 and c1 > c0 else None


def render_textures(cam: Camera, textures: list[PlanarTexture], background: np.ndarray | float = 128.0,
                    background_depth: np.ndarray | None = None, supersample: int = 2, blur: float = 0.6,
                    noise: float = 2.0, seed: int = 0) -> np.ndarray:
    """A grey uint8 image (cam.height, cam.width) of the textures over a background.

    background: a grey level or an (H, W) image; background_depth: camera-z (H, W) of the background
    surface, textures behind it (deeper by more than 1 cm) are hidden.  Works in the camera frame:
    the ray of normalised point (x, y) is s (x, y, 1), so s is the camera z of the hit."""
    s = supersample
    H, W = cam.height * s, cam.width * s
    if np.isscalar(background):
        out = np.full((H, W), float(background), np.float32)
    else:
        out = np.repeat(np.repeat(np.asarray(background, np.float32), s, axis=0), s, axis=1)
    limit = None
    if background_depth is not None:
        limit = np.repeat(np.repeat(np.asarray(background_depth, np.float32), s, axis=0), s, axis=1) + 0.01
    best = np.full((H, W), np.inf, np.float32)
    for tex in textures:
        box = _image_box(cam, tex, s)
        if box is None:
            continue
        r0, r1, c0, c1 = box
        x, y = _normalized(cam, box, s)
        Rc = cam.R @ tex.R  # plane -> camera
        tc = cam.R @ tex.t + cam.tvec  # plane origin in the camera frame
        n = Rc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.float32(n @ tc) / (np.float32(n[0]) * x + np.float32(n[1]) * y + np.float32(n[2]))
        hit = np.isfinite(z) & (z > 0)
        z = np.where(hit, z, np.float32(0))
        M, m = Rc.T.astype(np.float32), (Rc.T @ tc).astype(np.float32)  # local = M (z (x, y, 1)) - M tc
        lx = z * (M[0, 0] * x + M[0, 1] * y + M[0, 2]) - m[0]
        ly = z * (M[1, 0] * x + M[1, 1] * y + M[1, 2]) - m[1]
        col = (lx - np.float32(tex.origin[0])) * np.float32(tex.ppm) - np.float32(0.5)
        row = (ly - np.float32(tex.origin[1])) * np.float32(tex.ppm) - np.float32(0.5)
        h, w = tex.image.shape
        inside = hit & (col >= -0.5) & (row >= -0.5) & (col <= w - 0.5) & (row <= h - 0.5) & (z < best[r0:r1, c0:c1])
        if limit is not None:
            inside &= z < limit[r0:r1, c0:c1]
        if not inside.any():
            continue
        sampled = cv2.remap(tex.image.astype(np.float32), col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        out[r0:r1, c0:c1][inside] = sampled[inside]
        best[r0:r1, c0:c1][inside] = z[inside]
    img = cv2.resize(out, (cam.width, cam.height), interpolation=cv2.INTER_AREA) if s > 1 else out
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if noise > 0:
        img = img + np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------- boards
def board_texture(board: Board, R: np.ndarray, t: np.ndarray, px_per_square: int = 48) -> PlanarTexture:
    img, ppm, origin = board.texture(px_per_square)
    return PlanarTexture(img, ppm, origin, np.asarray(R, float), np.asarray(t, float))


def board_poses(cam: Camera, board: Board, n: int, seed: int = 0, fill: tuple[float, float] = (0.35, 0.7),
                max_tilt_deg: float = 35.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """n board poses (R, t: board -> world) in front of ``cam`` spread over the image: the board's
    width covers ``fill`` of the image width, tilted up to ``max_tilt_deg``, every corner in view."""
    rng = np.random.default_rng(seed)
    lo, hi = board.extent()
    corners = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]])
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0])
    f = cam.K[0, 0]
    Rc, cc = cam.R, cam.center
    poses = []
    grid = [(gx, gy) for gy in (0.25, 0.5, 0.75) for gx in (0.2, 0.5, 0.8)]
    tries = 0
    while len(poses) < n:
        tries += 1
        if tries > 200 * n:
            raise RuntimeError("could not place the board in view; is it too large for this camera?")
        gx, gy = grid[len(poses) % len(grid)]
        u = cam.width * (gx + rng.uniform(-0.08, 0.08))
        v = cam.height * (gy + rng.uniform(-0.08, 0.08))
        width_px = cam.width * rng.uniform(*fill)
        depth = f * (hi[0] - lo[0]) / width_px
        # tilted about an axis in the board plane, turned in the plane: board axes in the camera frame
        tilt = np.radians(rng.uniform(0.4, 1.0) * max_tilt_deg)
        axis = rng.uniform(0, 2 * np.pi)
        spin = np.radians(rng.uniform(-20, 20))
        R_cam = cv2.Rodrigues(tilt * np.array([np.cos(axis), np.sin(axis), 0.0]))[0] @ cv2.Rodrigues(np.array([0.0, 0.0, spin]))[0]
        ray = np.linalg.solve(cam.K, [u, v, 1.0])
        t_cam = ray / ray[2] * depth - R_cam @ centre
        R = Rc.T @ R_cam
        t = Rc.T @ t_cam + cc
        world = corners @ R.T + t
        proj = cam.project(world)
        margin = 0.03 * cam.width
        uv = proj.uv
        if not proj.in_front.all() or (uv < margin).any() or (uv[:, 0] > cam.width - margin).any() or (uv[:, 1] > cam.height - margin).any():
            continue
        poses.append((R, t))
    return poses


def board_views(cam: Camera, board: Board, n: int, seed: int = 0, background: float = 150.0,
                fill: tuple[float, float] = (0.35, 0.7), max_tilt_deg: float = 35.0, **render) -> list[np.ndarray]:
    """n grey images of the board held in front of ``cam`` (see ``board_poses``); ``render``: options
    of ``render_textures`` (supersample, blur, noise)."""
    poses = board_poses(cam, board, n, seed, fill=fill, max_tilt_deg=max_tilt_deg)
    return [render_textures(cam, [board_texture(board, R, t)], background=background, seed=seed * 1000 + i, **render)
            for i, (R, t) in enumerate(poses)]


# ---------------------------------------------------------------------------- floor markers
def marker_textures(markers: MarkerSet, px_per_m: float = 600.0, sheet: float = 1.5) -> list[PlanarTexture]:
    """Each ArUco marker of the set printed black on a white sheet (``sheet`` times the marker side),
    lying where the set says it is (render with the true positions, calibrate with a set that has a
    measurement error to test the report)."""
    out = []
    d = markers.aruco
    if d is None:
        return out
    from .boards import aruco_dictionary

    dictionary = aruco_dictionary(d.dictionary)
    for m in d.markers:
        size = m.size or d.size
        cells = round(size * px_per_m)
        img = cv2.aruco.generateImageMarker(dictionary, m.id, cells, borderBits=1)
        pad = round((sheet - 1) / 2 * cells)
        img = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
        R, t = m.frame()
        # marker image row axis points down the printed page: plane y = -row
        flip = np.diag([1.0, -1.0, -1.0])
        half = size / 2 + pad / px_per_m
        out.append(PlanarTexture(img, cells / size, np.array([-half, -half]), R @ flip, t + 1e-4 * R[:, 2]))
    return out


def floor_view(cam: Camera, markers: MarkerSet, scenario=None, seed: int = 0, supersample: int = 2,
               noise: float = 2.0, blur: float = 0.6) -> np.ndarray:
    """A grey image of the markers on the floor seen by ``cam``; with a simulator ``scenario`` the
    room (walls, floor, furniture) is the background and occludes markers."""
    bg, depth = 110.0, None
    if scenario is not None:
        from ..sim.room import CameraRays, render_static

        static = render_static(cam, CameraRays.of(cam), scenario.room, scenario.lighting)
        bg = cv2.cvtColor(np.clip(static.radiance * 255.0, 0, 255).astype(np.uint8), cv2.COLOR_BGR2GRAY)
        depth = static.depth
    return render_textures(cam, marker_textures(markers), background=bg, background_depth=depth,
                           supersample=supersample, blur=blur, noise=noise, seed=seed)
