"""Synthetic camera frames with ground truth, for the capture core's unit tests and the benchmark.

A room (wall gradient, furniture, texture, sensor noise) and a person (trousers, a coloured
shirt, a head) drawn at a given position; ``render`` returns the BGR frame and the person's
silhouette.  The simulator (services/sim) gives the scenario tests their frames; these keep the
core's tests independent of it.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class Person:
    x: float  # centre of the body, pixels
    y: float  # feet, pixels
    height: float = 110.0
    shirt: tuple[int, int, int] = (200, 60, 40)  # BGR: blue
    trousers: tuple[int, int, int] = (40, 40, 60)
    lying: tuple[int, int] | None = None  # (length, thickness) px: lying on the floor, head at x, the floor at y


class Room:
    def __init__(self, width: int = 320, height: int = 240, seed: int = 0, noise: float = 2.0):
        self.width, self.height, self.noise = width, height, noise
        self.rng = np.random.default_rng(seed)
        y = np.linspace(0, 1, height)[:, None, None]
        x = np.linspace(0, 1, width)[None, :, None]
        wall = np.array([150, 165, 175], np.float32) * (0.85 + 0.15 * x) * (1.0 - 0.1 * y)
        bg = np.broadcast_to(wall, (height, width, 3)).copy()
        s = width / 320
        cv2.rectangle(bg, (int(20 * s), int(150 * s)), (int(110 * s), int(220 * s)), (70, 90, 120), -1)  # sofa
        cv2.rectangle(bg, (int(220 * s), int(60 * s)), (int(300 * s), int(200 * s)), (60, 110, 140), -1)  # wardrobe
        cv2.rectangle(bg, (0, int(200 * s)), (width, height), (110, 120, 125), -1)  # floor
        texture = self.rng.normal(0, 6, (height // 4 + 1, width // 4 + 1, 1)).astype(np.float32)
        bg += cv2.resize(texture, (width, height), interpolation=cv2.INTER_LINEAR)[:, :, None]
        self.background = bg
        # sensor noise: a bank of noise frames cycled through (drawing fresh noise per frame is slow)
        self._noise = [self.rng.normal(0, noise, bg.shape).astype(np.float32) for _ in range(7)]
        self._n = 0

    def render(self, people: list[Person] = (), gain: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """-> (frame BGR uint8, labels uint8: 0 background, k = person k-1)."""
        img = self.background.copy()
        labels = np.zeros((self.height, self.width), np.uint8)
        s = self.width / 320
        for k, p in enumerate(people, start=1):
            if p.lying is not None:
                labels[self._lying(img, p, s) > 0] = k
                continue
            h = p.height * s
            cx, feet = int(p.x * s), int(p.y * s)
            body = np.zeros_like(labels)
            legs = (cx - int(0.12 * h), feet - int(0.45 * h), cx + int(0.12 * h), feet)
            torso = (cx - int(0.16 * h), feet - int(0.82 * h), cx + int(0.16 * h), feet - int(0.45 * h))
            cv2.rectangle(img, legs[:2], legs[2:], p.trousers, -1)
            cv2.rectangle(img, torso[:2], torso[2:], p.shirt, -1)
            cv2.circle(img, (cx, feet - int(0.91 * h)), int(0.09 * h), (120, 150, 200), -1)
            cv2.rectangle(body, legs[:2], legs[2:], 1, -1)
            cv2.rectangle(body, torso[:2], torso[2:], 1, -1)
            cv2.circle(body, (cx, feet - int(0.91 * h)), int(0.09 * h), 1, -1)
            labels[body > 0] = k
        self._n += 1
        img = img * gain + self._noise[self._n % len(self._noise)]
        return np.clip(img, 0, 255).astype(np.uint8), labels

    @staticmethod
    def _lying(img: np.ndarray, p: Person, s: float) -> np.ndarray:
        """Draws ``p`` lying on the floor (head at x, legs to the right); -> their pixels (uint8 0/1)."""
        body = np.zeros(img.shape[:2], np.uint8)
        length, thick = int(p.lying[0] * s), int(p.lying[1] * s)
        x0, feet = int(p.x * s), int(p.y * s)
        head = (x0, feet - thick, x0 + int(0.18 * length), feet)
        torso = (head[2], feet - thick, head[2] + int(0.37 * length), feet)
        legs = (torso[2], feet - thick + 2, torso[2] + int(0.45 * length), feet)
        for (a, b, c, d), colour in ((legs, p.trousers), (torso, p.shirt), (head, (120, 150, 200))):
            cv2.rectangle(img, (a, b), (c, d), colour, -1)
            cv2.rectangle(body, (a, b), (c, d), 1, -1)
        return body


def shirt_boxes(person: Person) -> list[tuple[int, int, int, int, int, int]]:
    """A race's colour model of ``person``'s shirt: one HSV box around it."""
    h, s, v = (int(c) for c in cv2.cvtColor(np.uint8([[person.shirt]]), cv2.COLOR_BGR2HSV)[0, 0])
    return [(max(0, h - 8), min(179, h + 8), max(0, s - 50), min(255, s + 50), max(0, v - 50), min(255, v + 50))]


def box_of(pixels: np.ndarray, margin: int = 4) -> tuple[int, int, int, int]:
    """x0, y0, x1, y1 around the True pixels, ``margin`` wider each side (a race's person box)."""
    ys, xs = pixels.nonzero()
    return int(xs.min()) - margin, int(ys.min()) - margin, int(xs.max()) + 1 + margin, int(ys.max()) + 1 + margin


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0
