"""Calibration: intrinsics from a printed board, extrinsics from floor markers, a quality report.

- ``boards``: board specs (``chessboard:9x6:0.025``, ``charuco:11x8:0.02:0.015``), detection, printable images;
- ``markers``: the markers file (ArUco markers and tape-measured points in room coordinates);
- ``frames``: the installer's images and videos read into memory (never written anywhere);
- ``intrinsics`` / ``extrinsics``: the solvers (per-view rejection; robust marker exclusion);
- ``observations``: what extrinsics keeps for the report (pixel coordinates, never images);
- ``siteedit``: writes a camera's calibration into a site YAML, keeping the rest of the text;
- ``report``: reprojection, cross-camera agreement, marker residuals, coverage map, verdict;
- ``synth``: renders boards and floor markers into known cameras (tests and docs);
- ``cli``: ``eldercare calibrate ...``.  See docs/CALIBRATION.md.
"""


class CalibrateError(Exception):
    """A calibration step cannot go on; ``code`` is the exit status (1: bad data, 2: bad input)."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.code = code
