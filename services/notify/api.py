"""REST endpoints of notify: the notifications, Twilio's callbacks and the MMS map.

Twilio's requests are checked with ``twilio.request_validator.RequestValidator`` against the
auth token and the URL Twilio was given (``notify.public_base_url`` + path + query); a missing
or wrong ``X-Twilio-Signature`` gets 403.
"""
from __future__ import annotations

from typing import TYPE_CHECKING
from urllib.parse import parse_qsl

from fastapi import FastAPI, HTTPException, Query, Request, Response
from twilio.request_validator import RequestValidator
from twilio.twiml.voice_response import VoiceResponse

from services.common.httpguard import tokens_equal

from .maps import draw_map

if TYPE_CHECKING:
    from .service import NotifyService

FAILED_DELIVERY = ("failed", "undelivered")


async def twilio_params(request: Request, svc: "NotifyService") -> dict[str, str]:
    """The form Twilio posted, once its signature is checked (403 otherwise)."""
    body = (await request.body()).decode("utf-8", "replace")
    params = dict(parse_qsl(body, keep_blank_values=True))
    if not svc.auth_token or not svc.cfg.public_base_url:
        raise HTTPException(403, "Twilio callbacks need the auth token and notify.public_base_url")
    url = svc.cfg.public_base_url.rstrip("/") + request.url.path + (f"?{request.url.query}" if request.url.query else "")
    if not RequestValidator(svc.auth_token).validate(url, params, request.headers.get("X-Twilio-Signature", "")):
        svc.counters[("twilio-callback", "bad-signature")] += 1
        raise HTTPException(403, "invalid X-Twilio-Signature")
    return params


def twiml_response(vr: VoiceResponse) -> Response:
    return Response(str(vr), media_type="application/xml")


def add_routes(app: FastAPI, svc: "NotifyService") -> None:
    @app.get("/notifications", tags=["notify"], summary="Outbox rows: of one alarm, or the latest")
    def notifications(alarm: str | None = Query(None, description="alarm id"), limit: int = Query(200, ge=1, le=5000)):
        return {"notifications": [r.public() for r in svc.outbox.rows(alarm, limit)]}

    @app.post("/twilio/status", tags=["twilio"], summary="Twilio status callback of an SMS or a call")
    async def twilio_status(request: Request):
        params = await twilio_params(request, svc)
        sid = params.get("MessageSid") or params.get("CallSid")
        status = params.get("MessageStatus") or params.get("CallStatus")
        if not sid or not status:
            raise HTTPException(400, "expected MessageSid/MessageStatus or CallSid/CallStatus")
        code = params.get("ErrorCode")
        row = svc.outbox.set_delivery(sid, status, svc.clock(), int(code) if code and code.isdigit() else None)
        if row is None:
            return Response(status_code=204)
        if status in FAILED_DELIVERY:
            svc.delivery_failed(row)
        return Response(status_code=204)

    @app.post("/twilio/gather", tags=["twilio"], summary="Keypad answer of a call: 1 acknowledges the alarm")
    async def twilio_gather(request: Request, alarm: str = Query(...), contact: str = Query(...), step: str = Query("")):
        params = await twilio_params(request, svc)
        vr = VoiceResponse()
        lang = svc.core.by_id[contact].language if contact in svc.core.by_id else "en"
        voice = svc.texts.template(lang, "voice")
        if contact not in svc.core.by_id:
            vr.say(svc.texts.template(lang, "call_unknown_contact"), language=voice)
            return twiml_response(vr)
        case = svc.core.cases.get(alarm)
        if case is None or case.state != "confirmed":
            vr.say(svc.texts.template(lang, "call_closed"), language=voice)
            return twiml_response(vr)
        if params.get("Digits") == "1":
            if svc.acknowledge(alarm, contact):
                vr.say(svc.texts.template(lang, "call_thanks"), language=voice)
            else:
                vr.say(svc.texts.template(lang, "call_closed"), language=voice)
            return twiml_response(vr)
        again = f"{svc.cfg.public_base_url.rstrip('/')}{request.url.path}?{request.url.query}"
        gather = vr.gather(num_digits=1, action=again, method="POST", timeout=svc.cfg.gather_timeout_s)
        gather.say(svc.texts.template(lang, "call_retry") + " " + svc.texts.template(lang, "call_prompt"), language=voice)
        return twiml_response(vr)

    @app.get("/maps/{alarm_id}.png", tags=["notify"], summary="Drawn top-down map of an alarm (the MMS picture)",
             response_class=Response)
    def alarm_map(alarm_id: str, token: str = Query(...)):
        case = svc.core.cases.get(alarm_id)
        if case is None or not svc.auth_token or not tokens_equal(token, svc.map_token(alarm_id)):
            raise HTTPException(404, "no such map")
        try:
            room = svc.site.room(case.room)
        except KeyError:
            raise HTTPException(404, f"room {case.room!r} is not in the site configuration") from None
        return Response(draw_map(room, case.event.get("x"), case.event.get("y")), media_type="image/png")
