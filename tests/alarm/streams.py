"""Synthetic track streams: what a tracker at 15 Hz would report, with noise.

A stream is a list of ``Frame(t, tracks, lost)``; a person's height is a piecewise-linear
profile of (time, z) knots plus Gaussian noise (the tracker is noisy; the rules must not care).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from services.common.config import Site, site_from_dict
from services.common.schema import Track

EXAMPLE = Path(__file__).resolve().parents[2] / "deploy" / "examples" / "site.yaml"
HZ = 15.0
STANDING, SITTING, CROUCHING, LYING = 1.15, 0.8, 0.6, 0.25


def example_dict() -> dict:
    """The example site as a dict, with calibration files made absolute so it can be written anywhere."""
    data = yaml.safe_load(EXAMPLE.read_text())
    for room in data["rooms"]:
        for cam in room["cameras"]:
            f = cam["calibration"].get("file")
            if f:
                cam["calibration"]["file"] = str(EXAMPLE.parent / f)
    return data


def make_site(zones: dict[str, list[dict]] | None = None, rules: dict | None = None, **fall) -> Site:
    """The example site (living room: sofa rest zone, front-door risky zone 23:00-06:00; bedroom: bed rest zone),
    with its fall rule, other rules or a room's zones overridden."""
    data = example_dict()
    data["rules"]["fall"].update(fall)
    data["rules"].update(rules or {})
    for room in data["rooms"]:
        room["zones"] = (zones or {}).get(room["id"], room.get("zones", []))
    return site_from_dict(data, "test-site", EXAMPLE.parent)


@dataclass
class Frame:
    t: float
    tracks: list[Track] = field(default_factory=list)
    lost: list[Track] = field(default_factory=list)


@dataclass
class Person:
    """One track: position (x, y), height profile of (t, z) knots; it lives from ``born`` to ``dies``."""

    id: int
    xy: tuple[float, float]
    heights: list[tuple[float, float]]
    noise: float = 0.04
    born: float = 0.0
    dies: float | None = None
    moves: list[tuple[float, float, float]] = field(default_factory=list)  # (t, x, y) knots, overriding xy
    merged_into: int | None = None  # it dies merged into this track (reported lost with merged_into)
    silent: bool = False  # it just stops being reported when it dies (no lost report)
    unseen_from: float | None = None  # not reported from then until it dies (the tracker had nothing to go on)

    def at(self, t: float, rng: np.random.Generator) -> Track:
        ks, zs = zip(*self.heights)
        z = float(np.interp(t, ks, zs)) + rng.normal(0.0, self.noise)
        x, y = self.xy
        if self.moves:
            mt, mx, my = zip(*self.moves)
            x, y = float(np.interp(t, mt, mx)), float(np.interp(t, mt, my))
        return Track(self.id, x + rng.normal(0, 0.03), y + rng.normal(0, 0.03), z, age_s=t - self.born)


def stream(people: list[Person], until: float, seed: int = 0, hz: float = HZ) -> list[Frame]:
    rng = np.random.default_rng(seed)
    frames = []
    for t in np.arange(0.0, until, 1.0 / hz):
        f = Frame(float(t))
        for p in people:
            if t < p.born:
                continue
            if p.dies is not None and t >= p.dies:
                if t - 1.0 / hz < p.dies and not p.silent:  # the iteration in which it died
                    tr = p.at(p.dies, rng)
                    tr.merged_into = p.merged_into
                    f.lost.append(tr)
                continue
            if p.unseen_from is not None and t >= p.unseen_from:
                continue
            f.tracks.append(p.at(float(t), rng))
        frames.append(f)
    return frames


def run(engine, frames: list[Frame], room: str = "living", t0: float = 0.0) -> list:
    """Drive the engine as ``eldercare replay`` does: observe once per iteration (at t0 + frame time)."""
    out = []
    for f in frames:
        out += engine.observe(room, t0 + f.t, f.tracks, f.lost)
    return out


def fall(at: float, z_from: float = STANDING, z_to: float = LYING, takes: float = 0.8, up_at: float | None = None) -> list[tuple[float, float]]:
    """Height knots of a fall at ``at`` (and of getting up at ``up_at``)."""
    knots = [(0.0, z_from), (at, z_from), (at + takes, z_to)]
    if up_at is not None:
        knots += [(up_at, z_to), (up_at + 2.0, STANDING)]
    return knots
