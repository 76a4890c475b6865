"""Every MQTT topic of one site, and the ids Home Assistant knows its entities by.

State and command topics live under ``<topic_prefix>/<site>/``::

    bridge/availability                          online / offline (the bridge's last will)
    service/<service>/<instance>/availability    online / offline (Zenoh liveliness of alarm, notify, trackers)
    room/<room>/fall                             ON / OFF
    room/<room>/people                           a count
    room/<room>/people/positions                 only with mqtt.publish_positions: [{id, x, y, z}]
    room/<room>/alarm                            none / suspected / confirmed / acknowledged
    room/<room>/alarm/since                      ISO 8601 time the situation began, or None
    room/<room>/alarm/attributes                 JSON: alarm id, kind, reason, times, by
    room/<room>/watching                         ON (problem: not watched) / OFF
    room/<room>/watching/attributes              JSON: the reasons
    room/<room>/ack                              command: PRESS acknowledges the room's open alarm
    room/<room>/ack/result                       JSON: what the last press did
    room/<room>/camera/<camera>/connectivity     ON / OFF
    site/inactivity[/attributes]                 ON / OFF (an inactivity alarm is open somewhere)
    site/notify[/attributes]                     the last delivery result of notify

Discovery configs are ``<discovery_prefix>/<component>/eldercare_<site>/<object_id>/config``.
"""
from __future__ import annotations

from services.common.config.mqtt import MqttConfig
from services.common.config.site import Site

ROOM_ENTITIES = ("fall", "people", "alarm", "alarm_since", "watching", "ack")


class Topics:
    def __init__(self, site: Site, cfg: MqttConfig):
        self.site = site.site
        self.base = f"{cfg.topic_prefix}/{site.site}"
        self.discovery_prefix = cfg.discovery_prefix
        self.birth = cfg.birth_topic
        self.node = f"eldercare_{site.site}"

    # ------------------------------------------------------------- states
    @property
    def bridge(self) -> str:
        return f"{self.base}/bridge/availability"

    def service(self, service: str, instance: str) -> str:
        return f"{self.base}/service/{service}/{instance}/availability"

    def room(self, room: str, what: str) -> str:
        return f"{self.base}/room/{room}/{what}"

    def camera(self, room: str, camera: str) -> str:
        return f"{self.base}/room/{room}/camera/{camera}/connectivity"

    def site_topic(self, what: str) -> str:
        return f"{self.base}/site/{what}"

    def ack_room(self, topic: str) -> str | None:
        """The room whose Acknowledge button a command topic belongs to (None: not a button's)."""
        head, tail = f"{self.base}/room/", "/ack"
        if topic.startswith(head) and topic.endswith(tail):
            room = topic[len(head):-len(tail)]
            return room if room and "/" not in room else None
        return None

    # ---------------------------------------------------------- discovery
    def config(self, component: str, object_id: str) -> str:
        return f"{self.discovery_prefix}/{component}/{self.node}/{object_id}/config"

    @property
    def own_configs(self) -> str:
        """Every discovery config of this site's node (a subscription: the retained ones of a former site file too)."""
        return f"{self.discovery_prefix}/+/{self.node}/+/config"

    def is_own_config(self, topic: str) -> bool:
        p = topic.split("/")
        head = self.discovery_prefix.split("/")
        return len(p) == len(head) + 4 and p[:len(head)] == head and p[len(head) + 1] == self.node and p[-1] == "config"

    def unique_id(self, object_id: str) -> str:
        return f"{self.node}_{object_id}"


def object_ids(site: Site) -> dict[str, str]:
    """object id -> what it belongs to, for every entity (raises ValueError on two that collide)."""
    out: dict[str, str] = {}
    problems = []

    def add(oid: str, what: str) -> None:
        if oid in out:
            problems.append(f"{what} and {out[oid]} both give the Home Assistant object id {oid!r}; rename one of them")
        out.setdefault(oid, what)

    for room in site.rooms:
        for e in ROOM_ENTITIES:
            add(f"{room.id}_{e}", f"rooms.{room.id} ({e})")
        for cam in room.cameras:
            add(f"{room.id}_{cam.id}_connectivity", f"rooms.{room.id}.cameras.{cam.id}")
    add("site_inactivity", "the site (inactivity)")
    add("site_notify", "the site (notify)")
    if problems:
        raise ValueError("; ".join(problems))
    return out
