"""Score tracks against simulator ground truth.

Per frame, tracks are matched one-to-one to the people in the room (brute force over
assignments, nearest first, gated at ``gate_m`` in 3D). Reported:
- 3D error of matched tracks against each person's torso centre (median, p95, max);
- the fraction of frames each person is tracked (after ``grace_s`` from entering);
- identity switches: a person's matched track changes and the new one holds for ``hold_s``
  (a one-frame swap while two people touch is an ambiguity of the matching, not a switch);
- false tracks: tracks matched to nobody, as track-seconds, and the longest such track; of
  those, *duplicates* lie on a person's body (within ``ON_BODY_M`` in x-y of the line from
  their head through their centroid to as far beyond it, about their feet, and no higher than
  their head: a second race on the legs of someone lying down), and *phantoms* on nobody
  (the longest phantom is the longest time a track spent off every body).
The first ``warmup_s`` (2 s) are not scored: capture learns its background then, and anyone in
view at start leaves a short-lived ghost (docs/TRACKER.md).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

ON_BODY_M = 0.35  # the tracker's claim radius


@dataclass
class Score:
    frames: int = 0
    errors: list[float] = field(default_factory=list)
    xy_errors: list[float] = field(default_factory=list)
    z_errors: list[float] = field(default_factory=list)
    tracked: dict[str, list[bool]] = field(default_factory=dict)
    switches: dict[str, int] = field(default_factory=dict)
    false_track_s: float = 0.0
    longest_false_s: float = 0.0
    duplicate_track_s: float = 0.0
    longest_phantom_s: float = 0.0
    z_by_posture: dict[str, list[float]] = field(default_factory=dict)
    switch_log: list[tuple] = field(default_factory=list)  # (t, person, old track, new track)

    def summary(self) -> dict:
        e = np.array(self.errors) if self.errors else np.array([np.nan])
        return {
            "frames": self.frames,
            "median_error_m": round(float(np.median(e)), 4),
            "p95_error_m": round(float(np.percentile(e, 95)), 4),
            "max_error_m": round(float(np.max(e)), 4),
            "median_xy_error_m": round(float(np.median(self.xy_errors)), 4) if self.xy_errors else None,
            "median_z_bias_m": round(float(np.median(self.z_errors)), 4) if self.z_errors else None,
            "tracked_fraction": {p: round(float(np.mean(v)), 4) for p, v in self.tracked.items() if v},
            "identity_switches": dict(self.switches),
            "false_track_s": round(self.false_track_s, 2),
            "longest_false_track_s": round(self.longest_false_s, 2),
            "duplicate_track_s": round(self.duplicate_track_s, 2),
            "longest_phantom_s": round(self.longest_phantom_s, 2),
            "track_z_by_posture": {k: {"median": round(float(np.median(v)), 3), "p5": round(float(np.percentile(v, 5)), 3),
                                        "p95": round(float(np.percentile(v, 95)), 3)} for k, v in self.z_by_posture.items()},
        }


def _match(people: np.ndarray, tracks: np.ndarray, gate: float) -> list[tuple[int, int]]:
    """Best one-to-one assignment (minimum total distance) within the gate."""
    if not len(people) or not len(tracks):
        return []
    d = np.linalg.norm(people[:, None] - tracks[None], axis=2)
    best, best_cost = [], np.inf
    n = min(len(people), len(tracks))
    for ps in itertools.permutations(range(len(people)), n) if len(people) >= len(tracks) else [tuple(range(len(people)))]:
        for ts in itertools.permutations(range(len(tracks)), n):
            pairs = [(p, t) for p, t in zip(ps, ts) if d[p, t] < gate]
            cost = sum(d[p, t] for p, t in pairs) + gate * (n - len(pairs))
            if cost < best_cost:
                best, best_cost = pairs, cost
        if len(people) < len(tracks):
            break
    return best


def on_body(track: np.ndarray, person: dict) -> bool:
    """The track lies on the person's body (see the module docstring)."""
    head = np.asarray(person.get("head") or person["torso"], float)
    centre = np.asarray(person.get("centroid") or person["torso"], float)
    a, b = head[:2], 2 * centre[:2] - head[:2]
    ab = b - a
    u = 0.0 if not ab.any() else float(np.clip(np.dot(track[:2] - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return bool(np.linalg.norm(track[:2] - (a + u * ab)) <= ON_BODY_M and track[2] <= head[2] + 0.2)


class Evaluator:
    def __init__(self, gate_m: float = 0.75, grace_s: float = 1.0, hold_s: float = 0.5, warmup_s: float = 2.0):
        self.gate = gate_m
        self.warmup = warmup_s
        self.hold = hold_s
        self._pending: dict[str, tuple[int, float]] = {}
        self.grace = grace_s
        self.score = Score()
        self._last_id: dict[str, int] = {}
        self._entered: dict[str, float] = {}
        self._false_since: dict[int, float] = {}
        self._phantom_since: dict[int, float] = {}
        self._dt = None
        self._t_prev = None

    def add(self, t: float, tracks: list[dict], truth: list[dict]) -> None:
        """tracks: dicts with id, x, y, z; truth: dicts with id, torso, posture, in_room."""
        if t < self.warmup:
            return
        s = self.score
        s.frames += 1
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        present = [p for p in truth if p.get("in_room", True)]
        for p in present:
            self._entered.setdefault(p["id"], t)
        P = np.array([p["torso"] for p in present], float).reshape(-1, 3)
        T = np.array([[tr["x"], tr["y"], tr["z"]] for tr in tracks], float).reshape(-1, 3)
        pairs = _match(P, T, self.gate)
        matched_people = {p for p, _ in pairs}
        matched_tracks = {k for _, k in pairs}
        for p, k in pairs:
            person, track = present[p], tracks[k]
            s.errors.append(float(np.linalg.norm(P[p] - T[k])))
            s.xy_errors.append(float(np.linalg.norm(P[p, :2] - T[k, :2])))
            s.z_errors.append(float(T[k, 2] - P[p, 2]))
            s.z_by_posture.setdefault(person.get("posture", "?"), []).append(float(T[k, 2]))
            pid, tid = person["id"], track["id"]
            s.switches.setdefault(pid, 0)
            last = self._last_id.get(pid)
            if last is None or last == tid:
                self._last_id[pid] = tid
                self._pending.pop(pid, None)
                continue
            cand, since = self._pending.get(pid, (tid, t))
            if cand != tid:
                cand, since = tid, t
            self._pending[pid] = (cand, since)
            if t - since >= self.hold - 1e-9:
                s.switches[pid] += 1
                s.switch_log.append((round(since, 2), pid, last, tid))
                self._last_id[pid] = tid
                self._pending.pop(pid)
        for i, person in enumerate(present):
            if t - self._entered[person["id"]] >= self.grace:
                s.tracked.setdefault(person["id"], []).append(i in matched_people)
        for k, track in enumerate(tracks):
            if k in matched_tracks:
                self._false_since.pop(track["id"], None)
                self._phantom_since.pop(track["id"], None)
                continue
            since = self._false_since.setdefault(track["id"], t)
            s.false_track_s += dt
            s.longest_false_s = max(s.longest_false_s, t - since)
            if any(on_body(T[k], person) for person in present):
                s.duplicate_track_s += dt
                self._phantom_since.pop(track["id"], None)
            else:
                s.longest_phantom_s = max(s.longest_phantom_s, t - self._phantom_since.setdefault(track["id"], t))
        ids = {tr["id"] for tr in tracks}
        for since in (self._false_since, self._phantom_since):
            for tid in set(since) - ids:
                since.pop(tid)
