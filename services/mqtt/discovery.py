"""Home Assistant MQTT discovery: one retained config message per entity.

One device per room (its fall sensor, people count, alarm state and since-time, watching,
Acknowledge button and its cameras' connectivity) and one for the site (inactivity, notify's
last delivery), the rooms linked to it with ``via_device``.  Every entity is unavailable when the
bridge is (its last will); those that only the alarm service can know (fall, alarm, button,
inactivity) also follow the alarm service's liveliness, the people count its room's tracker and
the notify sensor the notify service.  Watching and connectivity follow only the bridge: a dead
camera or tracker must show as a problem, not as "unavailable".

The payloads use the documented full key names (no abbreviations) so an installer can read them.
"""
from __future__ import annotations

import importlib.metadata
from typing import Any

from services.common.config.mqtt import MqttConfig
from services.common.config.site import Room, Site

from .home import ALARM_STATES, DELIVERY_STATES, OFF, ON, PRESS
from .topics import Topics, object_ids


def version() -> str:
    try:
        return importlib.metadata.version("eldercare")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _availability(topics: Topics, *services: tuple[str, str]) -> dict[str, Any]:
    return {"availability": [{"topic": topics.bridge}, *({"topic": topics.service(s, i)} for s, i in services)],
            "availability_mode": "all"}


def _site_device(site: Site, topics: Topics) -> dict[str, Any]:
    return {"identifiers": [topics.node], "name": f"eldercare {site.site}", "manufacturer": "eldercare",
            "model": "Site", "sw_version": version()}


def _room_device(room: Room, topics: Topics) -> dict[str, Any]:
    name = room.name or room.id
    return {"identifiers": [f"{topics.node}_{room.id}"], "name": name, "manufacturer": "eldercare", "model": "Room",
            "sw_version": version(), "suggested_area": name, "via_device": topics.node}


def discovery_messages(site: Site, cfg: MqttConfig) -> list[tuple[str, dict[str, Any]]]:
    """(config topic, payload) of every entity of the site, in a stable order."""
    object_ids(site)  # refuses ids that collide
    t = Topics(site, cfg)
    origin = {"name": "eldercare", "sw_version": version()}
    alarm = ("alarm", "main")
    out: list[tuple[str, dict[str, Any]]] = []

    def entity(component: str, object_id: str, device: dict, **payload) -> None:
        out.append((t.config(component, object_id),
                    {"unique_id": t.unique_id(object_id), **payload, "device": device, "origin": origin, "qos": 1}))

    for room in site.rooms:
        dev = _room_device(room, t)
        r = room.id
        entity("binary_sensor", f"{r}_fall", dev, name="Fall", device_class="safety", state_topic=t.room(r, "fall"),
               payload_on=ON, payload_off=OFF, json_attributes_topic=t.room(r, "alarm/attributes"), **_availability(t, alarm))
        people: dict[str, Any] = {"name": "People", "state_topic": t.room(r, "people"), "state_class": "measurement",
                                  "unit_of_measurement": "people", "icon": "mdi:account-multiple",
                                  **_availability(t, ("tracker", r))}
        if cfg.publish_positions:  # the installer asked for them: {"people": [{id, x, y, z}, ...]}
            people["json_attributes_topic"] = t.room(r, "people/positions")
        entity("sensor", f"{r}_people", dev, **people)
        entity("sensor", f"{r}_alarm", dev, name="Alarm", device_class="enum", options=list(ALARM_STATES),
               state_topic=t.room(r, "alarm"), json_attributes_topic=t.room(r, "alarm/attributes"), icon="mdi:alarm-light",
               **_availability(t, alarm))
        entity("sensor", f"{r}_alarm_since", dev, name="Alarm since", device_class="timestamp", state_topic=t.room(r, "alarm/since"),
               **_availability(t, alarm))
        entity("binary_sensor", f"{r}_watching", dev, name="Watching", device_class="problem", state_topic=t.room(r, "watching"),
               payload_on=ON, payload_off=OFF, json_attributes_topic=t.room(r, "watching/attributes"),
               entity_category="diagnostic", **_availability(t))
        entity("button", f"{r}_ack", dev, name="Acknowledge", command_topic=t.room(r, "ack"), payload_press=PRESS,
               json_attributes_topic=t.room(r, "ack/result"), icon="mdi:hand-okay", **_availability(t, alarm))
        for cam in room.cameras:
            entity("binary_sensor", f"{r}_{cam.id}_connectivity", dev, name=f"Camera {cam.id}", device_class="connectivity",
                   state_topic=t.camera(r, cam.id), payload_on=ON, payload_off=OFF,
                   json_attributes_topic=t.camera(r, cam.id) + "/attributes", entity_category="diagnostic", **_availability(t))
    dev = _site_device(site, t)
    entity("binary_sensor", "site_inactivity", dev, name="Inactivity alarm", device_class="safety",
           state_topic=t.site_topic("inactivity"), payload_on=ON, payload_off=OFF,
           json_attributes_topic=t.site_topic("inactivity/attributes"), **_availability(t, alarm))
    entity("sensor", "site_notify", dev, name="Last notification", device_class="enum", options=list(DELIVERY_STATES),
           state_topic=t.site_topic("notify"), json_attributes_topic=t.site_topic("notify/attributes"), icon="mdi:message-alert",
           **_availability(t, ("notify", "main")))
    return out


def availability_topics(site: Site, cfg: MqttConfig) -> list[str]:
    """Every service availability topic the discovery configs name (the bridge publishes each)."""
    t = Topics(site, cfg)
    return [t.service("alarm", "main"), t.service("notify", "main"), *(t.service("tracker", r.id) for r in site.rooms)]
