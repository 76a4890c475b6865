"""Reliability settings: message limits, HTTP hardening, worker supervision and the room-watch rule.

See docs/RELIABILITY.md. Every value has a default that suits a flat with a few cameras; a
care provider with bigger rooms raises the message limits, never removes them.
"""
from __future__ import annotations

from pydantic import Field, field_validator

from .base import Model


class MessageLimits(Model):
    """What one bus message may hold; anything beyond is rejected by ``decode`` (counted, logged)."""

    max_header_bytes: int = Field(1 << 20, ge=1024, le=16 << 20, description="Largest JSON header of a message.")
    max_json_depth: int = Field(16, ge=4, le=64, description="Deepest nesting of the JSON header (objects and lists).")
    max_blobs: int = Field(8, ge=1, le=64, description="Binary blobs per message.")
    max_races: int = Field(16, ge=1, le=256, description="Races (people hypotheses) per masks or colour-models message.")
    max_tracks: int = Field(64, ge=1, le=1024, description="Tracks (and lost tracks) per tracks message.")
    max_list: int = Field(1024, ge=16, le=1 << 20, description="Items of any other list field of a message.")
    max_string: int = Field(1000, ge=64, le=1 << 20, description="Characters of a string field of a message.")
    max_mask_bits: int = Field(1 << 26, ge=1 << 16, le=1 << 30,
                               description="Bits of all the masks of one masks message together (width x height x (1 + races)).")


class HttpConfig(Model):
    """HTTP hardening of every service."""

    max_body_bytes: int = Field(64 * 1024, ge=1024, le=64 << 20, description="Largest request body; larger ones get 413 before anything reads them.")
    allowed_hosts: list[str] = Field(default_factory=list,
                                     description="Extra Host header names or addresses the services answer to (the box's own names, "
                                                 "addresses and localhost always are); '*' turns the check off.")
    min_token_chars: int = Field(32, ge=16, le=256, description="Shortest bearer token a service starts with.")

    @field_validator("allowed_hosts")
    @classmethod
    def _hosts(cls, v: list[str]) -> list[str]:
        for h in v:
            if not h or any(c in h for c in "/ \t@"):
                raise ValueError(f"{h!r} is not a host name or address")
        return [h.lower() for h in v]


class Supervision(Model):
    """Worker and subscription threads: heartbeats, restarts."""

    stall_s: float = Field(5.0, ge=1.0, le=300.0, description="A worker whose last heartbeat is older than this is stalled (not ready).")
    restart_delay_s: float = Field(1.0, ge=0.05, le=60.0, description="Wait before restarting a thread that died (doubles per death, up to 30 s).")


class Watching(Model):
    """When a room counts as not watched, and who hears of it (see docs/RELIABILITY.md)."""

    tracker_silent_s: float = Field(60.0, ge=5.0, le=3600.0, description="A room whose tracker sent nothing for this long is not watched.")
    alarm_gone_s: float = Field(60.0, ge=5.0, le=3600.0, description="notify: the alarm service missing from Zenoh liveliness this long means no room is watched.")
    heartbeat_url: str | None = Field(None, description="Dead man's switch: GET this URL every heartbeat_period_s while every room is watched "
                                                        "(Uptime Kuma / healthchecks.io push URL).")
    heartbeat_period_s: float = Field(60.0, ge=1.0, le=3600.0)
    heartbeat_timeout_s: float = Field(10.0, gt=0.0, le=60.0)

    @field_validator("heartbeat_url")
    @classmethod
    def _url(cls, v: str | None) -> str | None:
        if v is not None and not v.startswith(("http://", "https://")):
            raise ValueError(f"heartbeat_url must start with http:// or https:// (got {v!r})")
        return v


class Reliability(Model):
    messages: MessageLimits = MessageLimits()
    http: HttpConfig = HttpConfig()
    supervision: Supervision = Supervision()
    watching: Watching = Watching()
