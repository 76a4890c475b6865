"""Alarm rules and zones (see docs/ALARMS.md for how the alarm service applies them)."""
from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, field_validator, model_validator

from .base import Model

_HHMM = re.compile(r"^([01]\d|2[0-3]):[0-5]\d$")


def _check_window(v: tuple[str, str] | None) -> tuple[str, str] | None:
    if v is None:
        return v
    for s in v:
        if not _HHMM.match(s):
            raise ValueError(f"{s!r} is not a local time HH:MM between 00:00 and 23:59")
    if v[0] == v[1]:
        raise ValueError("a time window needs a start and an end that differ")
    return v


class FallRule(Model):
    floor_height_m: float = Field(0.45, gt=0.0, description="A track below this height (of its tracked point) counts as on the floor.")
    dwell_s: float = Field(60.0, gt=0.0, description="Time on the floor before a fall alarm is confirmed (paper: a minute).")
    hysteresis_m: float = Field(0.15, ge=0.0, description="A track must rise this far above the threshold to count as up again.")
    getup_s: float = Field(2.0, ge=0.0, description="Time above threshold + hysteresis needed to cancel or resolve.")
    lost_min_age_s: float = Field(4.0, ge=0.0, description="A track lost on its way down (not yet low) opens a fall alarm only if it was followed for at "
                                  "least this long (a race born on a ghost lives a few seconds and sinks as the ghost heals); a suspected fall "
                                  "whose track the tracker reports dead younger than this is cancelled (a race on a ghost went low and died; not when the tracker goes silent).")
    lost_track_hold_s: float = Field(600.0, ge=0.0, description="A track lost while low keeps waiting this long for the person to reappear nearby "
                                     "(a new track born there that stands up cancels or resolves the alarm); the alarm itself stays open "
                                     "until the person is seen up or a carer closes it.")
    smoothing_s: float = Field(1.0, gt=0.0, le=10.0, description="The rule reads a track's position as the median of its samples over this window (robust to tracker noise).")
    settle_s: float = Field(1.0, ge=0.0, le=10.0, description="The median height must stay below the threshold this long before the alarm is suspected (a fast descent skips this).")
    fast_descent_m: float = Field(0.6, gt=0.0, description="A drop of more than this much into the floor band ...")
    fast_descent_s: float = Field(1.5, gt=0.0, description="... within this time makes the alarm suspected at once.")
    adopt_radius_m: float = Field(1.0, gt=0.0, description="A new track born this close to where a low track was lost is taken to be the same person.")
    merge_radius_m: float = Field(1.5, gt=0.0, description="A low track this close to the place of a low body (where its main track is, or "
                                  "was last seen) is the same body, one incident and one alarm, whatever its id (a lying body is long; the "
                                  "tracker may follow it with several tracks, re-create them and merge them).")
    visitor_after_s: float = Field(5.0, ge=0.0, description="A track followed before a low body was seen at a place, that goes low there "
                                   "only this much later, is someone who came to it (a helper kneeling): its getting up does not end the alarm.")
    track_timeout_s: float = Field(5.0, gt=0.0, description="A track not reported for this long is treated as lost (e.g. the tracker stopped).")


class Zone(Model):
    id: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_-]*$")
    kind: Literal["rest", "risky", "door"] = Field(description="rest: lying there is normal (bed, sofa); risky: an alert after dwell_s inside the "
                                                   "active window; door: where people leave the room (a track lost there while on its "
                                                   "way down left; only one lost after it lay low opens a fall alarm).")
    min: tuple[float, float] = Field(description="Zone corner (x, y) in room coordinates, metres.")
    max: tuple[float, float]
    active: tuple[str, str] | None = Field(None, description="Local time window HH:MM-HH:MM in the site's timezone, e.g. ('23:00', '06:00'); "
                                           "None: always. Risky zones alert only inside it; rest zones excuse lying only inside it.")
    dwell_s: float = Field(5.0, ge=0.0, description="Risky zones: time inside the window before an alert.")

    @field_validator("active")
    @classmethod
    def _active(cls, v):
        return _check_window(v)

    @model_validator(mode="after")
    def _check(self) -> "Zone":
        if self.min[0] >= self.max[0] or self.min[1] >= self.max[1]:
            raise ValueError("min must be below max in x and y")
        return self


class InactivityRule(Model):
    enabled: bool = True
    hours: float = Field(4.0, gt=0.0, description="Nobody seen anywhere in the site for this many daytime hours after someone was seen.")
    daytime: tuple[str, str] = Field(("08:00", "22:00"), description="Local time window HH:MM-HH:MM whose hours count towards inactivity.")

    @field_validator("daytime")
    @classmethod
    def _daytime(cls, v):
        return _check_window(v)


class CameraOfflineRule(Model):
    after_s: float = Field(120.0, gt=0.0, description="A camera offline (or silent) this long raises a technical alert.")


class Rules(Model):
    fall: FallRule = FallRule()
    inactivity: InactivityRule = InactivityRule()
    camera_offline: CameraOfflineRule = CameraOfflineRule()
