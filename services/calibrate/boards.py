"""Calibration boards: parse a spec, detect the board in an image, draw it for printing.

Specs (lengths in metres, as printed: measure a square with a ruler after printing):

- ``chessboard:COLSxROWS:SQUARE``: COLS x ROWS *inner* corners, e.g. ``chessboard:9x6:0.025``
  (10 x 7 squares of 25 mm);
- ``charuco:COLSxROWS:SQUARE:MARKER[:DICT]``: COLS x ROWS *squares*, ArUco markers of side
  MARKER in the white squares, dictionary DICT (default ``DICT_5X5_100``), e.g.
  ``charuco:11x8:0.02:0.015``.  A ChArUco board is found even when partly out of view.

Board coordinates: x along the columns, y along the rows, z = 0 on the board (OpenCV's).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import cv2
import numpy as np

from . import CalibrateError

DEFAULT_CHARUCO_DICT = "DICT_5X5_100"
DETECT_MAX_SIDE = 1280  # larger images are searched at this size, corners refined at full size
THOROUGH_MAX_SIDE = 640  # the slower adaptive-threshold search


def aruco_dictionary(name: str):
    """An OpenCV predefined ArUco dictionary by name (``DICT_4X4_50``, ``4x4_50``, ``APRILTAG_36h11`` ...)."""
    key = name.strip().upper()
    key = key if key.startswith("DICT_") else f"DICT_{key}"
    value = getattr(cv2.aruco, key, None)
    if not isinstance(value, int):
        known = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n.upper() == n)
        raise CalibrateError(f"unknown ArUco dictionary {name!r} (known: {', '.join(known)})", 2)
    return cv2.aruco.getPredefinedDictionary(value)


def dictionary_size(name: str) -> int:
    return int(aruco_dictionary(name).bytesList.shape[0])


def to_gray(image: np.ndarray) -> np.ndarray:
    return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


@dataclass(frozen=True)
class Detection:
    """Board corners found in one image: object points (N, 3) on the board, image points (N, 2)."""

    object_points: np.ndarray
    image_points: np.ndarray


@dataclass(frozen=True)
class Board:
    kind: str  # "chessboard" or "charuco"
    cols: int  # chessboard: inner corners per row; charuco: squares per row
    rows: int
    square: float
    marker: float | None = None
    dictionary: str | None = None

    @classmethod
    def parse(cls, spec: str) -> Board:
        s = spec.strip()
        m = re.fullmatch(r"chessboard:(\d+)x(\d+):([0-9.]+)", s, re.IGNORECASE)
        if m:
            cols, rows, sq = int(m[1]), int(m[2]), float(m[3])
            if cols < 3 or rows < 3:
                raise CalibrateError(f"board {spec!r}: a chessboard needs at least 3 x 3 inner corners", 2)
            board = cls("chessboard", cols, rows, sq)
        else:
            m = re.fullmatch(r"charuco:(\d+)x(\d+):([0-9.]+):([0-9.]+)(?::([A-Za-z0-9_]+))?", s, re.IGNORECASE)
            if not m:
                raise CalibrateError(f"board {spec!r}: expected chessboard:COLSxROWS:SQUARE (inner corners, metres) "
                                     f"or charuco:COLSxROWS:SQUARE:MARKER[:DICT] (squares, metres), "
                                     f"e.g. chessboard:9x6:0.025 or charuco:11x8:0.02:0.015", 2)
            cols, rows, sq, mk = int(m[1]), int(m[2]), float(m[3]), float(m[4])
            name = (m[5] or DEFAULT_CHARUCO_DICT).upper()
            name = name if name.startswith("DICT_") else f"DICT_{name}"
            if cols < 3 or rows < 3:
                raise CalibrateError(f"board {spec!r}: a ChArUco board needs at least 3 x 3 squares", 2)
            if not 0 < mk < sq:
                raise CalibrateError(f"board {spec!r}: the marker side must be smaller than the square side", 2)
            need = (cols * rows) // 2
            if dictionary_size(name) < need:
                raise CalibrateError(f"board {spec!r}: {name} has {dictionary_size(name)} markers, the board needs {need}", 2)
            board = cls("charuco", cols, rows, sq, mk, name)
        if not 0.001 <= board.square <= 1.0:
            raise CalibrateError(f"board {spec!r}: square side {board.square} m is not between 1 mm and 1 m (give metres)", 2)
        return board

    @property
    def spec(self) -> str:
        if self.kind == "chessboard":
            return f"chessboard:{self.cols}x{self.rows}:{self.square:g}"
        return f"charuco:{self.cols}x{self.rows}:{self.square:g}:{self.marker:g}:{self.dictionary}"

    # ------------------------------------------------------------------ geometry
    def _charuco(self):
        board = cv2.aruco.CharucoBoard((self.cols, self.rows), self.square, self.marker, aruco_dictionary(self.dictionary))
        return board

    @property
    def corner_count(self) -> int:
        return self.cols * self.rows if self.kind == "chessboard" else (self.cols - 1) * (self.rows - 1)

    def chessboard_points(self) -> np.ndarray:
        """Chessboard: inner corner (i, j) at (i * square, j * square, 0), row by row."""
        j, i = np.mgrid[0:self.rows, 0:self.cols]
        return np.column_stack([i.ravel(), j.ravel(), np.zeros(i.size)]).astype(np.float32) * np.float32(self.square)

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        """(min, max) of the printed pattern in board coordinates (x, y), without the white margin."""
        if self.kind == "chessboard":
            return np.array([-self.square, -self.square]), np.array([self.cols * self.square, self.rows * self.square])
        return np.zeros(2), np.array([self.cols * self.square, self.rows * self.square])

    def texture(self, px_per_square: int = 64, margin_squares: float = 1.0) -> tuple[np.ndarray, float, np.ndarray]:
        """The printable pattern: (grey image, pixels per metre, board coordinates of the image's top-left corner)."""
        ppm = px_per_square / self.square
        lo, hi = self.extent()
        margin = round(margin_squares * px_per_square)
        w = round((hi[0] - lo[0]) * ppm) + 2 * margin
        h = round((hi[1] - lo[1]) * ppm) + 2 * margin
        if self.kind == "charuco":
            img = self._charuco().generateImage((w, h), marginSize=margin, borderBits=1)
        else:
            img = np.full((h, w), 255, np.uint8)
            for r in range(self.rows + 1):
                for c in range(self.cols + 1):
                    if (r + c) % 2 == 0:
                        y0, x0 = margin + r * px_per_square, margin + c * px_per_square
                        img[y0:y0 + px_per_square, x0:x0 + px_per_square] = 0
        origin = lo - margin / ppm
        return img, ppm, origin

    # ------------------------------------------------------------------ detection
    def detect(self, image: np.ndarray, thorough: bool = False) -> Detection | None:
        """The board's corners in an image (grey or BGR), or None when not found (or too few corners).

        A chessboard is first searched with a global threshold (fast); ``thorough`` searches again
        with an adaptive threshold (uneven light) on an image of at most ``THOROUGH_MAX_SIDE``
        pixels, which takes about a second when the board in view is not the one specified."""
        gray = to_gray(image)
        if self.kind == "chessboard":
            found = self._detect_chessboard(gray, DETECT_MAX_SIDE, cv2.CALIB_CB_FAST_CHECK)
            if found is None and thorough:
                found = self._detect_chessboard(gray, THOROUGH_MAX_SIDE, cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
                                                | cv2.CALIB_CB_FAST_CHECK)
            return found
        return self._detect_charuco(gray)

    def _detect_chessboard(self, gray: np.ndarray, max_side: int, flags: int) -> Detection | None:
        h, w = gray.shape
        scale = min(1.0, max_side / max(h, w))
        small = gray if scale == 1.0 else cv2.resize(gray, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
        found, corners = cv2.findChessboardCorners(small, (self.cols, self.rows), flags=flags)
        if not found or corners is None:
            return None
        corners = corners.reshape(-1, 1, 2).astype(np.float32)
        if scale != 1.0:
            corners = ((corners + 0.5) / scale - 0.5).astype(np.float32)
        # refine within a third of the smallest distance between neighbouring corners
        grid = corners.reshape(self.rows, self.cols, 2)
        spacing = min(np.linalg.norm(np.diff(grid, axis=0), axis=2).min(), np.linalg.norm(np.diff(grid, axis=1), axis=2).min())
        win = int(max(2, min(11, spacing / 3)))
        corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1),
                                   (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.01))
        return Detection(self.chessboard_points(), corners.reshape(-1, 2).astype(np.float32))

    def _detect_charuco(self, gray: np.ndarray) -> Detection | None:
        board = self._charuco()
        params = cv2.aruco.CharucoParameters()
        detector = cv2.aruco.CharucoDetector(board, params)
        corners, ids, _, _ = detector.detectBoard(gray)
        if corners is None or ids is None or len(ids) < 6:
            return None
        obj, img = board.matchImagePoints(corners, ids)
        obj = np.asarray(obj, np.float32).reshape(-1, 3)
        img = np.asarray(img, np.float32).reshape(-1, 2)
        # collinear corners alone give no pose (and break calibrateCamera)
        if board.checkCharucoCornersCollinear(np.asarray(ids).reshape(-1, 1)):
            return None
        return Detection(obj, img)
