"""The bridge's MQTT connection: paho-mqtt's threaded client, which fits the services' threads.

paho runs its network loop in a thread of its own (``loop_start``), reconnects by itself with a
back-off (1 s doubling to ``RECONNECT_MAX_S``, so a broker that is back is reached within that)
and calls us back on that thread; the callbacks here only record and hand over (the bridge's
workers do the publishing).  The bridge's availability topic is its last will, so Home Assistant
marks every entity unavailable when the bridge dies or loses the broker.

A refused login is kept as a one-line reason naming the broker and what to check; the bridge is
not ready while it holds.  Passwords are passed in and never logged.
"""
from __future__ import annotations

import logging
import ssl
import threading
from pathlib import Path
from typing import Callable

import paho.mqtt.client as paho

from services.common.config.mqtt import MqttConfig
from services.common.throttle import LogThrottle

log = logging.getLogger(__name__)
RECONNECT_MAX_S = 4
AUTH_CODES = {4, 5, 134, 135}  # MQTT 3.1.1: bad user name or password, not authorised; MQTT 5: the same two


class Broker:
    def __init__(self, cfg: MqttConfig, client_id: str, will_topic: str, password: str | None, base_dir: Path = Path("."),
                 on_connect: Callable[[], None] | None = None, on_message: Callable[[str, bytes, bool], None] | None = None):
        self.cfg, self.where = cfg, f"{cfg.host}:{cfg.broker_port}"
        self.will_topic = will_topic
        self.on_connect, self.on_message = on_connect, on_message
        self.connected = threading.Event()
        self.error: str | None = None  # why it is not connected (None while connected, or before the first try)
        self.connects = 0
        self.refused = 0
        self.subscriptions: list[str] = []
        self._stopping = False
        self._error_log = LogThrottle(60.0)  # each error text once a minute while it lasts
        c = paho.Client(paho.CallbackAPIVersion.VERSION2, client_id=client_id, protocol=paho.MQTTv311, clean_session=True)
        if cfg.username:
            c.username_pw_set(cfg.username, password)
        if cfg.tls:
            ca = None
            if cfg.ca_file:
                ca_path = Path(cfg.ca_file)
                ca = str(ca_path if ca_path.is_absolute() else base_dir / ca_path)
            c.tls_set(ca_certs=ca, cert_reqs=ssl.CERT_REQUIRED, tls_version=ssl.PROTOCOL_TLS_CLIENT)
            c.tls_insecure_set(cfg.tls_insecure)
        c.will_set(will_topic, "offline", qos=1, retain=True)
        c.reconnect_delay_set(1, RECONNECT_MAX_S)
        c.on_connect = self._on_connect
        c.on_disconnect = self._on_disconnect
        c.on_connect_fail = self._on_connect_fail
        c.on_message = self._on_message
        self.client = c

    # ------------------------------------------------------------- lifecycle
    def start(self) -> None:
        try:
            self.client.connect_async(self.cfg.host, self.cfg.broker_port, keepalive=self.cfg.keepalive_s)
        except (OSError, ValueError) as exc:
            self.error = f"mqtt: cannot start connecting to {self.where}: {exc}"
            log.error("%s", self.error)
        self.client.loop_start()  # retries the first connection too

    def stop(self) -> None:
        self._stopping = True
        if self.connected.is_set():
            try:  # a clean disconnect sends no last will: say it ourselves
                self.client.publish(self.will_topic, "offline", qos=1, retain=True).wait_for_publish(2.0)
            except (RuntimeError, ValueError):
                pass
        self.client.disconnect()
        self.client.loop_stop()
        self.connected.clear()

    def subscribe(self, topic: str) -> None:
        """Subscribe now if connected, and again after every reconnect."""
        self.subscriptions.append(topic)
        if self.connected.is_set():
            self.client.subscribe(topic, qos=1)

    def publish(self, topic: str, payload: str, retain: bool = True) -> bool:
        """Queue one message (QoS 1); False when not connected or paho refused it."""
        if not self.connected.is_set():
            return False
        info = self.client.publish(topic, payload, qos=1, retain=retain)
        return info.rc == paho.MQTT_ERR_SUCCESS

    # ------------------------------------------------------------- callbacks (paho's thread)
    def _on_connect(self, client, userdata, flags, reason_code, properties) -> None:
        if reason_code.is_failure:
            self.refused += 1
            if reason_code.value in AUTH_CODES:
                who = f"user {self.cfg.username!r}" if self.cfg.username else "no user name (mqtt.username is not set)"
                self.error = (f"mqtt: the broker at {self.where} refused the login ({reason_code}) for {who}: "
                              f"check mqtt.username and the secret mqtt_password")
            else:
                self.error = f"mqtt: the broker at {self.where} refused the connection: {reason_code}"
            self._log(self.error)
            return
        self.connects += 1
        self.error = None
        for topic in self.subscriptions:
            client.subscribe(topic, qos=1)
        client.publish(self.will_topic, "online", qos=1, retain=True)
        self.connected.set()
        log.info("mqtt: connected to %s", self.where)
        if self.on_connect:
            self.on_connect()

    def _on_disconnect(self, client, userdata, flags, reason_code, properties) -> None:
        was = self.connected.is_set()
        self.connected.clear()
        if self._stopping:
            self.error = "mqtt: the bridge is stopping"
        elif was:
            self.error = f"mqtt: lost the broker at {self.where} ({reason_code}); reconnecting"
            log.warning("%s", self.error)
        elif self.error is None or not self.error.startswith("mqtt: the broker"):
            self.error = f"mqtt: cannot reach the broker at {self.where} ({reason_code}); retrying"

    def _on_connect_fail(self, client, userdata) -> None:
        self.connected.clear()
        hint = (f" (with tls: check mqtt.ca_file and that the broker's certificate names {self.cfg.host})" if self.cfg.tls else "")
        self.error = f"mqtt: cannot reach the broker at {self.where}{hint}; retrying"
        self._log(self.error)

    def _on_message(self, client, userdata, msg) -> None:
        if self.on_message:
            try:
                self.on_message(msg.topic, msg.payload, bool(msg.retain))  # retained: stored by the broker, not sent now
            except Exception:  # a bug in a handler must not stop paho's loop
                log.exception("mqtt: handler for %s failed", msg.topic)

    def _log(self, text: str) -> None:
        if self._error_log.due(text):
            log.error("%s", text)

    def readiness(self) -> str | None:
        if self.connected.is_set():
            return None
        return self.error or f"mqtt: connecting to the broker at {self.where}"
