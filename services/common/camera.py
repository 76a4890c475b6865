"""Pinhole camera model shared by every service (OpenCV conventions).

World frame: metres, right-handed, z up, floor at z = 0.  Extrinsics map
world to camera: ``x_cam = R @ x_world + t`` with ``R = Rodrigues(rvec)``.
Distortion uses OpenCV's order ``(k1, k2, p1, p2[, k3])``.

Projection is vectorised in numpy (the tracker projects tens of thousands of
points per iteration) and agrees with ``cv2.projectPoints``; back-projection
uses ``cv2.undistortPoints``.  Calibration files are OpenCV ``FileStorage``
documents (YAML or JSON) readable by any OpenCV user without this code.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np


class CalibrationError(ValueError):
    """A calibration is malformed or a calibration file cannot be read."""


@dataclass(frozen=True)
class Projection:
    """Result of projecting N world points.

    uv: (N, 2) float pixel coordinates (x right, y down).
    in_front: (N,) bool, point has positive depth in the camera frame.
    in_image: (N,) bool, in front and inside the image bounds.
    depth: (N,) float, z in the camera frame (metres).
    """

    uv: np.ndarray
    in_front: np.ndarray
    in_image: np.ndarray
    depth: np.ndarray


@dataclass(frozen=True)
class Camera:
    """Intrinsics K (3x3), distortion, extrinsics rvec/tvec, image size."""

    K: np.ndarray
    dist: np.ndarray
    rvec: np.ndarray
    tvec: np.ndarray
    width: int
    height: int
    R: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        if K.shape != (3, 3):
            raise CalibrationError(f"K: expected a 3x3 matrix, got shape {K.shape}")
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if dist.size not in (0, 4, 5, 8, 12, 14):
            raise CalibrationError(f"dist: expected 0, 4, 5, 8, 12 or 14 coefficients, got {dist.size}")
        rvec = np.asarray(self.rvec, dtype=np.float64).reshape(-1)
        tvec = np.asarray(self.tvec, dtype=np.float64).reshape(-1)
        if rvec.size != 3:
            raise CalibrationError(f"rvec: expected 3 values, got {rvec.size}")
        if tvec.size != 3:
            raise CalibrationError(f"tvec: expected 3 values, got {tvec.size}")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CalibrationError(f"image size: expected positive width and height, got {self.width}x{self.height}")
        for name, value in (("K", K), ("dist", dist), ("rvec", rvec), ("tvec", tvec)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        R = cv2.Rodrigues(rvec)[0]
        R.setflags(write=False)
        object.__setattr__(self, "R", R)

    # ------------------------------------------------------------------ build
    @classmethod
    def look_at(
        cls,
        position: np.ndarray,
        target: np.ndarray,
        width: int,
        height: int,
        hfov_deg: float = 70.0,
        dist: np.ndarray | None = None,
    ) -> "Camera":
        """A camera at ``position`` looking at ``target`` with the world z axis up in the image."""
        position = np.asarray(position, dtype=np.float64)
        forward = np.asarray(target, dtype=np.float64) - position
        norm = np.linalg.norm(forward)
        if norm == 0:
            raise CalibrationError("look_at: position and target coincide")
        forward /= norm
        up = np.array([0.0, 0.0, 1.0])
        if abs(forward @ up) > 0.999:  # looking straight down or up
            up = np.array([0.0, 1.0, 0.0])
        right = np.cross(forward, up)
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])  # rows: camera x, y, z axes in world
        tvec = -R @ position
        f = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
        K = np.array([[f, 0, (width - 1) / 2.0], [0, f, (height - 1) / 2.0], [0, 0, 1]])
        return cls(K, np.zeros(5) if dist is None else dist, cv2.Rodrigues(R)[0].ravel(), tvec, width, height)

    def scaled(self, width: int, height: int) -> "Camera":
        """The same camera seen at another resolution (intrinsics scaled)."""
        sx, sy = width / self.width, height / self.height
        S = np.diag([sx, sy, 1.0])
        K = S @ self.K
        # pixel centres: u' + 0.5 = sx (u + 0.5)
        K[0, 2] += 0.5 * sx - 0.5
        K[1, 2] += 0.5 * sy - 0.5
        return Camera(K, self.dist, self.rvec, self.tvec, width, height)

    # -------------------------------------------------------------- geometry
    @property
    def center(self) -> np.ndarray:
        """Optical centre in world coordinates."""
        return -self.R.T @ self.tvec

    def project(self, points: np.ndarray) -> Projection:
        """Project (N, 3) world points to pixels; same result as ``cv2.projectPoints``."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cam = pts @ self.R.T + self.tvec
        z = cam[:, 2]
        in_front = z > 1e-6
        safe_z = np.where(in_front, z, 1.0)
        x = cam[:, 0] / safe_z
        y = cam[:, 1] / safe_z
        if self.dist.size and np.any(self.dist):
            x, y = self._distort(x, y)
        K = self.K
        u = K[0, 0] * x + K[0, 1] * y + K[0, 2]
        v = K[1, 1] * y + K[1, 2]
        uv = np.stack([u, v], axis=1)
        in_image = in_front & (u >= -0.5) & (v >= -0.5) & (u < self.width - 0.5) & (v < self.height - 0.5)
        return Projection(uv, in_front, in_image, z)

    def _distort(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = np.zeros(14)
        d[: self.dist.size] = self.dist
        k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = d[:12]
        r2 = x * x + y * y
        r4 = r2 * r2
        r6 = r4 * r2
        radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6)
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r4
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r4
        if self.dist.size > 12 and np.any(d[12:]):
            raise CalibrationError("tilted-sensor distortion (tauX, tauY) is not supported")
        return xd, yd

    def rays(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Back-project (N, 2) pixels to world rays: (origin (3,), unit directions (N, 3))."""
        pix = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        if self.dist.size and np.any(self.dist):
            norm = cv2.undistortPoints(pix, self.K, self.dist).reshape(-1, 2)
        else:
            Kinv = np.linalg.inv(self.K)
            p = pix.reshape(-1, 2)
            norm = (np.column_stack([p, np.ones(len(p))]) @ Kinv.T)[:, :2]
        d_cam = np.column_stack([norm, np.ones(len(norm))])
        d_world = d_cam @ self.R  # R.T @ d for each row
        d_world /= np.linalg.norm(d_world, axis=1, keepdims=True)
        return self.center, d_world

    # ------------------------------------------------------------------- I/O
    def to_dict(self) -> dict:
        return {
            "image_width": self.width,
            "image_height": self.height,
            "camera_matrix": self.K.tolist(),
            "distortion_coefficients": self.dist.tolist(),
            "rvec": self.rvec.tolist(),
            "tvec": self.tvec.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        try:
            return cls(
                np.asarray(d["camera_matrix"], dtype=np.float64),
                np.asarray(d.get("distortion_coefficients", []), dtype=np.float64),
                np.asarray(d["rvec"], dtype=np.float64),
                np.asarray(d["tvec"], dtype=np.float64),
                int(d["image_width"]),
                int(d["image_height"]),
            )
        except KeyError as exc:
            raise CalibrationError(f"missing field {exc.args[0]!r}") from None

    def save(self, path: str | Path) -> None:
        """Write an OpenCV FileStorage file (``.yaml``/``.yml`` or ``.json`` by extension)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        try:
            fs.write("image_width", self.width)
            fs.write("image_height", self.height)
            fs.write("camera_matrix", self.K)
            fs.write("distortion_coefficients", self.dist.reshape(-1, 1))
            fs.write("rvec", self.rvec.reshape(3, 1))
            fs.write("tvec", self.tvec.reshape(3, 1))
        finally:
            fs.release()

    @classmethod
    def load(cls, path: str | Path) -> "Camera":
        """Read an OpenCV FileStorage calibration file (YAML or JSON)."""
        path = Path(path)
        if not path.is_file():
            raise CalibrationError(f"calibration file not found: {path}")
        try:
            fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        except cv2.error as exc:
            raise CalibrationError(f"{path}: not an OpenCV FileStorage file ({exc.msg.strip()})") from None
        try:
            if not fs.isOpened():
                raise CalibrationError(f"{path}: cannot be opened as an OpenCV FileStorage file")

            def node(name: str, required: bool = True):
                n = fs.getNode(name)
                if n.empty() or n.isNone():
                    if required:
                        raise CalibrationError(f"{path}: missing field {name!r}")
                    return None
                return n

            def mat(name: str, required: bool = True) -> np.ndarray | None:
                n = node(name, required)
                if n is None:
                    return None
                m = n.mat()
                if m is None:  # written as a plain sequence
                    m = np.array([n.at(i).real() for i in range(n.size())])
                return np.asarray(m, dtype=np.float64)

            dist = mat("distortion_coefficients", required=False)
            return cls(
                mat("camera_matrix"),
                np.zeros(0) if dist is None else dist,
                mat("rvec"),
                mat("tvec"),
                int(node("image_width").real()),
                int(node("image_height").real()),
            )
        finally:
            fs.release()
