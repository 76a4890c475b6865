"""The rules' readings of the world: a person's height over time, and where zones are.

:class:`FallDetector` reads one track sample by sample. The paper's rule is "close to the floor
for a minute"; trackers are noisy, so the detector reads the *median* position over a short
window (``smoothing_s``) and applies a Schmitt trigger to its height:

- it goes **low** when the median height has stayed below ``floor_height_m`` for ``settle_s`` —
  or at once on a
  *fast descent* (a drop of more than ``fast_descent_m`` within ``fast_descent_s`` ending below
  the floor threshold, judged on the median of the last five samples so outliers are not a fall).
  A fast descent is provisional: unless the median then settles below the threshold within
  ``smoothing_s + settle_s + 0.5`` s, it is *withdrawn* (a quick crouch, not a fall);
- it goes **up** again only after the median height has stayed above
  ``floor_height_m + hysteresis_m`` for ``getup_s``.

Between the two levels nothing changes, so a few noisy samples at the threshold do nothing.
``low_since`` is when the person reached the floor: the first raw sample below the threshold in
the window that made the detector go low (the dwell runs from there).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from services.common.config.rules import FallRule, Zone

from .windows import TimeWindow


class FallDetector:
    """One track's height, read through a median filter and a Schmitt trigger."""

    def __init__(self, rule: FallRule, floor_m: float):
        self.rule = rule
        self.floor = floor_m
        self.up_level = floor_m + rule.hysteresis_m
        self._horizon = max(rule.smoothing_s + rule.settle_s, rule.fast_descent_s)
        self._t: deque[float] = deque()
        self._xyz: deque[tuple[float, float, float]] = deque()
        self.low = False
        self.low_since: float | None = None
        self.low_reason = ""
        self.up_since: float | None = None
        self.below_since: float | None = None  # the median height is below the threshold since
        self.provisional_until: float | None = None  # a fast descent not yet borne out by the median
        self.withdrawn = False  # this very sample withdrew a provisional low
        self.position = (0.0, 0.0, 0.0)  # median (x, y, z) over the smoothing window
        self.last_z = 0.0
        self.recent_z = 0.0  # median height of the last five samples

    def update(self, t: float, x: float, y: float, z: float) -> bool:
        """Take one sample; returns False (and ignores it) when it is older than the last one."""
        if self._t and t < self._t[-1]:
            return False
        self.withdrawn = False
        self._t.append(t)
        self._xyz.append((x, y, z))
        while self._t[0] < t - self._horizon:
            self._t.popleft()
            self._xyz.popleft()
        ts = np.fromiter(self._t, float, len(self._t))
        xyz = np.array(self._xyz, dtype=float)
        smooth = ts >= t - self.rule.smoothing_s
        self.position = tuple(float(v) for v in np.median(xyz[smooth], axis=0))
        self.last_z = float(z)
        self.recent_z = float(np.median(xyz[-5:, 2]))
        zf = self.position[2]

        if zf > self.up_level:
            self.up_since = t if self.up_since is None else self.up_since
        else:
            self.up_since = None
        if zf < self.floor:
            self.below_since = t if self.below_since is None else self.below_since
        else:
            self.below_since = None

        settled = self.below_since is not None and t - self.below_since >= self.rule.settle_s
        if not self.low:
            zs = xyz[:, 2]
            recent = self.recent_z
            in_descent = ts >= t - self.rule.fast_descent_s
            top = int(np.argmax(np.where(in_descent, zs, -np.inf)))
            if recent < self.floor and zs[top] - recent > self.rule.fast_descent_m:
                self._go_low(ts[top:], zs[top:], "fast descent to the floor")
                self.provisional_until = t + self.rule.smoothing_s + self.rule.settle_s + 0.5
            elif settled:
                since = ts >= self.below_since - self.rule.smoothing_s
                self._go_low(ts[since], zs[since], f"below {self.floor:.2f} m")
        elif self.provisional_until is not None and settled:
            self.provisional_until = None
        elif self.provisional_until is not None and t >= self.provisional_until:
            self._go_up()
            self.withdrawn = True
        elif self.up_since is not None and t - self.up_since >= self.rule.getup_s:
            self._go_up()
        return True

    def _go_up(self) -> None:
        self.low, self.low_since, self.low_reason, self.provisional_until = False, None, "", None

    def _go_low(self, ts: np.ndarray, zs: np.ndarray, reason: str) -> None:
        below = np.flatnonzero(zs < self.floor)
        self.low = True
        self.up_since = None  # the median lags a fast descent: being up counts only from here on
        self.low_since = float(ts[below[0]]) if below.size else float(ts[-1])
        self.low_reason = reason

    def up_for(self, t: float) -> float:
        """Seconds the (median) height has been clearly above the floor band; 0 when it is not."""
        return 0.0 if self.up_since is None else t - self.up_since

    @property
    def where(self) -> tuple[float, float, float]:
        """Where to say the person is: median (x, y), and the height of the last few samples (the median lags a fall)."""
        return self.position[0], self.position[1], self.recent_z

    @property
    def near_floor(self) -> bool:
        """Low, or on the way down: what a track lost at this moment is taken to be."""
        return self.low or min(self.last_z, self.position[2]) < self.up_level


@dataclass(frozen=True)
class ActiveZone:
    zone: Zone
    window: TimeWindow | None

    def contains(self, x: float, y: float) -> bool:
        z = self.zone
        return z.min[0] <= x <= z.max[0] and z.min[1] <= y <= z.max[1]

    def active(self, t: float) -> bool:
        return self.window is None or self.window.contains(t)


class ZoneMap:
    """A room's rest, risky and door zones, with their time windows in the site's timezone."""

    def __init__(self, zones: list[Zone], tz: str):
        made = [ActiveZone(z, TimeWindow.parse(z.active, tz) if z.active else None) for z in zones]
        self.rest = [z for z in made if z.zone.kind == "rest"]
        self.risky = [z for z in made if z.zone.kind == "risky"]
        self.doors = [z for z in made if z.zone.kind == "door"]

    def door(self, x: float, y: float) -> str | None:
        """The id of the door zone that holds (x, y), if any."""
        return next((z.zone.id for z in self.doors if z.contains(x, y)), None)

    def rest_zone(self, x: float, y: float, t: float) -> str | None:
        """The id of the active rest zone that holds (x, y), if any."""
        for z in self.rest:
            if z.contains(x, y) and z.active(t):
                return z.zone.id
        return None

    def risky_zones(self, x: float, y: float, t: float) -> set[str]:
        return {z.zone.id for z in self.risky if z.contains(x, y) and z.active(t)}

    def risky_zone(self, zone_id: str) -> ActiveZone | None:
        """The risky zone ``zone_id``; None where the site has none of that id (an alarm restored from before an edit)."""
        return next((z for z in self.risky if z.zone.id == zone_id), None)
