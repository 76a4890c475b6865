"""A low body at a place: what a fall alarm belongs to, whatever happens to the tracker's ids.

The tracker follows a lying body with one race or several (torso, legs), re-creates races on
it, merges them, and sometimes loses it for a while. None of that is the person getting up.
So the fall rule does not follow a track id: it follows an :class:`Incident`, a place where a
low body is (or was last) seen. Tracks join it, carry it, die, and others join it again; its
dwell runs from when a low body was first seen there and is never restarted by the tracker.

Membership is held on each track's watch (``TrackWatch.incident`` and ``role``):

- ``body``: the track is low and at the place; it is the evidence that somebody lies there;
- ``follower``: a track taken to be the person although it is not low (a new track born next
  to a lost body, or the standing track that swallowed a body's race after it rose): when it
  stays up, the person got up.

See docs/ALARMS.md ("The fall rule: a low body at a place") for every rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class Incident:
    """One place where a low body is (or was last) seen."""

    iid: int
    room: str
    x: float  # the place: where its main track saw the body (last)
    y: float
    z: float
    started: float  # the dwell runs from here: when a low body was first seen at the place
    last_low_t: float  # the last time a low body was seen here
    evidence_s: float = 0.0  # the longest any of its tracks had been followed (a phantom's is short)
    main: int | None = None  # the track whose position is the place (None: no track on it now)
    track_ids: list[int] = field(default_factory=list)  # every track that carried it, in order
    alarm: str | None = None  # the open fall alarm it raised
    handled: bool = False  # a carer closed its alarm while the body still lay there: raise no new one
    rest: bool = False  # it lies in an active rest zone: no alarm while it stays there
    lost_at: float | None = None  # when its last track left it (None while a track is on it)
    lost_by_death: bool = False  # that last track was reported dead by the tracker (not silent)

    def dist(self, x: float, y: float) -> float:
        return math.dist((self.x, self.y), (x, y))

    def follow(self, track_id: int) -> None:
        if track_id not in self.track_ids:
            self.track_ids.append(track_id)
