"""A site for a simulated scenario, built in memory (no files), for tests and benchmarks."""
from __future__ import annotations

from typing import Any

from ..common.camera import Camera
from ..common.config import Site, site_from_dict
from ..sim.export import site_document
from ..sim.world import Simulation


DOOR_DEPTH_M = 0.6  # a door zone reaches this far into the room, 0.5 m out through the door, 0.2 m past its sides
DOOR_OUT_M = 0.5  # a track leaving is last seen on the threshold or just past it


def door_zone(door, size) -> dict:
    """The door zone an installer would mark for a scenario's door (south: y = 0, west: x = 0)."""
    lo, hi = door.at - door.width / 2 - 0.2, door.at + door.width / 2 + 0.2
    w, d, o = float(size[0]), float(size[1]), DOOR_OUT_M
    box = {"south": ((lo, -o), (hi, DOOR_DEPTH_M)), "north": ((lo, d - DOOR_DEPTH_M), (hi, d + o)),
           "west": ((-o, lo), (DOOR_DEPTH_M, hi)), "east": ((w - DOOR_DEPTH_M, lo), (w + o, hi))}[door.wall]
    return {"id": f"door-{door.id}", "kind": "door", "min": list(box[0]), "max": list(box[1])}


def site_for_simulation(sim: Simulation, cameras: list[str] | None = None, tracker: dict[str, Any] | None = None,
                        rules: dict[str, Any] | None = None, room: dict[str, Any] | None = None,
                        cameras_override: dict[str, Camera] | None = None) -> Site:
    """One room with the scenario's cameras (inline calibration), optionally overriding parameters;
    ``cameras_override``: calibrations to use instead of the simulator's true ones (e.g. recovered
    by ``eldercare calibrate``), at any image size of the same aspect."""
    ids = cameras or sim.camera_ids
    doc = site_document(sim.scenario, {c: f"sim://{sim.scenario.name}#{c}" for c in ids}, {c: "" for c in ids})
    r = doc["rooms"][0]
    for cam in r["cameras"]:
        c = (cameras_override or {}).get(cam["id"]) or sim.camera(cam["id"])
        d = c.to_dict()
        cam["calibration"] = {"K": d["camera_matrix"], "dist": d["distortion_coefficients"], "rvec": d["rvec"],
                              "tvec": d["tvec"], "image_size": [d["image_width"], d["image_height"]]}
    # an installer marks where lying down is normal: the beds and sofas become rest zones, and
    # all furniture is drawn on the dashboard
    furniture = sim.scenario.room.furniture
    r["zones"] = [{"id": f.id, "kind": "rest", "min": list(f.min[:2]), "max": list(f.max[:2])}
                  for f in furniture if f.kind in ("bed", "sofa")]
    r["zones"] += [door_zone(d, sim.scenario.room.size) for d in sim.scenario.room.doors]  # and where people leave
    r["furniture"] = [{"id": f.id, "kind": f.kind, "min": list(f.min[:2]), "max": list(f.max[:2])} for f in furniture]
    if tracker:
        r["tracker"] = tracker
    if room:
        r.update(room)
    if rules:
        doc["rules"] = rules
    return site_from_dict(doc, f"<simulation {sim.scenario.name}>")
