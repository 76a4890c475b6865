"""Contacts, escalation and notification channels (see docs/NOTIFY.md)."""
from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from .base import Model

Channel = Literal["sms", "call", "webhook", "console"]
AlarmKind = Literal["fall", "zone", "inactivity", "camera_offline", "not_watching"]


class Contact(Model):
    id: str
    name: str
    phone: str | None = Field(None, description="E.164 phone number, e.g. +34600111222.")
    webhook_url: str | None = None
    language: str = "en"
    channels: list[Channel] = Field(default_factory=lambda: ["sms"])
    technical: bool = Field(False, description="Receives technical alerts (camera offline). With no technical contact, the first contact does.")

    @field_validator("phone")
    @classmethod
    def _e164(cls, v: str | None) -> str | None:
        if v is not None and not (v.startswith("+") and v[1:].isdigit() and 8 <= len(v) <= 16):
            raise ValueError("expected an E.164 number such as +34600111222")
        return v

    @model_validator(mode="after")
    def _addresses(self) -> "Contact":
        if not self.channels:
            raise ValueError("a contact needs at least one channel")
        if ("sms" in self.channels or "call" in self.channels) and not self.phone:
            raise ValueError("channels sms and call need a phone number")
        if "webhook" in self.channels and not self.webhook_url:
            raise ValueError("channel webhook needs a webhook_url")
        return self


class KindPolicy(Model):
    """What an alarm of one kind does once it is confirmed."""

    mode: Literal["escalate", "technical", "ignore"] = Field(
        "escalate", description="escalate: the contact list in order until acknowledged; technical: one message to the technical contacts; ignore: nothing.")
    calls: bool = Field(True, description="Whether voice calls are placed for this kind (False: only the contacts' other channels).")


def _default_policies() -> dict[str, KindPolicy]:
    return {"fall": KindPolicy(), "zone": KindPolicy(), "inactivity": KindPolicy(),
            "camera_offline": KindPolicy(mode="technical", calls=False),
            "not_watching": KindPolicy(calls=False)}  # a room nobody watches: escalated by SMS until acknowledged


class Escalation(Model):
    step_timeout_s: float = Field(300.0, gt=0.0, description="Move to the next contact when nobody acknowledged within this time.")
    max_rounds: int = Field(3, ge=1, description="Times the whole contact list is gone through.")
    policies: dict[AlarmKind, KindPolicy] = Field(default_factory=_default_policies, description="Per alarm kind: escalate, technical or ignore.")

    @field_validator("policies")
    @classmethod
    def _all_kinds(cls, v: dict[str, KindPolicy]) -> dict[str, KindPolicy]:
        return {**_default_policies(), **v}


class NotifyConfig(Model):
    twilio_from: str | None = Field(None, description="Twilio number that sends SMS and calls.")
    twilio_base_url: str | None = Field(None, description="Override of Twilio's API base URL (tests use a local fake).")
    public_base_url: str | None = Field(None, description="Public URL of the notify service, for Twilio callbacks and MMS maps.")
    alarm_api_url: str | None = Field(None, description="URL of the alarm service (keypad acknowledgement); default http://<services.alarm host>:<port>.")
    languages: dict[str, dict[str, str]] = Field(default_factory=dict, description="Message templates per language (override the built-in en/es texts).")
    resident: str | None = Field(None, description="Who lives here, as the messages name them (e.g. 'Grandma Rosa'); notify never takes a name from the bus.")
    mms_map: bool = Field(True, description="With public_base_url: attach a drawn top-down map of the room (never a camera image) to alarm SMS.")
    call_repeats: int = Field(2, ge=1, le=5, description="Times a voice call speaks the message.")
    gather_timeout_s: int = Field(8, ge=1, le=60, description="Seconds a call waits for the keypad after the message.")
    request_timeout_s: float = Field(10.0, gt=0.0, description="Timeout of one request to Twilio, a webhook or the alarm service.")
    closing_check_s: float = Field(600.0, gt=0.0, description="A cancel, resolve or acknowledgement from the bus stops an escalation only once "
                                   "the alarm service's REST API confirms it; while the API cannot be asked the escalation goes on, and the "
                                   "event is asked about again for this long, then dropped (the alarm stays escalated).")
    catch_up_s: float = Field(30.0, gt=0.0, description="The bus keeps no history: every this many seconds (and at start) notify asks the alarm service "
                              "for its confirmed alarms and handles any it has not heard of (confirmed while notify was down, before its "
                              "subscription reached the router, or lost on the way).")
    retry_initial_s: float = Field(1.0, gt=0.0, description="First retry delay after 429, 5xx or a network error; doubles each attempt.")
    retry_max_s: float = Field(120.0, gt=0.0, description="Largest retry delay.")
    max_attempts: int = Field(12, ge=1, description="Attempts of one notification before it is recorded as failed.")
    senders: int = Field(4, ge=1, le=32, description="Notifications sent in parallel.")
    dry_run: bool = Field(False, description="Never send SMS or calls, only log them (also the case without Twilio credentials).")

    @model_validator(mode="after")
    def _urls(self) -> "NotifyConfig":
        for name in ("twilio_base_url", "public_base_url", "alarm_api_url"):
            v = getattr(self, name)
            if v is not None and not v.startswith(("http://", "https://")):
                raise ValueError(f"{name} must start with http:// or https:// (got {v!r})")
        if self.retry_max_s < self.retry_initial_s:
            raise ValueError("retry_max_s must not be below retry_initial_s")
        return self
