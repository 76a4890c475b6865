"""The quality report of a room's calibration: per camera, per marker, agreement, coverage, verdict.

Inputs: the site file's calibrations (what the tracker will use), each camera's observations
(written by ``calibrate extrinsics``: pixel coordinates only) and the markers file.

- per camera: the intrinsics' RMS reprojection error; the site calibration's RMS reprojection
  error on the camera's observations; how far the site calibration is from the pose the
  observations give (a stale or hand-edited entry);
- per item (marker or measured point): leave-one-out, where the cameras see it against where
  the markers file says it is (``extrinsics.assess``): the check that finds tape-measure mistakes;
- agreement: items seen by two or more cameras are triangulated with the site calibrations; the
  RMS distance of the cameras' rays to that point is the triangulation residual, and a camera
  whose rays miss what the others see is singled out (worst first, while three cameras remain);
- coverage: the room floor in 10 cm cells; a cell is covered by a camera when the whole column
  above it, floor to 2 m (or the ceiling), is in the camera's image (furniture is not modelled);
- the verdict: ``good``, ``check`` (warnings only) or ``redo``, with a reason for each finding.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..common.camera import Camera
from ..common.config import Site
from .extrinsics import (
    MAX_ITEM_M,
    Assessment,
    Observation,
    assess,
    item_ray,
    ray_distance,
    reprojection_px,
    rms,
    triangulate,
    world_centre,
)
from .markers import MarkerSet
from .observations import Record

THRESHOLDS = {
    "intrinsics_rms_px": 1.0,  # board reprojection
    "extrinsics_rms_px": 2.0,  # marker reprojection, per 1280 pixels of image width
    "item_offset_cm": MAX_ITEM_M * 100,  # a marker this far (5 cm) from where the cameras see it was measured wrong
    "camera_disagreement_cm": 3.0,  # a camera's rays this far from what the others see
    "site_vs_observations_cm": 3.0,  # site entry vs the pose from the observations
    "coverage_2plus": 0.8,  # share of floor cells whose 0-2 m column two cameras see
    "crossing_min_deg": 30.0,  # two views whose sight lines cross at less than this on the floor plan place a person poorly along them
    "crossing_poor_share": 0.05,  # share of the floor that only such views see (two or more cameras, no pair crossing wider)
    "min_items_checked": 4,  # fewer markers in a camera's view: a wrong one cannot be told apart
}
COLUMN_TOP_M = 2.0


@dataclass
class Finding:
    level: str  # "redo" or "warn"
    subject: str  # "camera cam2", "marker 3", "room"
    text: str

    def to_json(self) -> dict:
        return {"level": self.level, "subject": self.subject, "text": self.text}


@dataclass
class RoomReport:
    room: str
    cameras: dict[str, dict] = field(default_factory=dict)
    items: list[dict] = field(default_factory=list)
    agreement: dict = field(default_factory=dict)
    coverage: dict = field(default_factory=dict)
    findings: list[Finding] = field(default_factory=list)
    thresholds: dict = field(default_factory=lambda: dict(THRESHOLDS))

    @property
    def verdict(self) -> str:
        if any(f.level == "redo" for f in self.findings):
            return "redo"
        return "check" if self.findings else "good"

    def summary(self) -> str:
        if self.verdict == "good":
            ag = self.agreement
            agree = (f", the cameras agree within {ag['max_spread_cm']:.1f} cm on {ag['items_shared']} shared marker(s)"
                     if ag.get("items_shared") else "")
            return (f"good: {len(self.cameras)} camera(s){agree}, {self.coverage.get('seen_by_2plus', 0) * 100:.0f} % of the "
                    f"room seen by 2+ cameras")
        return "\n".join(f"{f.level} {f.subject} because {f.text}" for f in self.findings)

    def to_json(self) -> dict:
        return {"room": self.room, "verdict": self.verdict, "summary": self.summary(),
                "findings": [f.to_json() for f in self.findings], "cameras": self.cameras, "items": self.items,
                "agreement": self.agreement, "coverage": self.coverage, "thresholds": self.thresholds}

    def to_markdown(self, png_name: str = "coverage.png") -> str:
        r = lambda v, nd=2: "–" if v is None else f"{v:.{nd}f}"
        out = [f"# Calibration report: room {self.room}", "", f"**Verdict: {self.verdict}**", ""]
        out += [f"- {f.level} {f.subject} because {f.text}" for f in self.findings] or [f"- {self.summary()}"]
        out += ["", "## Cameras", "",
                "| camera | position (m) | intrinsics RMS (px) | markers seen | reprojection RMS (px) | site vs observations (cm) | disagreement (cm) |",
                "|---|---|---|---|---|---|---|"]
        for cid, c in self.cameras.items():
            pos = ", ".join(f"{v:.2f}" for v in c["position"])
            out.append(f"| {cid} | {pos} | {r(c.get('intrinsics_rms_px'))} | {c.get('items_seen', 0)} | "
                       f"{r(c.get('reprojection_rms_px'))} | {r(c.get('site_vs_observations_cm'), 1)} | {r(c.get('disagreement_cm'), 1)} |")
        out += ["", "## Markers and measured points", "",
                "Offset: where the cameras see the item (each camera placed without it) against the markers file.", "",
                "| item | cameras | seen at (m) | offset (cm) | ray spread (cm) | |", "|---|---|---|---|---|---|"]
        for it in self.items:
            seen = "–" if it["seen_at"] is None else ", ".join(f"{v:.3f}" for v in it["seen_at"])
            mark = "**re-measure**" if it["suspect"] else ""
            out.append(f"| {it['item']} | {', '.join(it['cameras'])} | {seen} | {r(it['offset_cm'], 1)} | {r(it['spread_cm'], 1)} | {mark} |")
        ag, cov = self.agreement, self.coverage
        out += ["", "## Agreement between cameras", ""]
        if ag.get("items_shared"):
            out.append(f"{ag['items_shared']} item(s) seen by two or more cameras, triangulated with the site's calibrations: "
                       f"RMS residual {ag['rms_spread_cm']:.2f} cm, worst {ag['max_spread_cm']:.2f} cm ({ag['worst_item']}).")
        else:
            out.append("No item is seen by two cameras: the cameras could not be checked against each other.")
        coverage = (f"Floor cells of {cov['cell_m'] * 100:.0f} cm whose column from the floor to {cov['top_m']:.1f} m is in view of: "
                    f"2+ cameras {cov['seen_by_2plus'] * 100:.1f} %, 1+ {cov['seen_by_1plus'] * 100:.1f} %, none "
                    f"{cov['seen_by_none'] * 100:.1f} %; seen by 2+ only along one line (no two sight lines crossing at "
                    f"{cov['crossing_min_deg']:g}° or more) {cov['seen_along_one_line'] * 100:.1f} %. Furniture is not modelled "
                    "(a wardrobe hides what is behind it).")
        out += ["", "## Coverage", "", coverage, "", f"![coverage]({png_name})", ""]
        t = self.thresholds
        limits = (f"intrinsics RMS ≤ {t['intrinsics_rms_px']} px; marker reprojection RMS ≤ {t['extrinsics_rms_px']} px per 1280 px of "
                  f"width; marker offset ≤ {t['item_offset_cm']} cm; camera disagreement ≤ {t['camera_disagreement_cm']} cm; site entry "
                  f"within {t['site_vs_observations_cm']} cm of the observations; ≥ {t['coverage_2plus'] * 100:.0f} % of the floor seen "
                  f"by 2+ cameras; ≤ {t['crossing_poor_share'] * 100:.0f} % seen only by cameras whose sight lines cross under "
                  f"{t['crossing_min_deg']:g}°; ≥ {t['min_items_checked']} markers per camera for the marker check.")
        out += ["## Thresholds", "", limits, ""]
        return "\n".join(out)


# ------------------------------------------------------------------------------ coverage
def _cells(lo, hi, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres (xs, ys) of the floor's cells."""
    return np.arange(lo[0] + cell / 2, hi[0], cell), np.arange(lo[1] + cell / 2, hi[1], cell)


