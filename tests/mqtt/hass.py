"""Home Assistant's MQTT discovery rules as its documentation states them, as a small validator.

Written from the Home Assistant docs of the MQTT integration (discovery topic format, the
``availability``, ``device`` and ``origin`` options shared by every MQTT entity) and of the
``binary_sensor``, ``sensor`` and ``button`` MQTT platforms.  Stricter than Home Assistant in one
way on purpose: it drops unknown keys silently, so an unknown key here is an error (a misspelt
option would quietly do nothing there).

Home Assistant's own core cannot run in this suite: its releases of this year need Python 3.13 and
the project runs 3.11.  Its 2024.3 release (the last for 3.11) loaded the bridge's discovery by hand
(tests/mqtt/ha_core_check.py, docs/HOME_ASSISTANT.md); the blocked attribute names below are its own.
"""
from __future__ import annotations

import json
import re
from typing import Any

DISCOVERY_TOPIC = re.compile(r"^(?P<prefix>.+?)/(?P<component>\w+)/(?:(?P<node_id>[a-zA-Z0-9_-]+)/)?(?P<object_id>[a-zA-Z0-9_-]+)/config$")

BINARY_SENSOR_CLASSES = {
    "battery", "battery_charging", "carbon_monoxide", "cold", "connectivity", "door", "garage_door", "gas", "heat", "light",
    "lock", "moisture", "motion", "moving", "occupancy", "opening", "plug", "power", "presence", "problem", "running",
    "safety", "smoke", "sound", "tamper", "update", "vibration", "window"}
SENSOR_CLASSES = {
    "apparent_power", "aqi", "area", "atmospheric_pressure", "battery", "blood_glucose_concentration", "carbon_dioxide",
    "carbon_monoxide", "conductivity", "current", "data_rate", "data_size", "date", "distance", "duration", "energy",
    "energy_distance", "energy_storage", "enum", "frequency", "gas", "humidity", "illuminance", "irradiance", "moisture",
    "monetary", "nitrogen_dioxide", "nitrogen_monoxide", "nitrous_oxide", "ozone", "ph", "pm1", "pm10", "pm25",
    "power", "power_factor", "precipitation", "precipitation_intensity", "pressure", "reactive_power", "signal_strength",
    "sound_pressure", "speed", "sulphur_dioxide", "temperature", "timestamp", "volatile_organic_compounds",
    "volatile_organic_compounds_parts", "voltage", "volume", "volume_flow_rate", "volume_storage", "water", "weight",
    "wind_direction", "wind_speed"}
STATE_CLASSES = {"measurement", "measurement_angle", "total", "total_increasing"}
BUTTON_CLASSES = {"identify", "restart", "update"}

STR, INT, BOOL, LIST, DICT = (str,), (int,), (bool,), (list,), (dict,)

COMMON = {  # every MQTT entity
    "availability": LIST, "availability_mode": STR, "availability_template": STR, "availability_topic": STR,
    "payload_available": STR, "payload_not_available": STR, "device": DICT, "origin": DICT, "enabled_by_default": BOOL,
    "encoding": STR, "entity_category": STR, "entity_picture": STR, "icon": STR, "json_attributes_template": STR,
    "json_attributes_topic": STR, "name": STR + (type(None),), "object_id": STR, "default_entity_id": STR, "qos": INT,
    "unique_id": STR,
}
PLATFORMS: dict[str, dict[str, Any]] = {
    "binary_sensor": {"required": {"state_topic"}, "keys": {
        "state_topic": STR, "device_class": STR, "expire_after": INT, "force_update": BOOL, "off_delay": INT,
        "payload_on": STR, "payload_off": STR, "value_template": STR}, "classes": BINARY_SENSOR_CLASSES},
    "sensor": {"required": {"state_topic"}, "keys": {
        "state_topic": STR, "device_class": STR, "expire_after": INT, "force_update": BOOL, "last_reset_value_template": STR,
        "options": LIST, "suggested_display_precision": INT, "state_class": STR, "unit_of_measurement": STR,
        "value_template": STR}, "classes": SENSOR_CLASSES},
    "button": {"required": {"command_topic"}, "keys": {
        "command_topic": STR, "command_template": STR, "device_class": STR, "payload_press": STR, "retain": BOOL},
        "classes": BUTTON_CLASSES},
}
DEVICE = {"identifiers": STR + LIST, "connections": LIST, "name": STR, "manufacturer": STR, "model": STR, "model_id": STR,
          "hw_version": STR, "sw_version": STR, "serial_number": STR, "suggested_area": STR, "via_device": STR,
          "configuration_url": STR}
ORIGIN = {"name": STR, "sw_version": STR, "support_url": STR}
# names an MQTT entity's JSON attributes may not use: Home Assistant drops them (they are the entity's own)
ATTRIBUTES_BLOCKED = {"assumed_state", "available", "device_class", "device_info", "entity_category", "entity_picture",
                      "entity_registry_enabled_default", "extra_state_attributes", "force_update", "icon", "name",
                      "should_poll", "state", "supported_features", "unique_id", "unit_of_measurement"}
AVAILABILITY_ITEM = {"topic": STR, "payload_available": STR, "payload_not_available": STR, "value_template": STR}


def _types(where: str, obj: dict, allowed: dict[str, tuple]) -> list[str]:
    out = []
    for k, v in obj.items():
        if k not in allowed:
            out.append(f"{where}: unknown option {k!r}")
        elif not isinstance(v, allowed[k]) or (isinstance(v, bool) and bool not in allowed[k]):
            out.append(f"{where}: {k} must be {' or '.join(t.__name__ for t in allowed[k])}, got {type(v).__name__}")
    return out


