"""Library scenarios varied where the library does not vary them: the cameras (fewer, other
resolutions, lower and narrower, compressed and noisy) and the person (height, build, clothes
in the room's colours, where and how they fall). A variant is written as a scenario file into a
folder the caller owns; the simulator checks it as any scenario (a fall through a wall is refused).
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from services.sim.scenario import default_cameras

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "services" / "sim" / "scenarios"

# camera setup -> how each camera entry (a dict of SimCamera fields) changes; "keep": the cameras kept
CAMERA_SETUPS: dict[str, dict[str, Any]] = {
    "four corners": {},
    "three cameras": {"keep": ["cam1", "cam2", "cam4"]},
    "two, one wall": {"keep": ["cam1", "cam2"]},
    "two, facing": {"keep": ["cam1", "cam3"]},
    "640x480": {"set": {"resolution": [640, 480]}},
    "2.0 m, 70°": {"height_m": 2.0, "set": {"hfov": 70.0}},
    "JPEG 40, noise 6": {"set": {"jpeg_quality": 40, "noise": 6.0}},
    "noise 6": {"set": {"noise": 6.0}},  # capture leaves the frame difference's specks out (services/capture/background.py)
}


def cameras_of(doc: dict, setup: str) -> list[dict]:
    """The scenario's cameras (the default four corners where it gives none) under ``setup``."""
    how = CAMERA_SETUPS[setup]
    cams = copy.deepcopy(doc.get("cameras")) or [c.model_dump(exclude_none=True) for c in default_cameras(tuple(doc["room"]["size"]))]
    if "keep" in how:
        cams = [c for c in cams if c["id"] in how["keep"]]
    for c in cams:
        c.update(how.get("set", {}))
        if "height_m" in how and c.get("position"):
            c["position"] = [c["position"][0], c["position"][1], how["height_m"]]
    return cams


def write(name: str, out: Path, setup: str = "four corners", person: dict | None = None) -> Path:
    """Scenario ``name`` of the library under camera ``setup``, its first person changed by ``person``
    (any of height, build, shirt, trousers; ``walk_to``: where their first walk ends; ``fall``: their
    fall action), written into ``out``."""
    doc = yaml.safe_load((LIBRARY / f"{name}.yaml").read_text())
    doc["cameras"] = cameras_of(doc, setup)
    if person:
        p = doc["people"][0]
        p.update({k: v for k, v in person.items() if k in ("height", "build", "shirt", "trousers")})
        for action in p["actions"]:
            if "walk_to" in person and "walk" in action:
                action["walk"]["to"] = person["walk_to"]
                break
        for action in p["actions"]:
            if "fall" in person and "fall" in action:
                action["fall"] = person["fall"]
    slug = "".join(ch if ch.isalnum() else "-" for ch in f"{name}-{setup}-{sorted((person or {}).items())}")[:120]
    path = Path(out) / f"{slug}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