def _seen_columns(cameras: dict[str, Camera], xs: np.ndarray, ys: np.ndarray, lo, hi, top: float) -> np.ndarray:
    """(C, ny, nx): whether each camera sees the whole column (floor to ``top``) of each cell."""
    zs = np.linspace(lo[2], min(top, hi[2]), 5)
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")  # (nx, ny, nz)
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    return np.array([cam.project(pts).in_image.reshape(len(xs), len(ys), len(zs)).all(axis=2).T for cam in cameras.values()]
                    ).reshape(len(cameras), len(ys), len(xs))


def coverage_grid(cameras: dict[str, Camera], lo, hi, cell: float = 0.1, top: float = COLUMN_TOP_M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(counts (ny, nx), cell centre xs, ys): how many cameras see the whole column of each floor cell."""
    xs, ys = _cells(lo, hi, cell)
    return _seen_columns(cameras, xs, ys, lo, hi, top).sum(axis=0).astype(np.int32), xs, ys


def crossing_grid(cameras: dict[str, Camera], lo, hi, cell: float = 0.1, top: float = COLUMN_TOP_M) -> np.ndarray:
    """(ny, nx) degrees, 0-90: the widest angle on the floor plan at which the sight lines of two cameras that
    both see a cell's whole column cross there (nan: fewer than two such cameras).

    Two views place a person only across their sight lines: where those run nearly along one line
    (two cameras facing each other across the room, or both on one wall looking along it) the
    visual hull of the person is long along it and the position along it is poorly known (a hull
    of two views of a 0.4 m wide person is 0.4 / sin(angle) long). An angle and its supplement
    constrain alike, hence 0-90."""
    xs, ys = _cells(lo, hi, cell)
    X, Y = np.meshgrid(xs, ys)  # (ny, nx)
    if len(cameras) < 2:
        return np.full(X.shape, np.nan)
    seen = _seen_columns(cameras, xs, ys, lo, hi, top)
    centres = np.array([cam.center[:2] for cam in cameras.values()])
    d = centres[:, None, None, :] - np.stack([X, Y], axis=-1)[None]  # (C, ny, nx, 2): from the cell to each camera
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    # a camera right over the cell looks down on it: no direction on the floor plan, and it places a person there well
    over = norm[..., 0] < cell / 2
    d /= np.maximum(norm, 1e-9)
    sin = np.abs(d[:, None, ..., 0] * d[None, ..., 1] - d[:, None, ..., 1] * d[None, ..., 0])  # (C, C, ny, nx)
    sin = np.where(over[:, None] | over[None], 1.0, sin)
    pair = seen[:, None] & seen[None] & ~np.eye(len(centres), dtype=bool)[:, :, None, None]
    best = np.where(pair, sin, -1.0).max(axis=(0, 1))
    return np.where(best < 0, np.nan, np.degrees(np.arcsin(np.clip(best, 0.0, 1.0))))


def _shallow_pairs(cameras: dict[str, Camera], shallow: np.ndarray, lo, hi, cell: float, top: float = COLUMN_TOP_M) -> str:
    """The camera pairs that see the whole column of the cells of ``shallow`` (ny, nx), most cells first, as
    "cam1 and cam3, ..."."""
    ids = list(cameras)
    xs, ys = _cells(lo, hi, cell)
    seen = _seen_columns(cameras, xs, ys, lo, hi, top)[:, shallow]  # (C, cells)
    tally = {(a, b): int((seen[i] & seen[j]).sum()) for i, a in enumerate(ids) for j, b in enumerate(ids) if i < j}
    named = [f"{a} and {b}" for (a, b), k in sorted(tally.items(), key=lambda kv: -kv[1]) if k > 0.3 * shallow.sum()]
    return ", ".join(named[:3]) or "the cameras there"


_COLOURS = {0: (70, 70, 205), 1: (70, 175, 245), 2: (150, 215, 150), 3: (70, 165, 70)}  # BGR
_SHALLOW = (190, 110, 190)  # seen by 2+ whose sight lines cross at a shallow angle


def coverage_png(path: str | Path, counts: np.ndarray, lo, hi, cell: float, cameras: dict[str, Camera],
                 markers: dict[str, tuple[np.ndarray, bool]], furniture: list[tuple[str, tuple, tuple]], title: str,
                 shallow: np.ndarray | None = None) -> None:
    """Top-down map (+y up): cells coloured by cameras seeing their column (``shallow``: seen by two or more whose
    sight lines cross there at a shallow angle, in purple), cameras, markers, furniture."""
    ppm, margin, legend = 100, 50, 60
    W = round((hi[0] - lo[0]) * ppm) + 2 * margin
    H = round((hi[1] - lo[1]) * ppm) + 2 * margin + legend
    img = np.full((H, W, 3), 255, np.uint8)

    def px(x, y):
        return round(margin + (x - lo[0]) * ppm), round(margin + (hi[1] - y) * ppm)

    ny, nx = counts.shape
    for j in range(ny):
        for i in range(nx):
            x0, y0 = lo[0] + i * cell, lo[1] + j * cell
            a, b = px(x0, y0 + cell), px(x0 + cell, y0)
            colour = _SHALLOW if shallow is not None and shallow[j, i] else _COLOURS[min(3, int(counts[j, i]))]
            cv2.rectangle(img, a, (b[0] - 1, b[1] - 1), colour, -1)
    for x in np.arange(np.ceil(lo[0]), hi[0] + 1e-9):
        cv2.line(img, px(x, lo[1]), px(x, hi[1]), (200, 200, 200), 1)
        cv2.putText(img, f"{x:g}", (px(x, lo[1])[0] - 5, px(x, lo[1])[1] + 15), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (90, 90, 90), 1)
    for y in np.arange(np.ceil(lo[1]), hi[1] + 1e-9):
        cv2.line(img, px(lo[0], y), px(hi[0], y), (200, 200, 200), 1)
        cv2.putText(img, f"{y:g}", (px(lo[0], y)[0] - 25, px(lo[0], y)[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (90, 90, 90), 1)
    cv2.rectangle(img, px(lo[0], hi[1]), px(hi[0], lo[1]), (40, 40, 40), 2)
    for fid, fmin, fmax in furniture:
        cv2.rectangle(img, px(fmin[0], fmax[1]), px(fmax[0], fmin[1]), (110, 110, 110), 1)
        cv2.putText(img, fid, (px(fmin[0], fmax[1])[0] + 3, px(fmin[0], fmax[1])[1] + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (80, 80, 80), 1)
    for key, (centre, bad) in markers.items():
        c = px(centre[0], centre[1])
        colour = (0, 0, 220) if bad else (0, 0, 0)
        cv2.rectangle(img, (c[0] - 4, c[1] - 4), (c[0] + 4, c[1] + 4), colour, -1 if bad else 1)
        cv2.putText(img, key.split(" ", 1)[1], (c[0] + 6, c[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35, colour, 1)
    for cid, cam in cameras.items():
        c = cam.center
        p = px(c[0], c[1])
        fwd = cam.R[2][:2]
        if np.linalg.norm(fwd) > 1e-6:
            fwd = fwd / np.linalg.norm(fwd)
            q = px(c[0] + 0.4 * fwd[0], c[1] + 0.4 * fwd[1])
            cv2.arrowedLine(img, p, q, (30, 30, 30), 2, tipLength=0.3)
        cv2.circle(img, p, 6, (30, 30, 30), -1)
        cv2.putText(img, cid, (p[0] + 8, p[1] + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1)
    cv2.putText(img, title, (margin, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1)
    x = margin
    ybase = H - legend + 5
    cv2.putText(img, "cameras seeing the 0-2 m column:", (x, ybase + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (20, 20, 20), 1)
    x += 240
    for n, label in ((0, "0"), (1, "1"), (2, "2"), (3, "3+")):
        cv2.rectangle(img, (x, ybase + 3), (x + 14, ybase + 17), _COLOURS[n], -1)
        cv2.putText(img, label, (x + 18, ybase + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (20, 20, 20), 1)
        x += 45
    ybase += 20
    cv2.rectangle(img, (margin, ybase + 3), (margin + 14, ybase + 17), _SHALLOW, -1)
    cv2.putText(img, "2+ whose sight lines cross at a shallow angle (along one line)", (margin + 18, ybase + 14),
                cv2.FONT_HERSHEY_SIMPLEX, 0.4, (20, 20, 20), 1)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"cannot write {path}")


# ------------------------------------------------------------------------------ the report
def _disagreement(cams: dict[str, Camera], obs: dict[str, Observation], items: list[str], seen_by: dict[str, list[str]],
                  limit_m: float) -> tuple[dict[str, float | None], list[str]]:
    """Median distance of each camera's rays to the points the other cameras triangulate; the
    worst camera above the limit is set aside and the rest checked again while three remain."""
    out_cams: list[str] = []
    at_exclusion: dict[str, float] = {}
    while True:
        active = [c for c in cams if c not in out_cams]
        dist: dict[str, list[float]] = {c: [] for c in active}
        for k in items:
            who = [c for c in seen_by[k] if c in active]
            if len(who) < 2:
                continue
            rays = {c: item_ray(cams[c], obs[c], k) for c in who}
            for c in who:
                others = [r for o, r in rays.items() if o != c]
                ref = triangulate(others) if len(others) >= 2 else triangulate(list(rays.values()))
                if ref is not None:
                    dist[c].append(ray_distance(rays[c], ref))
        med = {c: (float(np.median(v)) if v else None) for c, v in dist.items()}
        ranked = sorted(((v, c) for c, v in med.items() if v is not None), reverse=True)
        if ranked and ranked[0][0] > limit_m and len(active) >= 3:
            out_cams.append(ranked[0][1])
            at_exclusion[ranked[0][1]] = ranked[0][0]
            continue
        return {**med, **at_exclusion}, out_cams


def build_report(site: Site, room_id: str, records: dict[str, Record | None], markers: MarkerSet | None,
                 cell_m: float = 0.1, thresholds: dict | None = None) -> tuple[RoomReport, dict]:
    """The report, and what the coverage map needs (``coverage_png(**extra)`` less the path)."""
    t = dict(THRESHOLDS, **(thresholds or {}))
    room = site.room(room_id)
    rep = RoomReport(room_id, thresholds=t)
    site_cams: dict[str, Camera] = {}
    for cfg in room.cameras:
        site_cams[cfg.id] = cfg.calibration.camera(site._base_dir)
    # the site calibrations at each observation's image size, the observations that can be used
    obs: dict[str, Observation] = {}
    at_obs: dict[str, Camera] = {}
    for cid, cam in site_cams.items():
        rec = records.get(cid)
        if rec is None:
            continue
        o = rec.observation
        if tuple(o.image_size) != (cam.width, cam.height):
            cam = cam.scaled(*o.image_size)
        obs[cid], at_obs[cid] = o, cam
    checked: Assessment | None = None
    if markers is not None and obs:
        checked = assess(obs, at_obs, markers, t["item_offset_cm"] / 100)
    flagged = list(checked.flagged) if checked is not None else []
    # per camera
    for cid, cam in site_cams.items():
        rec = records.get(cid)
        entry = {"position": np.round(cam.center, 4).tolist(), "image_size": [cam.width, cam.height],
                 "intrinsics_rms_px": None, "items_seen": 0, "reprojection_rms_px": None,
                 "site_vs_observations_cm": None, "disagreement_cm": None}
        rep.cameras[cid] = entry
        if rec is None:
            rep.findings.append(Finding("warn", f"camera {cid}", "it was not checked: no observations (calibrate it with "
                                        "`eldercare calibrate extrinsics`, which records what it saw)"))
            continue
        entry["intrinsics_rms_px"] = rec.intrinsics.get("rms_px")
        entry["intrinsics_views"] = rec.intrinsics.get("views_used")
        if entry["intrinsics_rms_px"] is not None and entry["intrinsics_rms_px"] > t["intrinsics_rms_px"]:
            rep.findings.append(Finding("redo", f"camera {cid}", f"its intrinsics reproject the board with "
                                        f"{entry['intrinsics_rms_px']:.2f} px RMS (limit {t['intrinsics_rms_px']} px): "
                                        "record the board again, sharper, tilted and over the whole image"))
        if markers is None:
            continue
        keys = obs[cid].items(markers)
        entry["items_seen"] = len(keys)
        entry["items"] = keys
        used = [k for k in keys if k not in flagged]
        if used:
            per = reprojection_px(at_obs[cid], obs[cid], markers, used)
            entry["reprojection_rms_px"] = round(rms(per.values()), 3)
            limit = t["extrinsics_rms_px"] * max(1.0, at_obs[cid].width / 1280)
            if entry["reprojection_rms_px"] > limit:
                rep.findings.append(Finding("redo", f"camera {cid}", f"its site calibration reprojects the markers it saw with "
                                            f"{entry['reprojection_rms_px']:.1f} px RMS (limit {limit:.1f} px): run extrinsics again"))
        pose = checked.poses.get(cid) if checked is not None else None
        if pose is None:
            rep.findings.append(Finding("redo", f"camera {cid}", f"it sees {len(keys)} known marker(s); at least 2 (better 4, "
                                        "spread over its view of the floor) are needed to place it"))
            continue
        delta = float(np.linalg.norm(pose.center - at_obs[cid].center)) * 100
        entry["site_vs_observations_cm"] = round(delta, 2)
        if delta > t["site_vs_observations_cm"]:
            rep.findings.append(Finding("redo", f"camera {cid}", f"its entry in the site file puts it {delta:.1f} cm from where its "
                                        "observations do (edited by hand, or calibrated with other markers): run extrinsics again"))
        if len(keys) < t["min_items_checked"]:
            rep.findings.append(Finding("warn", f"camera {cid}", f"it sees only {len(keys)} marker(s): a wrongly measured one "
                                        f"cannot be told apart; put {t['min_items_checked']} or more in its view"))
    # items
    seen_by: dict[str, list[str]] = {}
    if markers is not None:
        for cid, o in obs.items():
            for k in o.items(markers):
                seen_by.setdefault(k, []).append(cid)
    limit_m = t["item_offset_cm"] / 100
    if checked is not None:
        for k, ch in sorted(checked.checks.items(), key=lambda kv: kv[0]):
            d = ch.to_json()
            d["flagged"] = k in flagged
            d["suspect"] = ch.offset_m is not None and ch.offset_m > limit_m
            d["measured"] = np.round(world_centre(markers, k), 4).tolist()
            rep.items.append(d)
            if d["suspect"]:
                where = ", ".join(f"{round(v, 2) + 0.0:.2f}" for v in ch.seen_at)
                rep.findings.append(Finding("redo", k, f"the cameras see it {d['offset_cm']:.1f} cm from where the markers file "
                                            f"puts it (seen at {where}): measure it again (or it moved)"))
    if markers is None:
        rep.findings.append(Finding("warn", "room", "no markers file: the marker measurements and the cameras' agreement were not checked"))
    # agreement of the site calibrations on shared items
    shared = [k for k, who in seen_by.items() if len(who) >= 2 and k not in flagged]
    spreads = {}
    for k in shared:
        rays = [item_ray(at_obs[c], obs[c], k) for c in seen_by[k]]
        p = triangulate(rays)
        if p is not None:
            spreads[k] = rms(ray_distance(r, p) for r in rays)
    rep.agreement = {"items_shared": len(spreads)}
    if spreads:
        worst = max(spreads, key=spreads.get)
        rep.agreement.update(rms_spread_cm=round(rms(spreads.values()) * 100, 3), max_spread_cm=round(spreads[worst] * 100, 3),
                             worst_item=worst)
        med, odd = _disagreement({c: at_obs[c] for c in obs}, obs, shared, seen_by, t["camera_disagreement_cm"] / 100)
        for c, v in med.items():
            rep.cameras[c]["disagreement_cm"] = None if v is None else round(v * 100, 2)
        for c in odd:
            rep.findings.append(Finding("redo", f"camera {c}", "its rays miss the markers the other cameras see by "
                                        f"{rep.cameras[c]['disagreement_cm'] or 0:.1f} cm (limit {t['camera_disagreement_cm']} cm): "
                                        "run its intrinsics and extrinsics again"))
        if not odd and len(obs) == 2:
            both = [v for v in med.values() if v is not None]
            if both and max(both) > t["camera_disagreement_cm"] / 100:
                rep.findings.append(Finding("redo", "room", f"the two cameras disagree by {2 * max(both) * 100:.1f} cm on the markers "
                                            "they share; with two cameras the report cannot tell which one is wrong"))
    # coverage
    proc = {c.id: site.camera_model(room_id, c.id) for c in room.cameras}
    lo, hi = room.bounds.min, room.bounds.max
    counts, _, _ = coverage_grid(proc, lo, hi, cell_m)
    crossing = crossing_grid(proc, lo, hi, cell_m)
    shallow = (counts >= 2) & ~(crossing >= t["crossing_min_deg"])  # nan (fewer than two) is not >=
    n = counts.size
    rep.coverage = {"cell_m": cell_m, "top_m": min(COLUMN_TOP_M, hi[2]), "seen_by_2plus": round(float((counts >= 2).sum() / n), 4),
                    "seen_by_1plus": round(float((counts >= 1).sum() / n), 4), "seen_by_none": round(float((counts == 0).sum() / n), 4),
                    "crossing_min_deg": t["crossing_min_deg"], "seen_along_one_line": round(float(shallow.sum() / n), 4)}
    if len(room.cameras) < 2:
        rep.findings.append(Finding("warn", "room", "one camera: the tracker needs two views of a person for 3D positions"))
    elif rep.coverage["seen_by_2plus"] < t["coverage_2plus"]:
        rep.findings.append(Finding("warn", "room", f"only {rep.coverage['seen_by_2plus'] * 100:.0f} % of the floor is seen up to "
                                    f"{rep.coverage['top_m']:.1f} m by two or more cameras (target {t['coverage_2plus'] * 100:.0f} %): "
                                    "see coverage.png for where, and move or add a camera"))
    if rep.coverage["seen_along_one_line"] > t["crossing_poor_share"]:
        pairs = _shallow_pairs(proc, shallow, lo, hi, cell_m)
        rep.findings.append(Finding("warn", "room", f"{rep.coverage['seen_along_one_line'] * 100:.0f} % of the floor is seen only by "
                                    f"cameras whose sight lines cross there at under {t['crossing_min_deg']:g}° ({pairs}): two cameras facing each "
                                    "other across the room, or on one wall looking along it, place a person poorly along that line "
                                    "(purple in coverage.png); move one of them to another wall, or add a camera that looks across"))
    marks = {}
    if markers is not None:
        for k in seen_by:
            marks[k] = (world_centre(markers, k), k in flagged or any(i["item"] == k and i["suspect"] for i in rep.items))
    merged: dict[tuple[str, str], Finding] = {}
    for f in rep.findings:  # one finding per subject and level, its reasons joined
        key = (f.level, f.subject)
        merged[key] = Finding(f.level, f.subject, f"{merged[key].text}; and {f.text}") if key in merged else f
    order = {"redo": 0, "warn": 1}
    rep.findings = sorted(merged.values(), key=lambda f: order[f.level])
    extra = {"counts": counts, "shallow": shallow, "lo": lo, "hi": hi, "cell": cell_m, "cameras": proc, "markers": marks,
             "furniture": [(f.id, f.min, f.max) for f in room.furniture],
             "title": f"room {room_id}: {rep.coverage['seen_by_2plus'] * 100:.0f} % of the floor seen by 2+ cameras (0-{rep.coverage['top_m']:.1f} m)"}
    return rep, extra


def write_report(rep: RoomReport, extra: dict, out_dir: str | Path) -> dict[str, Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "report.json", "md": out / "report.md", "png": out / "coverage.png"}
    paths["json"].write_text(json.dumps(rep.to_json(), indent=2))
    paths["md"].write_text(rep.to_markdown(paths["png"].name))
    coverage_png(paths["png"], **extra)
    return paths