def subscribe_topic_problem(topic: Any) -> str | None:
    if not isinstance(topic, str) or not topic:
        return "must be a non-empty string"
    if "\0" in topic or len(topic.encode()) > 65535:
        return "holds a NUL character or is too long"
    for i, level in enumerate(topic.split("/")):
        if "#" in level and (level != "#" or i != len(topic.split("/")) - 1):
            return "'#' must be a whole last level"
        if "+" in level and level != "+":
            return "'+' must be a whole level"
    return None


def publish_topic_problem(topic: Any) -> str | None:
    p = subscribe_topic_problem(topic)
    if p:
        return p
    return "a topic to publish to has no wildcards" if "+" in topic or "#" in topic else None


def check(topic: str, payload: dict[str, Any], discovery_prefix: str = "homeassistant") -> list[str]:
    """Every problem Home Assistant's documented rules find in one discovery message (empty: accepted)."""
    m = DISCOVERY_TOPIC.match(topic)
    if not m or m["prefix"] != discovery_prefix:
        return [f"{topic}: not <{discovery_prefix}>/<component>/[<node_id>/]<object_id>/config"]
    component = m["component"]
    if component not in PLATFORMS:
        return [f"{topic}: component {component!r} is not one this validator knows ({', '.join(PLATFORMS)})"]
    spec = PLATFORMS[component]
    where = f"{component} {m['object_id']}"
    if not isinstance(payload, dict):
        return [f"{where}: the payload must be a JSON object"]
    out = _types(where, payload, {**COMMON, **spec["keys"]})
    out += [f"{where}: {k} is required" for k in sorted(spec["required"] - set(payload))]
    for k in ("state_topic", "json_attributes_topic", "availability_topic"):
        if k in payload and (p := subscribe_topic_problem(payload[k])):
            out.append(f"{where}: {k} {p}")
    if "command_topic" in payload and (p := publish_topic_problem(payload["command_topic"])):
        out.append(f"{where}: command_topic {p}")
    if "device_class" in payload and payload["device_class"] not in spec["classes"]:
        out.append(f"{where}: device_class {payload['device_class']!r} is not a {component} device class")
    if "qos" in payload and payload["qos"] not in (0, 1, 2):
        out.append(f"{where}: qos must be 0, 1 or 2")
    if "entity_category" in payload:
        allowed = {"diagnostic"} if component in ("sensor", "binary_sensor") else {"config", "diagnostic"}
        if payload["entity_category"] not in allowed:
            out.append(f"{where}: entity_category must be one of {sorted(allowed)} for a {component}")
    # availability: a single topic or a list, not both
    if "availability" in payload and "availability_topic" in payload:
        out.append(f"{where}: availability and availability_topic must not be used together")
    for i, item in enumerate(payload.get("availability") or []):
        if not isinstance(item, dict) or "topic" not in item:
            out.append(f"{where}: availability[{i}] needs a topic")
            continue
        out += _types(f"{where}: availability[{i}]", item, AVAILABILITY_ITEM)
        if p := subscribe_topic_problem(item["topic"]):
            out.append(f"{where}: availability[{i}].topic {p}")
    if payload.get("availability_mode", "latest") not in ("all", "any", "latest"):
        out.append(f"{where}: availability_mode must be all, any or latest")
    # device: only with a unique_id; at least one of identifiers / connections
    if "device" in payload:
        dev = payload["device"]
        if "unique_id" not in payload:
            out.append(f"{where}: device information only works with a unique_id")
        out += _types(f"{where}: device", dev, DEVICE)
        if not (dev.get("identifiers") or dev.get("connections")):
            out.append(f"{where}: device needs identifiers or connections")
        name, device_name = payload.get("name"), dev.get("name")
        if isinstance(name, str) and isinstance(device_name, str) and name.lower().startswith(device_name.lower()):
            out.append(f"{where}: the entity name {name!r} must not repeat the device name {device_name!r}")
    if "origin" in payload:
        out += _types(f"{where}: origin", payload["origin"], ORIGIN)
        if "name" not in payload["origin"]:
            out.append(f"{where}: origin needs a name")
    if component == "sensor":
        dc = payload.get("device_class")
        if "options" in payload and dc != "enum":
            out.append(f"{where}: options need device_class enum")
        if dc == "enum":
            if not payload.get("options"):
                out.append(f"{where}: device_class enum needs a non-empty options list")
            if "state_class" in payload or "unit_of_measurement" in payload:
                out.append(f"{where}: an enum sensor takes no state_class and no unit_of_measurement")
        if dc in ("timestamp", "date") and ("state_class" in payload or "unit_of_measurement" in payload):
            out.append(f"{where}: a {dc} sensor takes no state_class and no unit_of_measurement")
        if payload.get("state_class") is not None and payload["state_class"] not in STATE_CLASSES:
            out.append(f"{where}: state_class must be one of {sorted(STATE_CLASSES)}")
    return out


def attributes_problems(topic: str, payload: str) -> list[str]:
    """What Home Assistant would make of a JSON attributes message: an object, none of its keys blocked."""
    try:
        obj = json.loads(payload)
    except ValueError:
        return [f"{topic}: attributes are not JSON"]
    if not isinstance(obj, dict):
        return [f"{topic}: attributes must be a JSON object"]
    return [f"{topic}: attribute {k!r} is one Home Assistant keeps for itself (it would be dropped)" for k in obj if k in ATTRIBUTES_BLOCKED]
