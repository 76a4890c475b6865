"""The ``mqtt`` section of the site: the Home Assistant bridge (docs/HOME_ASSISTANT.md). Off by default.

The broker password is a secret (``mqtt_password``: ``ELDERCARE_MQTT_PASSWORD``, its ``_FILE``
or ``$ELDERCARE_SECRETS_DIR/mqtt_password``), never a key of the site file.
"""
from __future__ import annotations

import re

from pydantic import Field, field_validator, model_validator

from .base import Model

_TOPIC = re.compile(r"^[A-Za-z0-9_-]+(/[A-Za-z0-9_-]+)*$")  # no wildcards, no '$', no empty levels


class MqttConfig(Model):
    enabled: bool = Field(False, description="Run the MQTT bridge (eldercare mqtt) and put it in the generated compose file.")
    host: str = Field("127.0.0.1", min_length=1, description="The MQTT broker (e.g. the Mosquitto add-on of Home Assistant).")
    port: int | None = Field(None, ge=1, le=65535, description="Broker port (default 1883, or 8883 with tls).")
    tls: bool = Field(False, description="Connect with TLS (the system's CA store unless ca_file is given).")
    ca_file: str | None = Field(None, description="CA certificate (PEM) of the broker, for tls; relative to the site file.")
    tls_insecure: bool = Field(False, description="With tls: do not check the broker's host name (a self-signed test broker only).")
    username: str | None = Field(None, min_length=1, description="Broker user; its password is the secret mqtt_password.")
    client_id: str | None = Field(None, min_length=1, max_length=64, description="MQTT client id (default eldercare-<site>).")
    topic_prefix: str = Field("eldercare", description="First level(s) of every state and command topic: <topic_prefix>/<site>/...")
    discovery_prefix: str = Field("homeassistant", description="Home Assistant's discovery prefix (its MQTT integration setting).")
    birth_topic: str = Field("homeassistant/status", description="Home Assistant's birth/last-will topic: 'online' there re-sends discovery and state.")
    keepalive_s: int = Field(30, ge=5, le=600, description="MQTT keepalive; a dead broker is noticed within about 1.5x this.")
    publish_positions: bool = Field(False, description="Also publish where each tracked person is (room coordinates). Off: people count only.")
    ack_by: str = Field("home-assistant", min_length=1, max_length=80, description="Who the alarm history names when the Acknowledge button is pressed.")
    stale_s: float = Field(10.0, gt=0.0, description="A camera or service silent this long counts as offline.")

    @field_validator("topic_prefix", "discovery_prefix", "birth_topic")
    @classmethod
    def _topic(cls, v: str) -> str:
        if not _TOPIC.match(v):
            raise ValueError(f"{v!r} is not a plain MQTT topic (levels of letters, digits, '_' and '-' separated by '/'; no '+', '#', '$')")
        return v

    @model_validator(mode="after")
    def _tls(self) -> "MqttConfig":
        if (self.ca_file or self.tls_insecure) and not self.tls:
            raise ValueError("ca_file and tls_insecure need tls: true")
        return self

    @property
    def broker_port(self) -> int:
        return self.port or (8883 if self.tls else 1883)
