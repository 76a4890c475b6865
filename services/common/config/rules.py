"""Alarm rules and zones."""
from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from .base import Model


class FallRule(Model):
    floor_height_m: float = Field(0.45, gt=0.0, description="A track below this height (of its tracked point) counts as on the floor.")
    dwell_s: float = Field(60.0, gt=0.0, description="Time on the floor before a fall alarm is confirmed (paper: a minute).")
    hysteresis_m: float = Field(0.15, ge=0.0, description="A track must rise this far above the threshold to count as up again.")
    getup_s: float = Field(2.0, ge=0.0, description="Time above threshold + hysteresis needed to cancel or resolve.")
    lost_track_hold_s: float = Field(600.0, ge=0.0, description="A track lost while low keeps its alarm running for this long.")


class Zone(Model):
    id: str
    kind: Literal["rest", "risky"]
    min: tuple[float, float] = Field(description="Zone corner (x, y) in room coordinates, metres.")
    max: tuple[float, float]
    active: tuple[str, str] | None = Field(None, description="Risky zones: local time window HH:MM-HH:MM, e.g. ('23:00', '06:00').")
    dwell_s: float = Field(5.0, ge=0.0, description="Risky zones: time inside the window before an alert.")

    @model_validator(mode="after")
    def _check(self) -> "Zone":
        if self.min[0] >= self.max[0] or self.min[1] >= self.max[1]:
            raise ValueError("min must be below max in x and y")
        return self


class InactivityRule(Model):
    enabled: bool = True
    hours: float = Field(4.0, gt=0.0, description="Nobody seen for this long in daytime after someone was there.")
    daytime: tuple[str, str] = ("08:00", "22:00")


class CameraOfflineRule(Model):
    after_s: float = Field(120.0, gt=0.0, description="A camera offline this long raises a technical alert.")


class Rules(Model):
    fall: FallRule = FallRule()
    inactivity: InactivityRule = InactivityRule()
    camera_offline: CameraOfflineRule = CameraOfflineRule()
