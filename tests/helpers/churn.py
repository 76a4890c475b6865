"""Identity churn on a tracker's output: what a tracker can do to the ids on a lying body.

``LegRaceMerge`` rewrites the tracks of one real run (``RoomPipeline``'s tracker output) as the
tracker did on a scene it had never seen: a second track is born on the lying body's legs, the
torso's track merges into that young one (which carries the torso's samples on), the young one
is lost a second later, and after a gap with no track a new id carries the body on. The
positions and heights are the tracker's own; only the ids and the births, merges and deaths
around them change.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from services.common.schema import Track


@dataclass
class LegRaceMerge:
    t_birth: float  # the leg track is born (the body's track is the lowest track then)
    t_merge: float  # the body's track merges into the leg track, which goes on with its samples
    t_die: float  # the leg track is lost
    t_new: float  # a new track carries the body on
    leg_offset: tuple[float, float] = (0.7, 0.0)  # where the legs are from the torso, x-y metres
    leg_id: int = 9001
    new_id: int = 9002
    body_id: int | None = None  # the body's track, found at t_birth
    merged: bool = False
    died: bool = False

    def apply(self, t: float, tracks: list[Track], lost: list[Track]) -> tuple[list[Track], list[Track]]:
        if t < self.t_birth:
            return tracks, lost
        if self.body_id is None:
            if not tracks:
                return tracks, lost
            self.body_id = min(tracks, key=lambda tr: tr.z).id
        body = next((tr for tr in tracks if tr.id == self.body_id), None)
        others = [tr for tr in tracks if tr.id != self.body_id]
        lost = [tr for tr in lost if tr.id != self.body_id]
        if body is None:
            return others, lost
        if t < self.t_merge:
            leg = dataclasses.replace(body, id=self.leg_id, x=body.x + self.leg_offset[0], y=body.y + self.leg_offset[1],
                                      age_s=t - self.t_birth)
            return others + [body, leg], lost
        if t < self.t_die:
            if not self.merged:
                self.merged = True
                lost = lost + [dataclasses.replace(body, merged_into=self.leg_id)]
            return others + [dataclasses.replace(body, id=self.leg_id, age_s=t - self.t_birth)], lost
        if not self.died:
            self.died = True
            return others, lost + [dataclasses.replace(body, id=self.leg_id, age_s=t - self.t_birth)]
        if t < self.t_new:
            return others, lost
        return others + [dataclasses.replace(body, id=self.new_id, age_s=t - self.t_new)], lost
