"""Contacts, escalation and notification channels."""
from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from .base import Model

Channel = Literal["sms", "call", "webhook", "console"]


class Contact(Model):
    id: str
    name: str
    phone: str | None = Field(None, description="E.164 phone number, e.g. +34600111222.")
    webhook_url: str | None = None
    language: str = "en"
    channels: list[Channel] = Field(default_factory=lambda: ["sms"])

    @field_validator("phone")
    @classmethod
    def _e164(cls, v: str | None) -> str | None:
        if v is not None and not (v.startswith("+") and v[1:].isdigit() and 8 <= len(v) <= 16):
            raise ValueError("expected an E.164 number such as +34600111222")
        return v


class Escalation(Model):
    step_timeout_s: float = Field(300.0, gt=0.0, description="Move to the next contact when nobody acknowledged within this time.")
    max_rounds: int = Field(3, ge=1, description="Times the whole contact list is gone through.")


class NotifyConfig(Model):
    twilio_from: str | None = Field(None, description="Twilio number that sends SMS and calls.")
    twilio_base_url: str | None = Field(None, description="Override of Twilio's API base URL (tests use a local fake).")
    public_base_url: str | None = Field(None, description="Public URL of the notify service, for Twilio callbacks and MMS maps.")
    alarm_api_url: str | None = Field(None, description="URL of the alarm service (keypad acknowledgement).")
    languages: dict[str, dict[str, str]] = Field(default_factory=dict, description="Message templates per language.")
