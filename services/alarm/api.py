"""REST API of the alarm service: the history, and acknowledging / resolving with a bearer token.

Kept apart from the service shell so the dashboard (a later issue) can be added next to it.
"""
from __future__ import annotations

import hmac
from datetime import datetime, timezone
from typing import TYPE_CHECKING, Literal

from fastapi import APIRouter, Depends, HTTPException, Path, Query
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, Field

from services.common.schema import ALARM_KINDS, ALARM_STATES

from .lifecycle import TransitionError

if TYPE_CHECKING:
    from .service import AlarmService

State = Literal[ALARM_STATES]  # type: ignore[valid-type]
Kind = Literal[ALARM_KINDS]  # type: ignore[valid-type]


class Change(BaseModel):
    """One state change of an alarm."""

    t: float = Field(description="When it changed, UTC seconds since the epoch.")
    state: State = Field(description="The state it changed to.")
    reason: str = Field(description="Why, in words (e.g. 'on the floor for 60 s', 'acknowledged by ana').")
    by: str | None = Field(None, description="Who acknowledged or resolved it; null when a rule did.")
    track_id: int | None = Field(None, description="The tracked person, for fall and zone alarms (for a fall: the track on the body now).")
    track_ids: list[int] = Field(default_factory=list, description="Fall alarms: every track that carried it, in order (the tracker may "
                                 "follow one lying body with several ids over time; the alarm belongs to the body at its place).")
    x: float | None = Field(None, description="Room coordinates of the person, metres.")
    y: float | None = None
    z: float | None = Field(None, description="Height of the tracked point, metres.")


class AlarmOut(Change):
    """An alarm as it stands now (its latest change)."""

    alarm_id: str = Field(description="Stable id, e.g. fall-living-20261213T101502Z-3.")
    kind: Kind = Field(description="fall, zone (risky zone), inactivity or camera_offline (technical).")
    room: str
    started: float = Field(description="When the situation began (e.g. the person reached the floor), UTC epoch seconds.")
    created: float = Field(description="When the alarm was raised, UTC epoch seconds.")
    zone: str | None = Field(None, description="Risky zone id, for zone alarms.")
    camera: str | None = Field(None, description="Camera id, for camera_offline alarms.")


class AlarmDetail(AlarmOut):
    history: list[Change] = Field(description="Every change of this alarm, oldest first.")


class Action(BaseModel):
    by: str = Field("api", min_length=1, max_length=80, description="Who acts (a contact id or a name); recorded in the history.")


class Problem(BaseModel):
    detail: str


def parse_time(value: str | None, what: str) -> float | None:
    """Epoch seconds or an ISO 8601 time (UTC when it has no offset)."""
    if value is None or value == "":
        return None
    try:
        return float(value)
    except ValueError:
        pass
    try:
        dt = datetime.fromisoformat(value)
    except ValueError:
        raise HTTPException(422, f"{what}: {value!r} is neither epoch seconds nor an ISO 8601 time such as 2026-12-13T10:15:00+01:00") from None
    return (dt if dt.tzinfo else dt.replace(tzinfo=timezone.utc)).timestamp()


def alarm_routes(svc: "AlarmService") -> APIRouter:
    router = APIRouter(prefix="/alarms", tags=["alarms"])
    bearer = HTTPBearer(auto_error=False, description="The site's API token (secret `api_token`).")

    def authorised(cred: HTTPAuthorizationCredentials | None = Depends(bearer)) -> None:
        token = svc.api_token()
        if token is None:
            raise HTTPException(503, "acknowledging and resolving are disabled: no API token is configured "
                                     "(set ELDERCARE_API_TOKEN or the secret file api_token)")
        if cred is None or cred.scheme.lower() != "bearer":
            raise HTTPException(401, "missing bearer token (send Authorization: Bearer <token>)", headers={"WWW-Authenticate": "Bearer"})
        if not hmac.compare_digest(cred.credentials.encode(), token.encode()):
            raise HTTPException(401, "wrong bearer token", headers={"WWW-Authenticate": "Bearer"})

    def found(alarm_id: str) -> AlarmDetail:
        latest = svc.store.get(alarm_id)
        if latest is None:
            raise HTTPException(404, f"no alarm {alarm_id!r}")
        return AlarmDetail(**latest, history=svc.store.history(alarm_id))

    @router.get("", response_model=list[AlarmOut], summary="Alarms, newest first",
                description="Filter by state, room, kind and time: `since`/`until` (epoch seconds or ISO 8601) keep the alarms "
                            "active at some moment between them (changed at or after `since`, raised at or before `until`).",
                responses={422: {"model": Problem}})
    def list_alarms(state: State | None = Query(None, description="Only alarms now in this state."),
                    room: str | None = Query(None, description="Only alarms of this room."),
                    kind: Kind | None = Query(None, description="Only alarms of this kind."),
                    since: str | None = Query(None, description="Epoch seconds or ISO 8601."),
                    until: str | None = Query(None, description="Epoch seconds or ISO 8601."),
                    limit: int = Query(100, ge=1, le=1000)):
        if room is not None and room not in svc.engine.rooms:
            raise HTTPException(422, f"room: no room {room!r} in site {svc.site.site!r} (rooms: {', '.join(svc.engine.rooms)})")
        return svc.store.query(state=state, room=room, kind=kind, since=parse_time(since, "since"),
                               until=parse_time(until, "until"), limit=limit)

    @router.get("/{alarm_id}", response_model=AlarmDetail, summary="One alarm with its history", responses={404: {"model": Problem}})
    def get_alarm(alarm_id: str = Path(description="The alarm id.")):
        return found(alarm_id)

    def act(action: str):
        def endpoint(alarm_id: str = Path(description="The alarm id."), body: Action | None = None, _=Depends(authorised)):
            found(alarm_id)
            try:
                svc.act(alarm_id, action, (body or Action()).by)
            except KeyError:
                raise HTTPException(409, f"alarm {alarm_id} is closed; it cannot be {action}d") from None
            except TransitionError as exc:
                raise HTTPException(409, str(exc)) from None
            return found(alarm_id)
        return endpoint

    errors = {401: {"model": Problem}, 404: {"model": Problem}, 409: {"model": Problem}, 503: {"model": Problem}}
    router.post("/{alarm_id}/ack", response_model=AlarmDetail, responses=errors, summary="Acknowledge: a person answered",
                description="Needs `Authorization: Bearer <api_token>`. Allowed while suspected or confirmed.")(act("acknowledge"))
    router.post("/{alarm_id}/resolve", response_model=AlarmDetail, responses=errors, summary="Resolve: a carer closed it",
                description="Needs `Authorization: Bearer <api_token>`. Allowed while the alarm is open.")(act("resolve"))
    return router
