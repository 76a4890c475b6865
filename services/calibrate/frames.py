"""The installer's calibration captures: image files, folders of images and videos, read into memory.

Frames of a video are decoded into memory (evenly spaced, at most ``max_frames``) and never
written anywhere.  After a successful calibration the command deletes the files it read
(``delete_inputs``), unless the installer keeps them (``--keep-images``): see docs/PRIVACY.md.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from . import CalibrateError

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm"}


@dataclass
class Frame:
    name: str  # file name, or file name@frame index for a video
    image: np.ndarray  # grey uint8


@dataclass
class Captures:
    """Frames read from the given paths, and the files they came from (the ones to delete)."""

    frames: list[Frame] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)


def _video_frames(path: Path, max_frames: int) -> Iterator[Frame]:
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise CalibrateError(f"{path}: neither an image nor a video OpenCV can read", 2)
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        step = max(1, count // max_frames) if count > 0 else 1
        i = got = 0
        while got < max_frames:
            if i % step:
                if not cap.grab():
                    break
            else:
                ok, img = cap.read()
                if not ok:
                    break
                got += 1
                yield Frame(f"{path.name}@{i}", img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
            i += 1
        if got == 0:
            raise CalibrateError(f"{path}: no frame could be decoded", 2)
    finally:
        cap.release()


def read_captures(paths: list[str | Path], max_frames: int = 40) -> Captures:
    """Images (files or folders of them) and videos, as grey frames; a video gives at most
    ``max_frames`` evenly spaced frames.  Missing or unreadable paths raise CalibrateError (exit 2)."""
    out = Captures()
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
            if not files:
                raise CalibrateError(f"{path}: a folder with no image files ({', '.join(sorted(IMAGE_SUFFIXES))})", 2)
        elif path.is_file():
            files = [path]
        else:
            raise CalibrateError(f"{path}: no such file or folder", 2)
        for f in files:
            img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) if f.suffix.lower() in IMAGE_SUFFIXES else None
            if img is not None:
                out.frames.append(Frame(f.name, img))
            elif f.suffix.lower() in IMAGE_SUFFIXES:
                raise CalibrateError(f"{f}: not an image OpenCV can read", 2)
            else:
                out.frames.extend(_video_frames(f, max_frames))
            out.files.append(f)
    if not out.frames:
        raise CalibrateError("no images or videos given", 2)
    return out


def read_one(path: str | Path) -> Captures:
    """One image (or the first frame of a video) for extrinsics."""
    path = Path(path)
    if not path.is_file():
        raise CalibrateError(f"{path}: no such file", 2)
    caps = read_captures([path], max_frames=1)
    caps.frames = caps.frames[:1]
    return caps


def delete_inputs(captures: Captures) -> list[Path]:
    """Delete the files the frames came from; returns what was deleted (missing files are skipped)."""
    gone = []
    for f in dict.fromkeys(captures.files):
        try:
            f.unlink()
            gone.append(f)
        except FileNotFoundError:
            pass
    return gone
